"""`mimic dataset info|validate|repair`: a table of bad datasets, each with its exact message."""

from __future__ import annotations

import json
import shutil
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data"))
from fake_kind import FakeConfig, FakeSource

from mimic.cli import main
from mimic.data.recorder import Recorder

FRAMES = 12
DATA = "data/chunk-000/file-{:03d}.parquet"
VIDEO = "videos/observation.images.cam/chunk-000/file-{:03d}.mp4"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """3 episodes x 12 frames with a 32x32 camera, recorded once for the whole table."""
    root = tmp_path_factory.mktemp("base") / "ds"
    src = FakeSource(FakeConfig(frames=FRAMES, camera=True))
    with Recorder(root, src.spec()) as rec:
        for i in range(3):
            for frame in src.episode(i, np.random.default_rng([0, i])):
                rec.add_frame(frame)
            rec.save_episode(src.episode_meta())
    return root


@pytest.fixture
def ds(base, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    return root


def _info(root, **changes):
    info = json.loads((root / "meta/info.json").read_text())
    for key, value in changes.items():
        if value is None:
            del info[key]
        else:
            info[key] = value
    (root / "meta/info.json").write_text(json.dumps(info))


def _features(root):
    return json.loads((root / "meta/info.json").read_text())["features"]


def _edit_column(root, episode, key, edit):
    """Rewrite ``key`` of the episode's data file through ``edit(values: np.ndarray)`` (simulated damage)."""
    path = root / DATA.format(episode)
    table = pq.read_table(path)
    col = table.column(key).combine_chunks()
    if hasattr(col.type, "list_size"):
        values = col.flatten().to_numpy().reshape(len(col), -1).copy()
        edit(values)
        new = pa.FixedSizeListArray.from_arrays(
            pa.array(values.reshape(-1), col.type.value_type), col.type.list_size
        )
    else:
        values = col.to_numpy().copy()
        edit(values)
        new = pa.array(values, col.type)
    pq.write_table(table.set_column(table.schema.get_field_index(key), key, new), path)


def _shorter_video(root, episode, keep):
    """Re-encode the episode's video with only ``keep`` frames."""
    import av

    path = root / VIDEO.format(episode)
    with av.open(str(path)) as src:
        frames = [f.to_ndarray(format="rgb24") for f in src.decode(video=0)][:keep]
    with av.open(str(path), "w") as out:
        stream = out.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = 32, 32, "yuv420p"
        stream.time_base = Fraction(1, 10)
        for i, rgb in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
            frame.pts = i
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)


def _as_if_killed_in_save(root, name="file-002"):
    """A kill inside a save happens before the checkpoint records the episode's checksums."""
    path = root / "meta/mimic_checksums.json"
    doc = json.loads(path.read_text())
    doc["files"] = {k: v for k, v in doc["files"].items() if name not in k}
    path.write_text(json.dumps(doc))


def _truncate_last_data_file(root):
    _as_if_killed_in_save(root)
    (root / DATA.format(2)).write_bytes((root / DATA.format(2)).read_bytes()[:-200])


def _append(path, text):
    with open(path, "a") as f:
        f.write(text)


def _nan(root):
    _edit_column(root, 1, "action", lambda a: a.__setitem__((4, 1), np.nan))


def _swap_timestamps(root):
    def swap(ts):
        ts[[3, 4]] = ts[[4, 3]]

    _edit_column(root, 1, "timestamp", swap)


def _over_limit(root):
    _edit_column(root, 2, "action", lambda a: a.__setitem__((5, 0), 1.5))


HINT = "\nrun `mimic dataset repair {root}` to restore the 3 saved episode(s)"

