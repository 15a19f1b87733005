"""``mimic import ros2-bag BAG --map MAP.toml --kind KIND --root DIR``: ROS 2 bag (MCAP) → dataset.

Real rigs record ROS 2 bags (rosbag2's MCAP storage: CDR messages, ``ros2msg`` schemas). The map
file fully defines the dataset: its fps and task, and one table per feature naming the topic and the
message type, decoded with ``mcap_ros2``::

    fps = 40
    task = "teleoperate"
    robot = "baxter"                     # optional
    stamp = "header"                     # "header" (header.stamp, default) or "log" (bag receive time)

    [features."observation.vive.right"]
    topic = "/vive/right"
    type = "geometry_msgs/PoseStamped"   # → 7 values x y z qx qy qz qw (m, unit quaternion, w >= 0)

    [features.action]
    topic = "/robot/joint_states"
    type = "sensor_msgs/JointState"
    joints = ["right_s0", "right_s1"]    # selects and orders the joints; field = position|velocity|effort

    [features."observation.images.front"]
    topic = "/camera/front/image_raw/compressed"
    type = "sensor_msgs/CompressedImage" # or sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8)
    height = 128
    width = 128                          # resize = true rescales other sizes instead of refusing

**Resampling.** Frame ``k`` is at ``t_k = t_0 + k / fps`` where ``t_0`` is the latest first sample
and the grid ends at the earliest last sample of all mapped topics. With ``tol`` the tolerance
(``--tolerance-ms``, default one frame period) and ``t_-``, ``t_+`` the samples around ``t_k``:

* a frame is a *gap* of a topic when its nearest sample is farther than ``tol``;
* poses and joints are interpolated linearly, ``v = v_- + α (v_+ - v_-)`` with
  ``α = (t_k - t_-) / (t_+ - t_-)``, orientations by slerp
  ``q = sin((1-α)θ)/sin θ · q_- + sin(αθ)/sin θ · q_+`` (``cos θ = |q_-·q_+|``, shortest arc), but only
  when ``t_+ - t_- <= 2 tol``; otherwise the nearest sample is used (never bridging a gap);
* images always take the nearest sample (``interpolation = "nearest"`` does so for any feature).

Gaps are reported per topic (frame count and time ranges, seconds from the bag's first sample);
``--gaps refuse`` (default) stops with the report, ``--gaps cut`` drops those frames and starts a new
episode after each cut (episodes shorter than ``--min-frames`` are dropped and reported).

``--kind`` is recorded in the spec. When the kind's record module exposes ``features()`` (and
``FPS``), the map's features are checked against it; mismatches are listed and refused unless
``--allow-mismatch``.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.importers.ros2_map import (
    BagMap,
    TopicSamples,
    load_map,
)
from mimic.data.importers.ros2_read import ImageCursor, decode_image, read_bag
from mimic.data.importers.ros2_resample import (  # noqa: F401 (slerp: re-exported API)
    Resampled,
    frame_grid,
    gap_report,
    resample,
    segments,
    slerp,
)
from mimic.data.recorder import Recorder
from mimic.data.spec import DatasetSpec
from mimic.errors import DatasetError, MimicError, ValidationError
from mimic.plugins import RECORD_KINDS
from mimic.runlog import RunLog

# -- the dataset ------------------------------------------------------------------------------


def bag_spec(bag_map: BagMap, kind: str, meta: dict[str, Any]) -> DatasetSpec:
    feats = {key: f.lerobot_feature() for key, f in bag_map.features.items()}
    return DatasetSpec(kind, bag_map.fps, feats, bag_map.robot, meta)


def _required_parameters(fn: Any) -> list[str]:
    return [
        p.name
        for p in inspect.signature(fn).parameters.values()
        if p.default is inspect.Parameter.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


def kind_mismatches(spec: DatasetSpec) -> list[str] | None:
    """Differences from the features of the kind's record module, None when it exposes none."""

    try:
        module = RECORD_KINDS.load(spec.kind)
    except ImportError:
        return None  # the kind's module is not written (or not importable) here: nothing to check
    features = getattr(module, "features", None)
    if not callable(features) or _required_parameters(features):
        return None  # no fixed feature set (it depends on the recipe: robot, cameras, sizes)
    ref = DatasetSpec(spec.kind, int(getattr(module, "FPS", spec.fps)), module.features(), spec.robot)
    return ref.differences(spec)


