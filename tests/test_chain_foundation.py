"""The foundation chain through the real CLI: record → validate → replay → run-log files → LeRobot load."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from mimic.cli import main

RERUN = Path(__file__).resolve().parents[1] / ".venv" / "bin" / "rerun"


def test_record_validate_replay_chain(tmp_path, capsys):
    root = tmp_path / "motion"
    rec = [
        "record",
        "baxter-motion",
        "--root",
        str(root),
        "--episodes",
        "2",
        "--episode-seconds",
        "1",
        "--camera",
        "frontview",
        "--seed",
        "3",
    ]
    assert main(rec) == 0
    assert main(["dataset", "validate", str(root)]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["replay", str(root), "--episode", "1", "--mode", "dynamic", "--camera", "frontview"]) == 0
    out = capsys.readouterr().out
    run_dir = Path(out.rsplit("run log ", 1)[1].split()[0])

    verify = subprocess.run(
        [str(RERUN), "rrd", "verify", str(run_dir / "run.rrd")], capture_output=True, text=True
    )
    assert verify.returncode == 0, verify.stderr

    from mcap.reader import make_reader

    with open(run_dir / "run.mcap", "rb") as f:
        reader = make_reader(f)
        counts: dict[str, int] = {}
        schemas: dict[str, str] = {}
        for schema, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name
        assert reader.get_summary() is not None  # summary section written
    assert counts["/world/robot"] == 20 and counts["/robot/joints"] == 20  # every frame of the episode
    assert schemas["/camera/frontview"] == "foxglove.CompressedImage" and counts["/camera/frontview"] == 20
    summary = json.loads((run_dir / "run.json").read_text())["summary"]
    assert summary["frames"] == 20 and summary["joint_rms_rad_max"] < 1e-6

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(f"local/{root.name}", root=root)
    assert ds.num_episodes == 2 and ds.num_frames == 40
    item = ds[25]
    assert item["observation.images.frontview"].shape == (3, 128, 128) and int(item["episode_index"]) == 1
