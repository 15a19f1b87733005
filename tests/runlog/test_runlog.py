"""RunLog end to end: folder layout, rrd (rerun rrd verify), MCAP (mcap reader), run.json, statuses."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from mimic.runlog import RunLog, read_mcap, recordings_root, run_status
from mimic.runlog import runlog as runlog_module
from mimic.runlog.rrd import rrd_blueprint_views, rrd_row_counts, verify_rrd

JOINTS = ["s0", "s1", "e0"]
N_STEPS = 25
N_IMAGES = 5


def _image(i: int) -> np.ndarray:
    """A 48x64 RGB test card: a horizontal ramp in red, constant green, blue = i."""
    img = np.zeros((48, 64, 3), np.uint8)
    img[..., 0] = np.linspace(0, 255, 64, dtype=np.uint8)[None, :]
    img[..., 1] = 128
    img[..., 2] = 10 * i
    return img


def _log_run(**kw) -> RunLog:
    """A run with a known number of messages on each channel."""
    with RunLog(
        "unit-test", config={"lr": 0.1, "path": Path("/x")}, seed=7, argv=["mimic", "unit"], **kw
    ) as log:
        for i in range(N_STEPS):
            log.set_time(frame=i, sim_time=0.01 * i)
            log.scalars("train/loss", {"train": 1.0 / (i + 1), "val": 2.0 / (i + 1)})
            log.scalars("lr", 0.1)
            q = np.array([0.1, 0.2, 0.3]) * i
            log.joints("robot/joints", JOINTS, commanded=q + 0.01, achieved=q)
            log.transforms(
                "world/robot",
                {"left_hand": ([0, 0, 0.01 * i], [0, 0, 0, 1]), "right_hand": ([1, 0, 0], [0, 0, 0, 1])},
            )
            if i % 5 == 0:
                log.image("camera/front", _image(i // 5))
                log.points("world/goals", np.arange(6.0).reshape(2, 3), colors=[255, 0, 0], radii=0.02)
                log.line_strip("world/path", np.arange(9.0).reshape(3, 3))
                log.text("log", f"step {i}", level="WARN")
        log.add_output("/tmp/some-output.txt", "a test output")
        log.summary(final_loss=1.0 / N_STEPS, steps=N_STEPS)
    return log


EXPECTED = {
    "/train/loss": ("mimic.Scalars", N_STEPS),
    "/lr": ("mimic.Scalars", N_STEPS),
    "/robot/joints": ("mimic.JointState", N_STEPS),
    "/world/robot": ("foxglove.FrameTransforms", N_STEPS),
    "/camera/front": ("foxglove.CompressedImage", N_IMAGES),
    "/world/goals": ("foxglove.SceneUpdate", N_IMAGES),
    "/world/path": ("foxglove.SceneUpdate", N_IMAGES),
    "/log": ("foxglove.Log", N_IMAGES),
    # plot channels (ROS 2 CDR, which rerun's MCAP loader turns into Scalars)
    "/train/loss/plot": ("sensor_msgs/msg/JointState", N_STEPS),
    "/lr/plot": ("sensor_msgs/msg/JointState", N_STEPS),
    "/robot/joints/commanded": ("sensor_msgs/msg/JointState", N_STEPS),
    "/robot/joints/achieved": ("sensor_msgs/msg/JointState", N_STEPS),
}
PLOTS = {t for t, (s, _) in EXPECTED.items() if s.startswith("sensor_msgs/")}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> RunLog:
    return _log_run(root=tmp_path_factory.mktemp("rec"))


def test_run_folder_name_and_root(tmp_path, monkeypatch):
    monkeypatch.setenv("MIMIC_RECORDINGS", str(tmp_path / "recs"))
    assert recordings_root() == tmp_path / "recs"
    monkeypatch.setattr(runlog_module.time, "strftime", lambda fmt: "20260101-120000")
    a = runlog_module._make_run_dir(recordings_root(), "train correspondence")
    b = runlog_module._make_run_dir(recordings_root(), "train correspondence")
    assert a.name == "20260101-120000-train-correspondence"
    assert b.name == "20260101-120000-train-correspondence-2"
    monkeypatch.delenv("MIMIC_RECORDINGS")
    assert recordings_root() == Path.cwd() / "recordings"


def test_default_root_is_env_var(tmp_path):
    with RunLog("envtest") as log:
        pass
    assert log.dir.parent == recordings_root()  # conftest points MIMIC_RECORDINGS at a tmp dir
    assert re.fullmatch(r"\d{8}-\d{6}-envtest", log.dir.name)
    assert sorted(p.name for p in log.dir.iterdir()) == ["run.json", "run.mcap", "run.rrd"]


def test_mcap_reads_back_with_every_channel(run):
    with open(run.mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {ch.topic: ch for ch in summary.channels.values()}
        assert set(topics) == set(EXPECTED)
        for topic, (schema, count) in EXPECTED.items():
            ch = topics[topic]
            plot = topic in PLOTS
            assert ch.message_encoding == ("cdr" if plot else "protobuf")
            assert summary.schemas[ch.schema_id].name == schema
            assert summary.schemas[ch.schema_id].encoding == ("ros2msg" if plot else "protobuf")
            assert summary.statistics.channel_message_counts[ch.id] == count, topic
        assert summary.statistics.message_count == sum(c for _, c in EXPECTED.values())
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    with open(run.mcap_path, "rb") as f:  # CRCs on, and they check out
        from mcap.stream_reader import StreamReader

        chunks = [
            r
            for r in StreamReader(f, emit_chunks=True, validate_crcs=True).records
            if type(r).__name__ == "Chunk"
        ]
        assert chunks and all(c.uncompressed_crc != 0 for c in chunks)


def test_mcap_messages_follow_their_schemas_and_carry_the_values(run):
    contents = read_mcap(run.mcap_path)
    assert contents.complete and contents.skipped_chunks == 0
    for topic in EXPECTED:  # the stored schema's own message name
        assert contents.schema_of(topic) == EXPECTED[topic][0]
    joints = contents.on("/robot/joints")
    assert [m["frame"] for m in joints] == list(range(N_STEPS))
    np.testing.assert_allclose(joints[7]["achieved"], np.array([0.1, 0.2, 0.3]) * 7)
    np.testing.assert_allclose(joints[7]["commanded"], np.array([0.1, 0.2, 0.3]) * 7 + 0.01)
    assert joints[7]["sim_time"] == pytest.approx(0.07) and joints[7]["name"] == JOINTS
    tf = contents.on("/world/robot")[3]["transforms"]
    assert [t["child_frame_id"] for t in tf] == ["world/robot/left_hand", "world/robot/right_hand"]
    assert tf[0]["translation"]["z"] == pytest.approx(0.03) and tf[0]["rotation"]["w"] == 1.0
    loss = contents.on("/train/loss")
    assert loss[3]["values"] == {"train": pytest.approx(0.25), "val": pytest.approx(0.5)}
    plot = contents.on("/train/loss/plot")[3]
    assert plot["name"] == ["train", "val"] and plot["position"] == [pytest.approx(0.25), pytest.approx(0.5)]
    assert contents.on("/lr/plot")[0]["name"] == ["value"] and contents.on("/lr/plot")[0]["position"] == [0.1]
    achieved = contents.on("/robot/joints/achieved")[7]
    assert achieved["name"] == JOINTS and achieved["position"] == pytest.approx([0.7, 1.4, 2.1])
    stamp = achieved["header"]["stamp"]
    assert stamp["sec"] * 10**9 + stamp["nanosec"] == contents.messages[0][1] or stamp["sec"] > 1.7e9
    assert contents.on("/log")[0]["level"] == 3  # WARN in foxglove.Log
    img = contents.on("/camera/front")[2]
    assert img["format"] == "jpeg"
    rgb = cv2.cvtColor(
        cv2.imdecode(np.frombuffer(img["data"], np.uint8), cv2.IMREAD_COLOR),
        cv2.COLOR_BGR2RGB,
    )
    assert rgb.shape == (48, 64, 3)
    assert np.abs(rgb.astype(int) - _image(2)).mean() < 3.0  # JPEG at quality 90
    spheres = contents.on("/world/goals")[0]["entities"][0]["spheres"]
    assert len(spheres) == 2 and spheres[1]["pose"]["position"] == {"x": 3.0, "y": 4.0, "z": 5.0}
    assert spheres[0]["size"]["x"] == pytest.approx(0.04) and spheres[0]["color"]["r"] == 1.0


def test_rrd_verifies_with_rows_timelines_and_a_blueprint(run):
    ok, out = verify_rrd(run.rrd_path)
    assert ok, out
    rows = rrd_row_counts(run.rrd_path)
    assert rows["/train/loss/train"] == N_STEPS and rows["/lr"] == N_STEPS
    for j in JOINTS:
        assert rows[f"/robot/joints/{j}"] == N_STEPS + 1  # + the static series names
    assert rows["/world/robot/left_hand"] == N_STEPS + 1  # + the static axes
    assert rows["/camera/front"] == N_IMAGES and rows["/log"] == N_IMAGES
    text = subprocess.run(
        [
            str(__import__("mimic.runlog.rrd", fromlist=["rerun_cli"]).rerun_cli()),
            "rrd",
            "print",
            "-vv",
            str(run.rrd_path),
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for timeline in ("frame", "sim_time", "wall_time"):
        assert f"index_name: {timeline}" in text
    views = rrd_blueprint_views(run.rrd_path)
    assert ("3D", "world", "world") in views
    assert ("2D", "front", "camera/front") in views
    assert ("TimeSeries", "robot/joints", "robot/joints") in views


def test_run_json(run):
    doc = json.loads(run.json_path.read_text())
    assert doc["status"] == "ok" and doc["error"] is None
    assert doc["command"] == "unit-test" and doc["argv"] == ["mimic", "unit"]
    assert doc["config"] == {"lr": 0.1, "path": "/x"} and doc["seed"] == 7
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
    )
    if head.returncode == 0:
        assert doc["git"]["commit"] == head.stdout.strip()
    import rerun

    assert doc["packages"]["rerun-sdk"] == rerun.__version__
    assert doc["host"]["hostname"] and doc["pid"] > 0
    assert doc["start_time"] < doc["end_time"] and doc["duration_s"] > 0
    assert doc["outputs"] == [{"path": "/tmp/some-output.txt", "description": "a test output"}]
    assert doc["summary"] == {"final_loss": pytest.approx(1 / N_STEPS), "steps": N_STEPS}
    assert doc["mcap_messages"]["/robot/joints"] == N_STEPS
    assert run_status(run.dir) == "ok"


def test_running_then_error_status(tmp_path):
    with pytest.raises(ValueError, match="boom"), RunLog("err", root=tmp_path) as log:
        log.scalars("x", 1.0)
        doc = json.loads(log.json_path.read_text())
        assert doc["status"] == "running" and doc["end_time"] is None
        assert run_status(log.dir) == "running"  # our own process is alive
        raise ValueError("boom")
    doc = json.loads(log.json_path.read_text())
    assert doc["status"] == "error" and doc["error"] == "ValueError: boom"
    assert verify_rrd(log.rrd_path)[0] and read_mcap(log.mcap_path).complete


def test_interrupted_status(tmp_path):
    with pytest.raises(KeyboardInterrupt), RunLog("intr", root=tmp_path) as log:
        raise KeyboardInterrupt
    assert run_status(log.dir) == "interrupted"


def test_bad_input_is_refused(tmp_path):
    with RunLog("bad", root=tmp_path) as log:
        with pytest.raises(ValueError, match="commanded has 2 values for 3 joint names"):
            log.joints("j", JOINTS, commanded=[1.0, 2.0])
        with pytest.raises(ValueError, match="expected uint8"):
            log.image("cam", np.zeros((4, 4, 3), np.float32))
        with pytest.raises(ValueError, match="run status must be one of"):
            log.close("weird")
    log.scalars("after", 1.0)  # ignored after close, no error


def test_a_full_queue_drops_the_newest_calls_and_counts_them(tmp_path, monkeypatch):
    """The drop policy: a call that finds the writer's queue full drops its own item, counted per path."""
    import threading

    from mimic.runlog.sinks import Sinks

    go, apply = threading.Event(), Sinks.apply
    monkeypatch.setattr(Sinks, "apply", lambda self, item: (go.wait(30), apply(self, item)))
    n = 100
    with RunLog("drops", root=tmp_path, max_queue=8) as log:
        for i in range(n):
            log.scalars("x", float(i))
        go.set()  # the writer was held up: at most 8 queued (+ 1 in its hands)
    doc = json.loads(log.json_path.read_text())
    kept = read_mcap(log.mcap_path).on("/x")
    dropped = doc["runlog"]["dropped"]["x"]
    assert doc["runlog"]["dropped_total"] == dropped == log.dropped >= n - 9
    assert len(kept) + dropped == n and doc["status"] == "ok"
    assert ("TimeSeries", "x", "x") in rrd_blueprint_views(log.rrd_path)  # the blueprint is never dropped
    assert [int(m["values"]["value"]) for m in kept] == list(range(len(kept)))  # the first ones, in order


def test_plot_channel_cdr_decodes_with_the_ros2_reader():
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from mimic.runlog import plots

    schema = Schema(id=1, name=plots.SCHEMA_NAME, encoding=plots.SCHEMA_ENCODING, data=plots.SCHEMA_TEXT)
    decode = DecoderFactory().decoder_for(plots.MESSAGE_ENCODING, schema)
    for names, values in ((["a"], [1.5]), (["s0", "s1x", "elbow"], [1.0, -np.inf, 3.25]), ([], [])):
        m = decode(plots.joint_state_cdr(1_798_047_887_133_297_687, names, values))
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1_798_047_887, 133_297_687)
        assert list(m.name) == names and list(m.position) == values
        assert list(m.velocity) == [] and list(m.effort) == []
    with pytest.raises(ValueError, match="2 positions for 1 names"):
        plots.joint_state_cdr(0, ["a"], [1.0, 2.0])