def _frame(
    bag_map: BagMap,
    samples: dict[str, TopicSamples],
    res: dict[str, Resampled],
    k: int,
    cursors: dict[str, ImageCursor],
    bag: Path,
) -> dict:
    frame: dict[str, Any] = {"task": bag_map.task}
    for key, feat in bag_map.features.items():
        r = res[key]
        if feat.is_image:
            i = int(r.index[k])
            j = int(samples[key].arrival[i])
            log_ns, msg = cursors[key].get(j)
            where = f"{bag} {feat.topic} message {j}"
            if log_ns != samples[key].log_ns[i]:
                raise DatasetError(f"{where}: the bag reads back in a different order (log time {log_ns} ns)")
            frame[key] = decode_image(feat, msg, where)
        elif r.values is None:
            raise DatasetError(f"{bag} {feat.topic}: no resampled values for feature {key!r}")
        else:
            frame[key] = r.values[k].astype(np.float32)
    return frame


def _release_plan(samples: TopicSamples, r: Resampled) -> np.ndarray:
    """(N + 1,) the smallest arrival any frame from k on still needs (suffix minimum)."""
    need = samples.arrival[r.index]
    return np.concatenate([np.minimum.accumulate(need[::-1])[::-1], [np.iinfo(np.int64).max]])


def write_dataset(
    args: argparse.Namespace,
    bag_map: BagMap,
    samples: dict[str, TopicSamples],
    runs: list[tuple[int, int]],
    t_ref: int,
    t: np.ndarray,
    res: dict[str, Resampled],
    meta: dict[str, Any],
) -> int:
    """Record every run of frames as one episode; returns the number of frames written."""
    from tqdm import tqdm

    spec = bag_spec(bag_map, args.kind, meta)
    images = [k for k, f in bag_map.features.items() if f.is_image]
    release = {k: _release_plan(samples[k], res[k]) for k in images}
    written = 0
    with (
        contextlib.ExitStack() as stack,
        Recorder(args.root, spec, resume=args.resume) as rec,
        tqdm(total=sum(b - a for a, b in runs), unit="frame", desc="import") as bar,
    ):
        cursors = {k: ImageCursor(args.bag, bag_map.features[k].topic) for k in images}
        for c in cursors.values():
            stack.callback(c.close)
        for seg, (a, b) in enumerate(runs):
            for k in range(a, b):
                rec.add_frame(_frame(bag_map, samples, res, k, cursors, args.bag))
                for key, c in cursors.items():
                    c.release(int(release[key][k + 1]))
                bar.update(1)
            rec.save_episode(
                {
                    "bag": str(args.bag),
                    "segment": seg,
                    "t_start_ns": t_ref + round(t[a] * 1e9),
                    "t_start_s": float(t[a]),
                    "frames": b - a,
                }
            )
            written += b - a
    return written


# -- plug-in interface ------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("bag", type=Path, metavar="BAG", help="the bag's .mcap file (rosbag2 MCAP storage)")
    parser.add_argument("--map", type=Path, required=True, metavar="MAP.toml", help="topics → features map")
    parser.add_argument(
        "--kind", required=True, help="the mimic dataset kind recorded in the spec, e.g. vive-baxter"
    )
    parser.add_argument("--root", type=Path, required=True, help="dataset folder to create")
    parser.add_argument(
        "--tolerance-ms",
        type=float,
        default=None,
        help="max distance of a frame to its nearest sample (default: one frame period)",
    )
    parser.add_argument(
        "--gaps",
        choices=("refuse", "cut"),
        default="refuse",
        help="refuse (default) a bag with gaps, or cut them out, splitting episodes there",
    )
    parser.add_argument("--min-frames", type=int, default=1, help="with --gaps cut: drop shorter episodes")
    parser.add_argument(
        "--allow-mismatch", action="store_true", help="import even if the kind's features differ"
    )
    parser.add_argument(
        "--resume", action="store_true", help="append to an existing dataset of the same spec"
    )