# (id, damage, problems (each line; {root} is filled in) or a one-line error, hint)
CASES = [
    ("missing-folder", lambda r: shutil.rmtree(r), "dataset folder {root} does not exist", ""),
    (
        "missing-info",
        lambda r: (r / "meta/info.json").unlink(),
        "{root} is not a LeRobot dataset: {root}/meta/info.json is missing",
        "",
    ),
    (
        "malformed-info",
        lambda r: (r / "meta/info.json").write_text('{"fps": 10,'),
        "{root}/meta/info.json is not valid JSON (Expecting property name enclosed in double quotes at line 1 column 12)",
        "",
    ),
    ("info-missing-key", lambda r: _info(r, fps=None), "{root}/meta/info.json: missing key 'fps'", ""),
    (
        "info-ill-typed",
        lambda r: _info(r, total_frames="36"),
        "{root}/meta/info.json: key 'total_frames' must be an integer, got '36'",
        "",
    ),
    (
        "wrong-shape",
        lambda r: _info(
            r,
            features={
                **json.loads((r / "meta/info.json").read_text())["features"],
                "action": {"dtype": "float32", "shape": [3], "names": ["q1", "q2", "q3"]},
            },
        ),
        [
            f"{DATA.format(i)}: feature 'action' is float32[2] in the file, info.json says float32[3]"
            for i in range(3)
        ],
        "",
    ),
    (
        "wrong-dtype",
        lambda r: _info(
            r,
            features={
                **json.loads((r / "meta/info.json").read_text())["features"],
                "action": {"dtype": "float64", "shape": [2], "names": ["q1", "q2"]},
            },
        ),
        [
            f"{DATA.format(i)}: feature 'action' is float32[2] in the file, info.json says float64[2]"
            for i in range(3)
        ],
        "",
    ),
    (
        "video-size-differs",
        lambda r: _info(
            r,
            features={
                **_features(r),
                "observation.images.cam": {
                    "dtype": "video",
                    "shape": [64, 64, 3],
                    "names": ["height", "width", "channels"],
                },
            },
        ),
        [f"episode {i}: video of 'observation.images.cam' is 32x32, info.json says 64x64" for i in range(3)],
        "",  # the metadata is wrong, not the episodes: repair keeps them (and does not fix it)
    ),
    (
        "nan-action",
        _nan,
        ["episode 1: 'action' has 1 non-finite value(s) (first at frame 4, dimension 'q2': nan)"],
        "",
    ),
    (
        "non-monotonic-timestamps",
        _swap_timestamps,
        [
            "episode 1: timestamps are not increasing: 1 time(s), first at frame 4 (0.3 s after 0.4 s)",
            "episode 1: 2 timestamp step(s) differ from 1/fps = 0.1 s by more than 0.0001 s, first at frame 3 (step 0.2 s)",
        ],
        "",
    ),
    (
        "video-too-short",
        lambda r: (_as_if_killed_in_save(r), _shorter_video(r, 2, 9)),
        ["episode 2: video of 'observation.images.cam' has 9 frame(s), the parquet has 12"],
        HINT.replace("3 saved", "2 saved"),  # an episode whose video lost frames is a broken tail
    ),
    (
        "action-outside-joint-limits",
        _over_limit,
        [
            "episode 2: 'action' outside the joint limits at 1 frame(s) (joints q1); first at frame 5: q1 = 1.5 > upper 1"
        ],
        "",
    ),
    (
        "parquet-without-footer",
        _truncate_last_data_file,
        None,  # filled in below: the size is the file's
        HINT.replace("3 saved", "2 saved"),
    ),
    (
        "torn-jsonl-line",
        lambda r: _append(r / "meta/mimic_episodes.jsonl", '{"episode_index": 3, "in'),
        ["meta/mimic_episodes.jsonl line 4: not valid JSON (torn by a crash)"],
        HINT,
    ),
    (
        "info-totals-ahead",
        lambda r: _info(r, total_episodes=4, total_frames=48),
        [
            "meta/info.json: total_episodes is 4, meta/episodes lists 3 episode(s)",
            "meta/info.json: total_frames is 48, the episodes meta sums to 36",
            "data/: the parquet files hold 36 frame(s), meta/info.json total_frames is 48",
            "meta/stats.json: counts 36 frame(s), meta/info.json total_frames is 48",
            "meta/mimic_episodes.jsonl: no line for episode(s) 3",
        ],
        HINT,
    ),
]


