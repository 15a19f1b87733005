"""`mimic import cad120 DIR --out DIR`: Cornell CAD-120 annotations → a goal-trajectory dataset.

The real file formats (Koppula, Gupta & Saxena, IJRR 2013, the dataset README), one folder per
activity instance set, found recursively by their ``activityLabel.txt``:

* ``activityLabel.txt``: ``video_id,activity,subject,1:object_type,2:object_type,...`` per line;
* ``labeling.txt``: ``video_id,start_frame,end_frame,sub_activity,affordance_1,...`` per line;
* ``<video_id>.txt`` skeleton: one line per frame of **171** comma-separated values,
  ``frame, [ORI(9) ORI_CONF P(3) P_CONF] × joints 1-11, [P(3) P_CONF] × joints 12-15``
  (orientation a row-major 3×3 matrix, positions in mm in the Kinect frame), then a line ``END``;
* ``<video_id>_obj<k>.txt``: ``frame, object_id, x1, y1, x2, y2, transform...`` (2-D bounding
  box in pixels, then the SIFT-tracked transform), optionally ending with ``END``.

Joints follow OpenNI/NiTE: 1 head, 2 neck, 3 torso, 4/5 left shoulder/elbow, 6/7 right
shoulder/elbow, 8/9 left hip/knee, 10/11 right hip/knee, 12 left hand, 13 right hand, 14/15 feet.

The dataset (thesis §3.4.2): one episode per labelled sub-activity segment except ``null``; the
state is the position of the hand that travels further in the segment (m); the goal is the
segment's final point. The candidate goals of a segment are the final points of every segment of
the same video (where that hand went during the activity), labelled by their sub-activity for
macro metrics. 90 % of each sub-activity's segments are for training (``layout`` 0), 10 % for
testing (``layout`` 1), drawn with ``--seed``. A parse error names the file and the line.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mimic.data.kinds.cad120 import FPS, KIND, MAX_GOALS, SUB_ACTIVITIES, features
from mimic.data.recorder import Recorder
from mimic.data.spec import DatasetSpec
from mimic.errors import DatasetError
from mimic.runlog import RunLog

N_VALUES = 171
N_ORI_JOINTS, N_JOINTS = 11, 15
LEFT_HAND, RIGHT_HAND = 11, 12  # 0-based joint indices (joints 12, 13)


@dataclass(frozen=True)
class Segment:
    video: str
    start: int
    end: int
    sub_activity: str


def _fields(line: str) -> list[str]:
    parts = [p.strip() for p in line.strip().split(",")]
    return parts[:-1] if parts and parts[-1] == "" else parts  # the files end lines with a comma


def parse_skeleton(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(frames (N,), joint positions (N, 15, 3) in m)`` of one skeleton file."""
    frames, pos = [], []
    ended = False
    for no, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        if line.strip() == "END":
            ended = True
            break
        vals = _fields(line)
        if len(vals) != N_VALUES:
            raise DatasetError(f"{path}:{no}: expected {N_VALUES} comma-separated values, got {len(vals)}")
        try:
            v = np.array(vals, dtype=float)
        except ValueError as e:
            raise DatasetError(f"{path}:{no}: not a number ({e})") from None
        ori = v[1 : 1 + 14 * N_ORI_JOINTS].reshape(N_ORI_JOINTS, 14)
        rest = v[1 + 14 * N_ORI_JOINTS :].reshape(N_JOINTS - N_ORI_JOINTS, 4)
        frames.append(int(v[0]))
        pos.append(np.concatenate([ori[:, 10:13], rest[:, :3]]) / 1000.0)
    if not ended:
        raise DatasetError(f"{path}: the last line must be END (file truncated?)")
    return np.array(frames), np.array(pos).reshape(-1, N_JOINTS, 3)


def parse_labeling(path: Path) -> list[Segment]:
    out = []
    for no, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        f = _fields(line)
        if len(f) < 4 or not f[1].isdigit() or not f[2].isdigit():
            raise DatasetError(
                f"{path}:{no}: expected video_id,start_frame,end_frame,sub_activity,..., got {line!r}"
            )
        if f[3] not in SUB_ACTIVITIES:
            raise DatasetError(
                f"{path}:{no}: unknown sub-activity {f[3]!r} (known: {', '.join(SUB_ACTIVITIES)})"
            )
        out.append(Segment(f[0], int(f[1]), int(f[2]), f[3]))
    return out


