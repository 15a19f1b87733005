"""ROS 2 bag import: bags written here with the real ROS 2 message definitions, jitter and a gap.

The schemas are the ``ros2msg`` texts of the messages (comments trimmed), each with its full
dependency chain as rosbag2's MCAP storage writes it (``====`` separators, ``MSG: pkg/Type``).
Resampled values are checked against the functions that generated the messages, and the gap report
against a brute-force nearest-sample search.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import pytest

from mimic.data.importers import ros2_bag, ros2_map, ros2_read
from mimic.data.importers.ros2_map import JOINTS, TopicFeature, TopicSamples
from mimic.data.importers.ros2_resample import resample
from mimic.errors import ConfigError, DatasetError, ValidationError

SEP = "\n" + "=" * 80 + "\n"
TIME = """# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9).
uint32 nanosec"""
HEADER = """# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id"""
JOINT_STATE = """# This is a message that holds data to describe the state of a set of torque controlled joints.
#
# All arrays in this message should have the same size, or be empty.
# This is the only way to uniquely associate the joint name with the correct
# states.

std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort"""
POSE_STAMPED = """# A Pose with reference coordinate frame and timestamp

std_msgs/Header header
Pose pose"""
POSE = """# A representation of pose in free space, composed of position and orientation.

Point position
Quaternion orientation"""
POINT = """# This contains the position of a point in free space
float64 x
float64 y
float64 z"""
QUATERNION = """# This represents an orientation in free space in quaternion form.

float64 x 0
float64 y 0
float64 z 0
float64 w 1"""
COMPRESSED_IMAGE = """# This message contains a compressed image.

std_msgs/Header header # Header timestamp should be acquisition time of image

string format                # Specifies the format of the data
                             #   Acceptable values differ by the image transport used:
                             #   - compressed_image_transport:
                             #       ORIG_PIXFMT; CODEC compressed [COMPRESSED_PIXFMT]
                             #     If the transport is compressed_image_transport, the
                             #     format is "jpeg" or "png".

uint8[] data                 # Compressed image buffer"""
IMAGE = """# This message contains an uncompressed image
# (0, 0) is at top-left corner of image

std_msgs/Header header # Header timestamp should be acquisition time of image

uint32 height                # image height, that is, number of rows
uint32 width                 # image width, that is, number of columns

string encoding       # Encoding of pixels -- channel meaning, ordering, size

uint8 is_bigendian    # is this data bigendian?
uint32 step           # Full row length in bytes
uint8[] data          # actual matrix data, size is (step * rows)"""
STRING = "string data"


def _msgdef(main: str, *deps: tuple[str, str]) -> str:
    return main + "".join(f"{SEP}MSG: {name}\n{text}" for name, text in deps)


DEFS = {
    "sensor_msgs/msg/JointState": _msgdef(
        JOINT_STATE, ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)
    ),
    "geometry_msgs/msg/PoseStamped": _msgdef(
        POSE_STAMPED,
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
        ("geometry_msgs/Pose", POSE),
        ("geometry_msgs/Point", POINT),
        ("geometry_msgs/Quaternion", QUATERNION),
    ),
    "sensor_msgs/msg/CompressedImage": _msgdef(
        COMPRESSED_IMAGE, ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)
    ),
    "sensor_msgs/msg/Image": _msgdef(IMAGE, ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)),
    "std_msgs/msg/String": STRING,
}

T0_NS = 1_733_000_000_123_456_789  # a realistic UNIX time of the first message
DURATION_S, GAP_S = 3.0, (1.5, 1.9)  # the pose topic is silent inside GAP_S
JOINTS_IN_MSG = ["head_pan", "right_s1", "right_s0", "right_e0"]  # message order differs from the map's
AMP, OMEGA, PHASE = {"head_pan": 0.3, "right_s1": 0.8, "right_s0": 1.1, "right_e0": 0.6}, 3.0, 0.4
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
CAM_HW, RAW_HW = (16, 16), (20, 24)
TOL_S = 0.020  # import tolerance: above half the 30 Hz camera period (16.7 ms)


def q_joint(name: str, t: np.ndarray) -> np.ndarray:
    k = JOINTS_IN_MSG.index(name)
    return AMP[name] * np.sin(OMEGA * (1 + 0.2 * k) * t + PHASE * k)