@pytest.mark.parametrize(("damage", "expected", "hint"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_validate_names_every_problem(ds, capsys, damage, expected, hint):
    damage(ds)
    if expected is None:
        size = (ds / DATA.format(2)).stat().st_size
        expected = [
            f"{DATA.format(2)}: unreadable parquet ({size} bytes, no valid footer: its writer was killed before closing it)",
            "data/: the parquet files hold 24 frame(s), meta/info.json total_frames is 36",
            f"episode 2: its data file {DATA.format(2)} is unreadable",
        ]
    assert main(["dataset", "validate", str(ds)]) == 2
    err = capsys.readouterr().err
    if isinstance(expected, str):
        assert err == f"mimic: error: {expected.format(root=ds)}\n"
        return
    lines = "\n".join(f"  - {p}" for p in expected)
    head = f"mimic: error: {ds}: {len(expected)} problem(s)\n{lines}"
    assert err == head + hint.format(root=ds) + "\n"


def test_info_prints_counts_features_and_robot(base, capsys):
    assert main(["dataset", "info", str(base)]) == 0
    out = capsys.readouterr().out
    assert f"{base}: LeRobot v3.0 dataset, kind fake, robot fake-arm\n" in out
    assert "  episodes 3, frames 36 (3.6 s at 10 fps), size on disk " in out
    assert "  tasks (1): 'wave both joints'\n" in out
    assert "q1_vel, q2_vel" in out and "camera 32x32, h264" in out
    assert "  joint limits: 2 joints stored in meta/mimic.json" in out


def test_validate_and_repair_a_healthy_dataset(base, capsys):
    assert main(["dataset", "validate", str(base)]) == 0
    assert capsys.readouterr().out.startswith(
        f"{base}: valid (3 episodes, 36 frames; checked info.json, files, counts, content, LeRobotDataset load in "
    )
    assert main(["dataset", "repair", str(base)]) == 0
    assert capsys.readouterr().out == f"{base}: nothing to repair (3 episodes, 36 frames); it validates\n"


def test_repair_restores_then_is_idempotent(ds, capsys):
    _truncate_last_data_file(ds)
    (ds / "tmpabc123").mkdir()
    assert main(["dataset", "repair", str(ds)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith(
        f"repaired {ds}: kept 2 episodes (24 frames), moved 5 path(s) to {ds}/.mimic-quarantine/"
    )
    assert out[-1].endswith(", rewrote 3 file(s); it validates")
    moved = sorted(line.split(":")[0].split()[-1] for line in out if line.startswith("  moved"))
    assert moved == sorted(
        [
            DATA.format(2),
            "meta/episodes/chunk-000/file-002.parquet",
            VIDEO.format(2),
            "tmpabc123",
            "meta/stats.json",
        ]
    )
    assert main(["dataset", "repair", str(ds)]) == 0
    assert capsys.readouterr().out == f"{ds}: nothing to repair (2 episodes, 24 frames); it validates\n"


def test_push_without_hub_module_is_a_clear_error(base, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "mimic.data.hub", None)
    assert main(["dataset", "push", str(base), "file:///tmp/x"]) == 2
    assert "dataset push/pull is not available: mimic.data.hub" in capsys.readouterr().err


@pytest.mark.parametrize(("damage", "expected", "hint"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_repair_exit_status_agrees_with_validate(ds, capsys, damage, expected, hint):
    """D7: repair said "nothing to repair" and exited 0 on datasets that validate rejects."""
    damage(ds)
    repaired = main(["dataset", "repair", str(ds)])
    out, err = capsys.readouterr()
    valid = main(["dataset", "validate", str(ds)])
    capsys.readouterr()
    assert (repaired == 0) == (valid == 0), (out, err)


def _scribble(path, n=64, seed=0):
    """Overwrite ``n`` bytes in the middle of ``path`` with random ones (the footer stays valid)."""
    data = bytearray(path.read_bytes())
    at = len(data) // 3
    data[at : at + n] = np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("target", [DATA.format(1), VIDEO.format(0)])
def test_deep_validate_finds_bytes_changed_after_save(ds, capsys, target):
    """D7: 64 random bytes in a saved file are caught by their SHA-256 recorded at save."""
    assert main(["dataset", "validate", "--deep", str(ds)]) == 0
    assert "checksums of 9 file(s)" in capsys.readouterr().out
    _scribble(ds / target)
    assert main(["dataset", "validate", "--deep", str(ds)]) == 2
    err = capsys.readouterr().err
    assert f"  - {target}: SHA-256 " in err and "recorded when it was saved (its bytes changed" in err
    assert main(["dataset", "repair", str(ds)]) != 0 or main(["dataset", "validate", str(ds)]) == 0


def test_repair_refuses_a_saved_file_that_changed_since(ds, capsys):
    """A file complete at its checkpoint (checksum recorded) that no longer reads is corruption:
    repair refuses instead of dropping its episode as if a crash had torn it."""
    (ds / DATA.format(2)).write_bytes((ds / DATA.format(2)).read_bytes()[:-200])
    assert main(["dataset", "validate", str(ds)]) == 2
    err = capsys.readouterr().err
    assert f"  - {DATA.format(2)}: unreadable, but it was complete when saved" in err
    assert "`mimic dataset repair` cannot fix this: cannot repair" in err
    before = sorted(p.relative_to(ds) for p in ds.rglob("*") if p.is_file())
    assert main(["dataset", "repair", str(ds)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mimic: error: cannot repair {ds}: {DATA.format(2)}") and "corruption" in err
    assert sorted(p.relative_to(ds) for p in ds.rglob("*") if p.is_file()) == before  # nothing moved