def parse_activity_labels(path: Path) -> dict[str, dict]:
    out = {}
    for no, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        f = _fields(line)
        if len(f) < 3:
            raise DatasetError(f"{path}:{no}: expected video_id,activity,subject,objects..., got {line!r}")
        objects = {}
        for item in f[3:]:
            k, sep, name = item.partition(":")
            if not sep or not k.isdigit():
                raise DatasetError(f"{path}:{no}: object entry {item!r} is not id:type")
            objects[int(k)] = name
        out[f[0]] = {"activity": f[1], "subject": f[2], "objects": objects}
    return out


def parse_objects(path: Path) -> np.ndarray:
    """``(N, 6)``: frame, object id, x1, y1, x2, y2 of one object file."""
    rows = []
    for no, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip() or line.strip() == "END":
            continue
        f = _fields(line)
        try:
            rows.append([float(x) for x in f[:6]])
        except ValueError as e:
            raise DatasetError(f"{path}:{no}: not a number ({e})") from None
        if len(f) < 6:
            raise DatasetError(f"{path}:{no}: expected frame,object_id,x1,y1,x2,y2,..., got {len(f)} values")
    return np.array(rows).reshape(-1, 6)


def hand_track(frames: np.ndarray, pos: np.ndarray, seg: Segment, path: Path) -> np.ndarray:
    """Positions (T, 3) of the hand that travels further during ``seg``."""
    m = (frames >= seg.start) & (frames <= seg.end)
    if m.sum() < 3:
        raise DatasetError(
            f"{path}: segment {seg.start}-{seg.end} ({seg.sub_activity}) has {int(m.sum())} frames"
        )
    hands = pos[m][:, [LEFT_HAND, RIGHT_HAND]]
    travel = np.linalg.norm(np.diff(hands, axis=0), axis=-1).sum(0)
    return hands[:, int(travel.argmax())]


def collect(root: Path) -> list[dict]:
    """Every non-null segment under ``root``: hand track, candidate goals and their classes."""
    label_files = sorted(root.rglob("activityLabel.txt"))
    if not label_files:
        raise DatasetError(f"{root}: no activityLabel.txt found (expected the CAD-120 annotation folders)")
    segments = []
    for lab in label_files:
        videos = parse_activity_labels(lab)
        labeling = lab.parent / "labeling.txt"
        if not labeling.is_file():
            raise DatasetError(f"{lab.parent}: labeling.txt is missing")
        by_video: dict[str, list[Segment]] = {}
        for seg in parse_labeling(labeling):
            if seg.video not in videos:
                raise DatasetError(f"{labeling}: video {seg.video} is not in {lab}")
            by_video.setdefault(seg.video, []).append(seg)
        for vid, segs in by_video.items():
            skel = lab.parent / f"{vid}.txt"
            if not skel.is_file():
                raise DatasetError(f"{lab.parent}: skeleton file {skel.name} of video {vid} is missing")
            frames, pos = parse_skeleton(skel)
            tracks = [hand_track(frames, pos, s, skel) for s in segs]
            goals = np.array([t[-1] for t in tracks])
            classes = [SUB_ACTIVITIES.index(s.sub_activity) for s in segs]
            if len(goals) > MAX_GOALS:
                raise DatasetError(
                    f"{labeling}: video {vid} has {len(goals)} segments, at most {MAX_GOALS} supported"
                )
            for k, (s, t) in enumerate(zip(segs, tracks, strict=True)):
                if s.sub_activity != "null":
                    m = (frames >= s.start) & (frames <= s.end)
                    segments.append({"video": vid, "activity": videos[vid]["activity"], "segment": s, "track": t,
                                     "skeleton": pos[m], "goals": goals, "goal": k, "classes": classes})  # fmt: skip
    return segments


def split(segments: list[dict], seed: int, test_fraction: float = 0.1) -> list[int]:
    """``layout`` per segment: 10 % of each sub-activity (at least one when it has 2+) for testing."""
    rng = np.random.default_rng(seed)
    layout = [0] * len(segments)
    for sa in SUB_ACTIVITIES:
        idx = [i for i, s in enumerate(segments) if s["segment"].sub_activity == sa]
        n_test = max(1, round(test_fraction * len(idx))) if len(idx) >= 2 else 0
        for i in rng.permutation(idx)[:n_test]:
            layout[int(i)] = 1
    return layout