def pose_true(t: np.ndarray) -> np.ndarray:
    """(…, 7) x y z qx qy qz qw: a circle rising 5 cm/s, turning at 0.8 rad/s about AXIS."""
    t = np.asarray(t, dtype=float)
    half = 0.5 * (0.8 * t + 0.2)
    pos = np.stack([0.3 * np.cos(1.3 * t), 0.3 * np.sin(1.3 * t), 1.0 + 0.05 * t], axis=-1)
    quat = np.concatenate([np.sin(half)[..., None] * AXIS, np.cos(half)[..., None]], axis=-1)
    return np.concatenate([pos, quat], axis=-1)


def _stamps(
    rate_hz: float, jitter_s: float, rng: np.random.Generator, skip: tuple | None = None
) -> np.ndarray:
    t = np.arange(0.0, DURATION_S, 1.0 / rate_hz) + rng.uniform(
        -jitter_s, jitter_s, int(np.ceil(DURATION_S * rate_hz))
    )
    t = np.clip(t, 0.0, None)
    return t[~((t >= skip[0]) & (t < skip[1]))] if skip else t


def _header(t: float) -> dict:
    ns = T0_NS + round(t * 1e9)
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": "world"}


def write_bag(path: Path, seed: int = 0, chunk_size: int = 1024 * 1024) -> dict[str, np.ndarray]:
    """Write the test bag; returns the header stamps (s from T0) of every topic."""
    from mcap_ros2.writer import Writer

    rng = np.random.default_rng(seed)
    st = {
        "joints": _stamps(100, 0.002, rng),
        "pose": _stamps(90, 0.0015, rng, GAP_S),
        "cam": _stamps(30, 0.001, rng),
        "raw": _stamps(30, 0.001, rng),
    }
    msgs = []  # (log_time_ns, topic, type, message)
    for t in st["joints"]:
        pos = [float(q_joint(n, t)) for n in JOINTS_IN_MSG]
        msgs.append(
            (
                t,
                "/robot/joint_states",
                "sensor_msgs/msg/JointState",
                {"header": _header(t), "name": JOINTS_IN_MSG, "position": pos, "velocity": [], "effort": []},
            )
        )
    for t in st["pose"]:
        v = pose_true(t) * (
            1 if rng.random() < 0.7 else np.r_[1, 1, 1, -1, -1, -1, -1]
        )  # q and -q both occur
        msgs.append(
            (
                t,
                "/vive/right",
                "geometry_msgs/msg/PoseStamped",
                {
                    "header": _header(t),
                    "pose": {
                        "position": dict(zip("xyz", map(float, v[:3]), strict=True)),
                        "orientation": dict(zip("xyzw", map(float, v[3:]), strict=True)),
                    },
                },
            )
        )
    for i, t in enumerate(st["cam"]):
        _, jpg = cv2.imencode(".jpg", np.full((*CAM_HW, 3), (8 * i) % 256, np.uint8))
        msgs.append(
            (
                t,
                "/camera/front/compressed",
                "sensor_msgs/msg/CompressedImage",
                {"header": _header(t), "format": "jpeg", "data": jpg.tobytes()},
            )
        )
    h, w = RAW_HW
    for i, t in enumerate(st["raw"]):
        bgr = np.zeros((h, w, 3), np.uint8)
        bgr[..., 0], bgr[..., 1], bgr[..., 2] = i % 256, 100, 200  # B = message index, G, R fixed
        padded = np.zeros((h, w * 3 + 4), np.uint8)  # rows padded to `step` bytes
        padded[:, : w * 3] = bgr.reshape(h, w * 3)
        msgs.append(
            (
                t,
                "/camera/side/image_raw",
                "sensor_msgs/msg/Image",
                {
                    "header": _header(t),
                    "height": h,
                    "width": w,
                    "encoding": "bgr8",
                    "is_bigendian": 0,
                    "step": w * 3 + 4,
                    "data": padded.tobytes(),
                },
            )
        )
    msgs += [(t, "/chatter", "std_msgs/msg/String", {"data": "hi"}) for t in (0.5, 1.0)]
    msgs.sort(key=lambda m: m[0] + 0.003)  # received ~3 ms after the stamp, in receive order
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=chunk_size)
        schemas = {name: writer.register_msgdef(name, text) for name, text in DEFS.items()}
        for t, topic, typ, msg in msgs:
            writer.write_message(topic, schemas[typ], msg, log_time=T0_NS + round((t + 0.003) * 1e9))
        writer.finish()
    return st


