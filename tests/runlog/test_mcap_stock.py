"""run.mcap in stock tools: protobuf channels rerun's MCAP loader decodes, NaN kept, killed runs recovered."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.exceptions import McapError
from mcap.reader import make_reader

from mimic.cli import main
from mimic.runlog import RunLog, read_mcap
from mimic.runlog.rrd import has_footer, rerun_cli, verify_rrd


def _log(log: RunLog, n: int = 20) -> None:
    for i in range(n):
        log.set_time(frame=i, sim_time=0.05 * i)
        log.scalars("train/loss", {"train": 1.0 / (i + 1), "nan": math.nan if i == 3 else 0.0})
        log.joints("robot/joints", ["s0", "s1"], commanded=[0.1 * i, math.inf], achieved=[0.1 * i, 0.0])
        log.transforms("world/robot", {"hand": ([0.3, 0.0, 0.01 * i], [0, 0, 0, 1])})
        log.image("camera/front", np.full((16, 16, 3), 8 * i, np.uint8))
        log.points("world/goals", [[1.0, 2.0, 3.0]], colors=[255, 0, 0])
        log.text("log", f"step {i}", level="INFO")


def _stock_messages(path: Path) -> dict[str, list]:
    """Every message decoded by the mcap package's reader and protobuf alone (no mimic code)."""
    out: dict[str, list] = {}
    classes: dict[int, type] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding == "cdr":  # a plot channel (ROS 2), read by its own test
                assert schema.encoding == "ros2msg" and schema.name == "sensor_msgs/msg/JointState"
                out.setdefault(channel.topic, []).append(message.data)
                continue
            assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
            if schema.id not in classes:
                pool = descriptor_pool.DescriptorPool()
                for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(fd)
                classes[schema.id] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            out.setdefault(channel.topic, []).append(classes[schema.id].FromString(message.data))
    return out


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    with RunLog("mcaptest", root=tmp_path_factory.mktemp("rec")) as log:
        _log(log)
    return log.dir


def test_nan_and_inf_survive_in_the_channels_own_schema(finished):
    """D8: a NaN became `null` in the JSON channels, breaking their own schema."""
    msgs = _stock_messages(finished / "run.mcap")
    assert math.isnan(msgs["/train/loss"][3].values["nan"])
    assert msgs["/robot/joints"][5].commanded[1] == math.inf
    assert msgs["/train/loss"][4].values["train"] == pytest.approx(0.2)


def _rerun_entities(mcap: Path, tmp: Path) -> str:
    rrd = tmp / "converted.rrd"
    res = subprocess.run(
        [str(rerun_cli()), "mcap", "convert", str(mcap), "-o", str(rrd)], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    res = subprocess.run([str(rerun_cli()), "rrd", "print", str(rrd)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return res.stdout


def _has(printed: str, entity: str, component: str, rows: int) -> bool:
    return any(
        f"with {rows} rows" in line and f" - {entity} - " in line and component in line
        for line in printed.splitlines()
    )


def test_rerun_mcap_loader_decodes_images_poses_logs_and_plots(finished, tmp_path):
    printed = _rerun_entities(finished / "run.mcap", tmp_path)
    assert _has(printed, "/camera/front", "EncodedImage:blob", 20), printed
    assert _has(printed, "/world/robot", "Transform3D:translation", 20), printed
    assert _has(printed, "/log", "TextLog:text", 20), printed
    # no rerun archetype exists for these: rerun decodes their protobuf fields (Foxglove plots/draws them)
    assert _has(printed, "/train/loss", "mimic.Scalars:message", 20), printed
    assert _has(printed, "/robot/joints", "mimic.JointState:message", 20), printed
    assert _has(printed, "/world/goals", "foxglove.SceneUpdate:message", 20), printed


def test_rerun_plots_the_scalar_and_joint_series_from_the_mcap_alone(finished, tmp_path):
    """Issue 22 item 7: `rerun mcap convert`, read back with rerun's own reader: Scalars with series names."""
    from rerun.chunk import RrdReader

    rrd = tmp_path / "from_mcap.rrd"
    res = subprocess.run(
        [str(rerun_cli()), "mcap", "convert", str(finished / "run.mcap"), "-o", str(rrd)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    series: dict[str, tuple[list, list]] = {}
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            values = batch.column("Scalars:scalars").to_pylist()
            names = (
                batch.column("SeriesLines:names").to_pylist()
                if "SeriesLines:names" in batch.schema.names
                else []
            )
            old = series.setdefault(chunk.entity_path, ([], []))
            old[0].extend(values)
            old[1].extend(names)
    loss, names = series["/train/loss/plot/position"]
    assert len(loss) == 20 and set(map(tuple, names)) == {("train", "nan")}
    assert loss[4][0] == pytest.approx(0.2) and math.isnan(loss[3][1])
    achieved, names = series["/robot/joints/achieved/position"]
    assert [round(v[0], 9) for v in achieved] == [round(0.1 * i, 9) for i in range(20)]
    assert set(map(tuple, names)) == {("s0", "s1")}
    commanded, _ = series["/robot/joints/commanded/position"]
    assert commanded[5][1] == math.inf


def _killed_copy(tmp_path: Path) -> tuple[Path, int]:
    """What kill -9 leaves (files as of the last flush, run.json 'running' with a dead pid)."""
    with RunLog("mcaptest", root=tmp_path / "rec") as log:
        _log(log)
        log.flush()
        dest = tmp_path / "killed" / log.dir.name
        shutil.copytree(log.dir, dest)
    dead = subprocess.Popen(["true"])
    dead.wait()
    doc = json.loads((dest / "run.json").read_text())
    doc["pid"] = dead.pid
    (dest / "run.json").write_text(json.dumps(doc))
    return dest, len(read_mcap(dest / "run.mcap").messages)


def test_recover_makes_a_killed_run_open_in_stock_readers(tmp_path, capsys):
    run, n = _killed_copy(tmp_path)
    assert n == 9 * 20  # six channels + three plot channels, 20 steps
    with open(run / "run.mcap", "rb") as f, pytest.raises(McapError):
        list(make_reader(f).iter_messages())  # RecordLengthLimitExceeded before recovery
    assert not has_footer(run / "run.rrd") and not verify_rrd(run / "run.rrd")[0]
    assert main(["runlog", "recover", str(run)]) == 0
    assert f"run.mcap rewritten with {n} message(s)" in capsys.readouterr().out
    assert sum(len(v) for v in _stock_messages(run / "run.mcap").values()) == n
    ok, out = verify_rrd(run / "run.rrd")
    assert ok, out
    assert (run / "run.killed.mcap").is_file() and (run / "run.killed.rrd").is_file()
    doc = json.loads((run / "run.json").read_text())
    assert doc["status"] == "crashed" and doc["recovered"]["mcap_messages"] == n
    assert _has(_rerun_entities(run / "run.mcap", tmp_path), "/camera/front", "EncodedImage:blob", 20)
    assert main(["runlog", "recover", str(run)]) == 0  # idempotent
    assert "complete already" in capsys.readouterr().out


def test_recover_refuses_what_is_not_a_run(tmp_path, capsys):
    assert main(["runlog", "recover", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mimic: error: {tmp_path}: not a mimic run folder")