def write_dataset(segments: list[dict], layout: list[int], out: Path, source: Path) -> int:
    from tqdm import tqdm

    spec = DatasetSpec(
        KIND, FPS, features(), None, {"source": str(source), "sub_activities": list(SUB_ACTIVITIES)}
    )
    with Recorder(out, spec) as rec:
        for s, lay in tqdm(list(zip(segments, layout, strict=True)), desc="import cad120", unit="segment"):
            goals = np.zeros((MAX_GOALS, 3), np.float32)
            goals[: len(s["goals"])] = s["goals"]
            classes = np.full(MAX_GOALS, -1, np.int64)
            classes[: len(s["classes"])] = s["classes"]
            sa = s["segment"].sub_activity
            for p, sk in zip(s["track"], s["skeleton"], strict=True):
                rec.add_frame({
                    "observation.eef_pos": p.astype(np.float32), "observation.skeleton": sk.reshape(-1).astype(np.float32),
                    "goal_index": np.array([s["goal"]]), "goal_positions": goals.reshape(-1), "goal_classes": classes,
                    "sub_activity": np.array([SUB_ACTIVITIES.index(sa)]), "layout": np.array([lay]), "task": sa,
                    "n_goals": np.array([len(s["goals"])]),
                })  # fmt: skip
            rec.save_episode({"video": s["video"], "activity": s["activity"], "sub_activity": sa,
                              "start_frame": s["segment"].start, "end_frame": s["segment"].end, "layout": lay})  # fmt: skip
    return len(segments)


def write_fixture(root: Path, rng: np.random.Generator, videos: int = 2, segments: int = 4) -> Path:
    """A small CAD-120-format folder (exact file layouts above) with smooth reaching hand motions."""
    folder = root / "Subject1_annotations" / "arranging_objects"
    folder.mkdir(parents=True, exist_ok=True)
    acts, labs = [], []
    names = [s for s in SUB_ACTIVITIES if s != "null"]
    for v in range(videos):
        vid = f"05101{v:05d}"
        acts.append(f"{vid},arranging_objects,Subject1,1:bowl,2:cup,")
        lines, frame, hand = [], 1, np.array([200.0, -100.0, 2000.0])
        for k in range(segments):
            n = int(rng.integers(25, 45))
            sa = "null" if k == segments - 1 else names[(v + k) % len(names)]
            labs.append(f"{vid},{frame},{frame + n - 1},{sa},reachable,")
            target = hand + rng.normal(0, 250, 3)
            u = np.linspace(0, 1, n)
            s = u**3 * (10 - 15 * u + 6 * u**2)
            for i in range(n):
                p = hand + s[i] * (target - hand) + rng.normal(0, 8, 3)
                lines.append(_skeleton_line(frame + i, p, rng))
            frame, hand = frame + n, target
        (folder / f"{vid}.txt").write_text("\n".join([*lines, "END", ""]))
        obj = [f"{f},1,{100 + f % 7},{120},{180},{200},1,0,0,0,1,0," for f in range(1, frame)]
        (folder / f"{vid}_obj1.txt").write_text("\n".join(obj) + "\n")
    (folder / "activityLabel.txt").write_text("\n".join(acts) + "\n")
    (folder / "labeling.txt").write_text("\n".join(labs) + "\n")
    return root


def _skeleton_line(frame: int, right_hand_mm: np.ndarray, rng: np.random.Generator) -> str:
    base = np.array([0.0, 0.0, 2200.0])
    vals: list[float] = [float(frame)]
    for j in range(N_ORI_JOINTS):
        p = base + rng.normal(0, 5, 3) + [0, 400 - 60 * j, 0]
        vals += [1, 0, 0, 0, 1, 0, 0, 0, 1, 1, *p.tolist(), 1]
    for j in range(N_JOINTS - N_ORI_JOINTS):
        p = (
            right_hand_mm
            if j == 1
            else base + np.array([-300.0 + 200 * j, -200.0, 0.0]) + rng.normal(0, 5, 3)
        )
        vals += [*np.asarray(p).tolist(), 1]
    return ",".join(f"{x:.4f}" for x in vals) + ","


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "dir", type=Path, metavar="DIR", help="CAD-120 annotation folder (searched recursively)"
    )
    parser.add_argument("--out", type=Path, default=Path("datasets/cad120"), help="dataset folder to write")
    parser.add_argument("--seed", type=int, default=0, help="seed of the 90/10 split per sub-activity")


def run(args: argparse.Namespace) -> int:

    with RunLog("import-cad120", config={"dir": str(args.dir), "out": str(args.out)}, seed=args.seed) as log:
        segments = collect(args.dir)
        layout = split(segments, args.seed)
        n = write_dataset(segments, layout, args.out, args.dir)
        log.add_output(args.out, "CAD-120 goal-trajectory dataset")
        log.summary(segments=n, train=layout.count(0), test=layout.count(1))
    print(
        f"imported {n} CAD-120 segments ({layout.count(0)} train, {layout.count(1)} test) -> {args.out}; run log {log.dir}"
    )
    return 0