MAP = """fps = 40
task = "teleoperate"
robot = "baxter"

[features."observation.vive.right"]
topic = "/vive/right"
type = "geometry_msgs/PoseStamped"
names = ["right.x", "right.y", "right.z", "right.qx", "right.qy", "right.qz", "right.qw"]

[features.action]
topic = "/robot/joint_states"
type = "sensor_msgs/JointState"
joints = ["right_s0", "right_s1", "right_e0"]

[features."observation.images.front"]
topic = "/camera/front/compressed"
type = "sensor_msgs/CompressedImage"
height = 16
width = 16

[features."observation.images.side"]
topic = "/camera/side/image_raw"
type = "sensor_msgs/msg/Image"
height = 20
width = 24
"""


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag")
    stamps = write_bag(d / "session.mcap")
    (d / "map.toml").write_text(MAP)
    return d, stamps


def _args(d: Path, **kw) -> argparse.Namespace:
    base = {
        "bag": d / "session.mcap",
        "map": d / "map.toml",
        "kind": "vive-baxter",
        "root": d / "ds",
        "tolerance_ms": TOL_S * 1000,
        "gaps": "refuse",
        "min_frames": 1,
        "allow_mismatch": True,
        "resume": False,
    }
    return argparse.Namespace(**(base | kw))


def _grid(stamps: dict[str, np.ndarray]) -> np.ndarray:
    start = max(s.min() for s in stamps.values())
    end = min(s.max() for s in stamps.values())
    out, k = [], 0
    while start + k / 40 <= end + 1e-9:
        out.append(start + k / 40)
        k += 1
    return np.array(out)


def _brute_nearest(stamps: np.ndarray, t: float) -> tuple[int, float]:
    d = [abs(s - t) for s in stamps]
    i = int(np.argmin(d))
    return i, d[i]


def test_resampling_matches_the_generating_functions(bag):
    d, st = bag
    p = ros2_bag.plan(_args(d, gaps="cut"))
    t_true = _grid(st)
    t = p["t"] + (p["t_ref"] - T0_NS) * 1e-9
    np.testing.assert_allclose(t, t_true, atol=2e-9)
    ok = ~p["res"]["observation.vive.right"].gap
    joints = p["res"]["action"].values
    dt_max = np.diff(st["joints"]).max()
    for j, name in enumerate(["right_s0", "right_s1", "right_e0"]):
        k = JOINTS_IN_MSG.index(name)
        bound = (
            AMP[name] * (OMEGA * (1 + 0.2 * k)) ** 2 * dt_max**2 / 8
        )  # |f''| Δt² / 8, linear interpolation
        err = np.abs(joints[:, j] - q_joint(name, t))
        assert err.max() <= bound + 1e-9 and err.max() > bound / 50  # interpolated, not exact samples
    pose, want = p["res"]["observation.vive.right"].values[ok], pose_true(t[ok])
    ps = st["pose"]
    hi = np.searchsorted(ps, t[ok])
    bridged = (ps[hi] - ps[hi - 1]) <= 2 * TOL_S  # bracketing samples within 2 tol: interpolated
    np.testing.assert_allclose(pose[bridged, :3], want[bridged, :3], atol=1e-4)
    near = [_brute_nearest(ps, tk)[0] for tk in t[ok][~bridged]]  # at the gap's edges: the nearest sample
    assert 2 <= len(near) <= 4
    np.testing.assert_allclose(pose[~bridged, :3], pose_true(ps[near])[:, :3], atol=1e-9)
    assert np.all(pose[:, 6] >= 0) and np.all(want[:, 6] > 0)
    # a constant-rate turn about one axis: slerp between two samples is exact (nlerp would not be)
    np.testing.assert_allclose(pose[bridged, 3:], want[bridged, 3:], atol=1e-9)
    np.testing.assert_allclose(pose[~bridged, 3:], pose_true(ps[near])[:, 3:], atol=1e-9)
    for key, topic in (("observation.images.front", "cam"), ("observation.images.side", "raw")):
        want_idx = [_brute_nearest(st[topic], tk)[0] for tk in t]
        np.testing.assert_array_equal(p["res"][key].index, want_idx)


def test_gap_report_and_refusal(bag):
    d, st = bag
    t = _grid(st)
    gap = np.array([_brute_nearest(st["pose"], tk)[1] > TOL_S for tk in t])
    assert 12 <= gap.sum() <= 16  # a 0.4 s silence at 40 Hz, minus the tolerance on both sides
    first, last = t[gap][0], t[gap][-1]
    with pytest.raises(DatasetError) as err:
        ros2_bag.plan(_args(d))
    msg = str(err.value)
    t_shift = min(s.min() for s in st.values())  # the report counts seconds from the bag's first sample
    assert f"{int(gap.sum())} frames have gaps at tolerance 20 ms" in msg
    assert (
        f"/vive/right → observation.vive.right: {int(gap.sum())} of {len(t)} frames without a sample within "
        f"tolerance ({first - t_shift:.3f}-{last - t_shift:.3f} s)"
    ) in msg
    p = ros2_bag.plan(_args(d, gaps="cut"))
    assert p["runs"] == [(0, int(np.argmax(gap))), (int(len(gap) - np.argmax(gap[::-1])), len(gap))]