def plan(args: argparse.Namespace) -> dict[str, Any]:
    """Read, check and resample everything (no writing): the import as data, for run() and tests."""
    bag_map = load_map(args.map)
    tol_ms = args.tolerance_ms if args.tolerance_ms is not None else 1000.0 / bag_map.fps
    if tol_ms <= 0:
        raise MimicError(f"--tolerance-ms must be > 0, got {tol_ms}")
    meta = {
        "source": "ros2-bag",
        "bag": str(args.bag),
        "map": str(args.map),
        "tolerance_ms": tol_ms,
        "resampling": "linear + slerp for poses/joints, nearest for images",
        "stamp": bag_map.stamp,
    }
    mismatches = kind_mismatches(bag_spec(bag_map, args.kind, meta))
    if mismatches and not args.allow_mismatch:
        raise ValidationError(
            f"{args.map} does not give the features of kind {args.kind!r} "
            "('dataset' = the kind, 'recording' = the map; --allow-mismatch imports anyway)",
            mismatches,
        )
    samples, cut = read_bag(args.bag, bag_map)
    t_ref, t = frame_grid(samples, bag_map.fps)
    res = {k: resample(samples[k], f, t_ref, t, tol_ms / 1000.0) for k, f in bag_map.features.items()}
    gap_any = np.any([r.gap for r in res.values()], axis=0)
    report = gap_report(bag_map, res, t)
    if report and args.gaps == "refuse":
        raise DatasetError(
            f"{args.bag}: {int(gap_any.sum())} frames have gaps at tolerance {tol_ms:g} ms "
            "(--gaps cut drops them, --tolerance-ms widens the tolerance):\n  - " + "\n  - ".join(report)
        )
    runs, dropped = segments(gap_any, max(args.min_frames, 1))
    if not runs:
        raise DatasetError(f"{args.bag}: no run of at least {args.min_frames} gap-free frames is left")
    meta |= {"gaps": report, "kind_mismatches": mismatches or [], "bag_cut": cut}
    return {
        "map": bag_map,
        "samples": samples,
        "t_ref": t_ref,
        "t": t,
        "res": res,
        "runs": runs,
        "dropped": dropped,
        "report": report,
        "meta": meta,
        "tolerance_ms": tol_ms,
        "cut": cut,
    }


def run(args: argparse.Namespace) -> int:

    config = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if not k.startswith("_")}
    with RunLog("import-ros2-bag", config=config) as log:
        p = plan(args)
        if p["cut"]:
            log.text("import/bag", p["cut"], level="WARN")
            print(f"warning: {args.bag}: {p['cut']}; importing the messages before it")
        for line in p["report"]:
            log.text("import/gaps", line, level="WARN")
            print(f"gap: {line}")
        frames = write_dataset(
            args, p["map"], p["samples"], p["runs"], p["t_ref"], p["t"], p["res"], p["meta"]
        )
        n_msgs = sum(len(s.times_ns) for s in p["samples"].values())
        log.add_output(args.root, f"{args.kind} dataset from {args.bag}")
        log.summary(
            frames=frames, episodes=len(p["runs"]), gap_frames=int(len(p["t"]) - frames), messages=n_msgs
        )
    cut = f"; cut {len(p['t']) - frames} gap frames" if frames < len(p["t"]) else ""
    dropped = f", dropped {len(p['dropped'])} short run(s)" if p["dropped"] else ""
    print(
        f"import ros2-bag: {frames} frames at {p['map'].fps} fps in {len(p['runs'])} episode(s) from {n_msgs} "
        f"messages on {len(p['map'].features)} features{cut}{dropped}; tolerance {p['tolerance_ms']:g} ms; "
        f"dataset in {args.root}"
    )
    return 0