def test_cli_import_writes_a_loadable_dataset(bag):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from mimic.cli import main
    from mimic.data.spec import read_episode_meta, read_spec

    d, _ = bag
    root = d / "cli-ds"
    rc = main(
        [
            "import",
            "ros2-bag",
            str(d / "session.mcap"),
            "--map",
            str(d / "map.toml"),
            "--kind",
            "vive-baxter",
            "--root",
            str(root),
            "--tolerance-ms",
            "20",
            "--gaps",
            "cut",
            "--allow-mismatch",
        ]
    )
    assert rc == 0
    spec, eps = read_spec(root), read_episode_meta(root)
    assert (spec.kind, spec.fps, spec.robot, len(eps)) == ("vive-baxter", 40, "baxter", 2)
    assert spec.names("observation.vive.right")[0] == "right.x" and spec.names("action") == [
        "right_s0",
        "right_s1",
        "right_e0",
    ]
    ds = LeRobotDataset("local/cli-ds", root=root)
    assert ds.meta.total_episodes == 2 and len(ds) == sum(e["frames"] for e in eps)
    item = ds[len(ds) - 1]  # last frame of the second episode
    t = (eps[1]["t_start_ns"] - T0_NS) * 1e-9 + float(item["timestamp"])
    np.testing.assert_allclose(
        item["action"].numpy(), [q_joint(n, t) for n in ["right_s0", "right_s1", "right_e0"]], atol=3e-4
    )
    np.testing.assert_allclose(item["observation.vive.right"].numpy()[:3], pose_true(t)[:3], atol=1e-4)
    side = item[
        "observation.images.side"
    ].numpy()  # (3, H, W) float in [0, 1]; R = 200, G = 100 after BGR→RGB
    assert side.shape == (3, *RAW_HW)
    np.testing.assert_allclose(side[0].mean() * 255, 200, atol=4)
    np.testing.assert_allclose(side[1].mean() * 255, 100, atol=4)


def test_map_errors_name_every_bad_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'fps = 40\ncolour = "red"\n[features.a]\ntopic = "/j"\ntype = "sensor_msgs/JointState"\n'
        '[features.b]\ntopic = "/c"\ntype = "sensor_msgs/Image"\n'
        '[features.c]\ntopic = "/p"\ntype = "nav_msgs/Odometry"\n'
        '[features.d]\ntopic = "/p"\ntype = "geometry_msgs/PoseStamped"\nnames = ["x"]\nfrequency = 3\n'
    )
    with pytest.raises(ConfigError) as err:
        ros2_bag.load_map(bad)
    msg = str(err.value)
    assert "[features.'a']: a sensor_msgs/JointState feature needs joints = [names...]" in msg
    assert "[features.'b']: sensor_msgs/Image features need height and width > 0" in msg
    assert (
        "[features.'c']: type must be one of geometry_msgs/PoseStamped" in msg
        and "got 'nav_msgs/Odometry'" in msg
    )
    assert "[features.'d']: unknown key 'frequency'" in msg
    bad.write_text(
        'fps = 40\ncolour = "red"\n[features.a]\ntopic = "/j"\ntype = "geometry_msgs/PoseStamped"\n'
    )
    with pytest.raises(
        ConfigError, match=r"bad.toml: unknown key 'colour' \(known: features, fps, robot, stamp, task\)"
    ):
        ros2_bag.load_map(bad)


def test_map_that_does_not_fit_the_bag(bag, tmp_path):
    d, _ = bag
    m = tmp_path / "m.toml"
    m.write_text(
        'fps = 40\n[features.a]\ntopic = "/vive/left"\ntype = "geometry_msgs/PoseStamped"\n'
        '[features.b]\ntopic = "/robot/joint_states"\ntype = "geometry_msgs/PoseStamped"\n'
    )
    with pytest.raises(ValidationError) as err:
        ros2_bag.plan(_args(d, map=m))
    msg = str(err.value)
    assert "feature 'a': topic /vive/left is not in the bag" in msg
    assert (
        "feature 'b': topic /robot/joint_states carries sensor_msgs/msg/JointState, the map says geometry_msgs/PoseStamped"
        in msg
    )
    assert "/chatter (std_msgs/msg/String)" in msg


def test_kind_features_are_checked(bag):
    pytest.importorskip("mimic.sources.vive")
    d, _ = bag
    with pytest.raises(ValidationError) as err:
        ros2_bag.plan(_args(d, allow_mismatch=False))
    msg = str(err.value)
    assert "does not give the features of kind 'vive-baxter'" in msg
    assert "feature 'observation.state': only in the dataset" in msg
    assert "feature 'observation.images.front': only in the recording" in msg


def test_image_size_mismatch_is_refused(bag, tmp_path):
    d, _ = bag
    m = tmp_path / "m.toml"
    m.write_text(MAP.replace("height = 20\nwidth = 24", "height = 32\nwidth = 24"))
    args = _args(d, map=m, gaps="cut", root=tmp_path / "ds")
    with pytest.raises(
        DatasetError, match=r"/camera/side/image_raw message 0: image is 20x24, the map declares 32x24"
    ):
        ros2_bag.run(args)


def test_slerp_is_exact_for_rotations_about_one_axis():
    ang0, ang1, alpha = 0.3, 2.5, np.linspace(0, 1, 11)
    quat = lambda a: np.r_[np.sin(a / 2) * AXIS, np.cos(a / 2)]  # noqa: E731
    got = ros2_bag.slerp(
        np.tile(quat(ang0), (11, 1)), np.tile(-quat(ang1), (11, 1)), alpha
    )  # -q1: same rotation
    want = np.array([quat(ang0 + a * (ang1 - ang0)) for a in alpha])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_image_cursor_streams_with_bounded_memory(bag):
    d, st = bag
    c = ros2_read.ImageCursor(d / "session.mcap", "/camera/side/image_raw")
    held = []
    for j in range(len(st["raw"])):
        _, msg = c.get(j)
        assert msg.data[0] == j % 256  # B of pixel (0, 0) is the message index
        c.release(j)
        held.append(len(c._buf))
    c.close()
    assert max(held) == 1


def test_raw_image_encodings():
    from types import SimpleNamespace

    feat = ros2_map.TopicFeature(topic="/c", type="sensor_msgs/Image", height=2, width=3)
    rgb = np.arange(18, dtype=np.uint8).reshape(2, 3, 3)
    padded = np.zeros((2, 11), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    msg = SimpleNamespace(height=2, width=3, step=11, encoding="rgb8", data=padded.tobytes())
    np.testing.assert_array_equal(ros2_read.decode_image(feat, msg, "m"), rgb)
    mono = SimpleNamespace(height=2, width=3, step=3, encoding="mono8", data=bytes(range(6)))
    np.testing.assert_array_equal(ros2_read.decode_image(feat, mono, "m")[..., 1], np.arange(6).reshape(2, 3))
    bad = SimpleNamespace(height=2, width=3, step=6, encoding="16UC1", data=bytes(12))
    with pytest.raises(
        DatasetError, match=r"m: Image encoding '16UC1' is not supported \(supported: rgb8, bgr8"
    ):
        ros2_read.decode_image(feat, bad, "m")


def test_bag_cut_short_imports_the_complete_chunks(bag, tmp_path):
    """rosbag2 killed mid-write: no summary, a torn last chunk; the chunks before it are imported."""
    d, st = bag
    small = tmp_path / "small-chunks.mcap"
    write_bag(small, chunk_size=8192)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(small.read_bytes()[: int(small.stat().st_size * 0.6)])
    p = ros2_bag.plan(_args(d, bag=cut, gaps="cut"))
    assert p["cut"].startswith("the bag ends early (a killed recorder?): read up to byte")
    full = _grid(st)
    assert 0.3 * len(full) < len(p["t"]) < 0.7 * len(full)
    t = p["t"] + (p["t_ref"] - T0_NS) * 1e-9
    np.testing.assert_allclose(t, full[: len(t)], atol=2e-9)  # the same grid, ending earlier
    np.testing.assert_allclose(p["res"]["action"].values[:, 0], q_joint("right_s0", t), atol=1e-3)


def test_nearest_interpolation_of_joints_takes_the_nearest_samples_values():
    feat = TopicFeature(topic="/joints", type=JOINTS, joints=("a", "b"), interpolation="nearest")
    times_ns = np.array([0, 100_000_000, 200_000_000], dtype=np.int64)
    values = np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    s = TopicSamples(times_ns, values, np.arange(3), times_ns)
    t = np.array([0.0, 0.04, 0.06, 0.1, 0.19])
    r = resample(s, feat, 0, t, tol_s=0.05)
    assert r.values is not None
    want = [_brute_nearest(times_ns * 1e-9, tk)[0] for tk in t]
    np.testing.assert_array_equal(r.index, want)
    np.testing.assert_array_equal(r.values, values[want])  # never blended, unlike linear
