"""A table of bad inputs to every ``mimic`` command: each one is refused with a message naming
what was wrong, a non-zero exit status, no Python traceback, and nothing written where it was
refused.

Every case runs the real CLI (:func:`mimic.cli.main`) in this process, in a fresh temporary
working folder (so a default output folder such as ``datasets/<kind>`` would land there and be
seen). Placeholders in a case's arguments:

* ``{ds}``: a fresh copy of a small mimic dataset (kind ``fake``: 2 episodes x 6 frames, two
  joints with limits), first changed by the case's ``damage``;
* ``{motion}``: a fresh copy of a small ``baxter-motion`` dataset (1 episode x 10 frames), changed
  by ``damage`` too;
* ``{ckpt}``: a fresh policy checkpoint (type ``correspondence``), changed by ``damage``;
* ``{tmp}``: the working folder; ``{new}``: a path in it that must still not exist afterwards;
* files the case's ``files`` names (relative to ``{tmp}``) are written first.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mimic.cli import main
from mimic.data.recorder import Recorder
from mimic.policies.checkpoint import save_checkpoint

sys.path.insert(0, str(Path(__file__).resolve().parent / "data"))
from fake_kind import FakeConfig, FakeSource

DATA0 = "data/chunk-000/file-000.parquet"
DATA1 = "data/chunk-000/file-001.parquet"
INFO = "meta/info.json"


@dataclass(frozen=True)
class Case:
    """One bad input: the arguments, the exit status and a part of the message expected."""

    id: str
    argv: str  # split on spaces after the placeholders are filled in
    message: str  # a substring of stderr
    code: int = 2
    damage: Callable[[Path], None] | None = None  # applied to {ds} / {motion} / {ckpt}
    files: dict[str, str | bytes] = field(default_factory=dict)


# -- damages ---------------------------------------------------------------------------------------


def _info(**changes: object) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        info = json.loads((root / INFO).read_text())
        for key, value in changes.items():
            if value is None:
                info.pop(key, None)
            else:
                info[key] = value
        (root / INFO).write_text(json.dumps(info))

    return damage


def _write(rel: str, content: str | bytes) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)

    return damage


def _delete(rel: str) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        path = root / rel
        shutil.rmtree(path) if path.is_dir() else path.unlink()

    return damage


def _truncate(rel: str, keep: int = 100) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        path = root / rel
        path.write_bytes(path.read_bytes()[:keep])

    return damage


def _damage_middle(rel: str) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        path = root / rel
        data = bytearray(path.read_bytes())
        mid = len(data) // 2
        data[mid : mid + 64] = b"\xff" * 64
        path.write_bytes(bytes(data))

    return damage


def _column(key: str, change: Callable[[np.ndarray], None], rel: str = DATA0) -> Callable[[Path], None]:
    """Rewrite one fixed-size-list column of a data file (``change`` edits the (T, n) values)."""

    def damage(root: Path) -> None:
        path = root / rel
        table = pq.read_table(path)
        col = table.column(key).combine_chunks()
        n = col.type.list_size
        values = np.asarray(col.flatten().to_numpy(zero_copy_only=False)).reshape(-1, n).copy()
        change(values)
        arr = pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1), col.type.value_type), n)
        pq.write_table(table.set_column(table.schema.get_field_index(key), key, arr), path)

    return damage


def _set(t: int, j: int, value: float) -> Callable[[np.ndarray], None]:
    def change(values: np.ndarray) -> None:
        values[t, j] = value

    return change


def _scalar_column(key: str, values: list[float], rel: str = DATA0) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        path = root / rel
        table = pq.read_table(path)
        i = table.schema.get_field_index(key)
        pq.write_table(table.set_column(i, key, pa.array(values, table.schema.field(key).type)), path)

    return damage


def _extra_column(root: Path) -> None:
    path = root / DATA0
    table = pq.read_table(path)
    pq.write_table(table.append_column("bogus", pa.array([0.0] * len(table))), path)


def _feature_shape(root: Path) -> None:
    info = json.loads((root / INFO).read_text())
    info["features"]["action"]["shape"] = [3]
    (root / INFO).write_text(json.dumps(info))


def _ckpt_config(**changes: object) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        doc = json.loads((root / "config.json").read_text())
        for key, value in changes.items():
            if value is None:
                doc.pop(key, None)
            else:
                doc[key] = value
        (root / "config.json").write_text(json.dumps(doc))

    return damage


def _chain(*damages: Callable[[Path], None]) -> Callable[[Path], None]:
    def damage(root: Path) -> None:
        for d in damages:
            d(root)

    return damage


NAN_ACTION = _column("action", _set(2, 1, float("nan")))
PAST_LIMIT = _column("action", _set(1, 0, 5.0))
BAD_TOML = "[baxter-motion\nepisode_s = 1\n"
STEPS = [0.0, 0.1, 0.2, 0.1, 0.4, 0.5]

CASES: list[Case] = [
    # -- mimic itself ------------------------------------------------------------------------------
    Case("cli-unknown-command", "nosuch", "invalid choice: 'nosuch'"),
    # -- record: generic options ---------------------------------------------------------------------
    Case("record-unknown-kind", "record nope --root {new}", "unknown dataset kind 'nope'"),
    Case("record-negative-seed", "record baxter-motion --root {new} --seed -5", "--seed: must be a non-negative integer, got -5"),
    Case("record-seed-not-int", "record baxter-motion --root {new} --seed abc", "--seed: must be a non-negative integer, got 'abc'"),
    Case("record-zero-episodes", "record baxter-motion --root {new} --episodes 0", "--episodes must be >= 1, got 0"),
    Case("record-negative-episodes", "record baxter-motion --root {new} --episodes -3", "--episodes must be >= 1, got -3"),
    Case("record-episodes-not-int", "record baxter-motion --root {new} --episodes two", "--episodes: invalid int value: 'two'"),
    Case("record-missing-recipe", "record baxter-motion --root {new} --config {tmp}/none.toml", "none.toml does not exist"),
    Case("record-recipe-bad-toml", "record baxter-motion --root {new} --config {tmp}/r.toml", "r.toml: not valid TOML", files={"r.toml": BAD_TOML}),
    Case("record-recipe-other-table", "record baxter-motion --root {new} --config {tmp}/r.toml", "unknown key(s) 'vive-baxter'", files={"r.toml": "[vive-baxter]\nscale = 'small'\n"}),
    Case("record-recipe-no-table", "record baxter-motion --root {new} --config {tmp}/r.toml", "no [baxter-motion] table", files={"r.toml": ""}),
    Case("record-recipe-inf", "record baxter-motion --root {new} --config {tmp}/r.toml", "key 'episode_s' must be a finite number, got inf", files={"r.toml": "[baxter-motion]\nepisode_s = inf\n"}),
    Case("record-recipe-nan", "record baxter-motion --root {new} --config {tmp}/r.toml", "key 'max_speed_rad_s' must be a finite number, got nan", files={"r.toml": "[baxter-motion]\nmax_speed_rad_s = nan\n"}),
    Case("record-recipe-fps-zero", "record baxter-motion --root {new} --config {tmp}/r.toml", "fps must be in 1..500, got 0", files={"r.toml": "[baxter-motion]\nfps = 0\n"}),
    Case("record-recipe-fps-type", "record baxter-motion --root {new} --config {tmp}/r.toml", "key 'fps' must be int, got 'fast'", files={"r.toml": "[baxter-motion]\nfps = 'fast'\n"}),
    Case("record-recipe-unknown-key", "record baxter-motion --root {new} --config {tmp}/r.toml", "unknown key 'bogus'", files={"r.toml": "[baxter-motion]\nbogus = 1\n"}),
    Case("record-recipe-segments", "record baxter-motion --root {new} --config {tmp}/r.toml", "need 0 < min_segment_s <= max_segment_s, got 5.0, 1.0", files={"r.toml": "[baxter-motion]\nmin_segment_s = 5.0\nmax_segment_s = 1.0\n"}),
    Case("record-negative-episode-seconds", "record baxter-motion --root {new} --episode-seconds -1", "episode_s must be > 0, got -1.0"),
    Case("record-nan-episode-seconds", "record baxter-motion --root {new} --episode-seconds nan", "--episode-seconds must be a finite number, got nan"),
    Case("record-inf-episode-seconds", "record baxter-motion --root {new} --episode-seconds inf", "--episode-seconds must be a finite number, got inf"),
    Case("record-root-is-a-file", "record baxter-motion --root {tmp}/f --episode-seconds 0.2", "is a file, not a dataset folder", files={"f": "x"}),
    Case("record-root-not-empty", "record baxter-motion --root {ds} --episode-seconds 0.2", "already exists and is not empty; use --resume"),
    Case("record-resume-other-spec", "record baxter-motion --root {ds} --resume --episode-seconds 0.2", "does not match this recording"),
    Case("record-resume-not-a-dataset", "record baxter-motion --root {tmp}/d --resume --episode-seconds 0.2", "meta/info.json is missing", files={"d/notes.txt": "x"}),
    Case("record-resume-crashed", "record baxter-motion --root {motion} --resume --episode-seconds 0.5", "an earlier recording was interrupted", damage=_write("images/x.png", b"")),
    # -- record: the kinds' own options ---------------------------------------------------------------
    Case("record-mop-video-root", "record mop-video --root {new} --raw {tmp}/raw", "--root has no effect"),
    Case("record-mop-video-resume", "record mop-video --resume --raw {new}", "--resume has no effect"),
    Case("record-mop-video-episodes", "record mop-video --episodes 2 --raw {new}", "--episodes has no effect"),
    Case("record-mop-video-no-raw", "record mop-video", "the following arguments are required: --raw"),
    Case("record-mop-video-takes-zero", "record mop-video --raw {new} --takes 0", "takes must be >= 1, got 0"),
    Case("record-mop-video-bad-motion", "record mop-video --raw {new} --motions bogus", "motions must be a non-empty subset of ['sawtooth'"),
    Case("record-mop-video-seed", "record mop-video --raw {new} --seed -1", "--seed: must be a non-negative integer, got -1"),
    Case("record-vive-demonstrators-zero", "record vive-baxter --root {new} --demonstrators 0", "demonstrators must be in 2..100, got 0"),
    Case("record-vive-session-nan", "record vive-baxter --root {new} --session-seconds nan", "--session-seconds must be a finite number, got nan"),
    Case("record-vive-bad-scale", "record vive-baxter --root {new} --scale huge", "invalid choice: 'huge'"),
    Case("record-pointing-operators-zero", "record pointing --root {new} --operators 0", "operators must be 1..100, got 0"),
    Case("record-pointing-goals-used", "record pointing --root {new} --goals-used 99", "goals_used must be 1..10, got 99"),
    Case("record-pick-place-image-size", "record pick-place --root {new} --image-size 3", "image_size must be in 16..512, got 3"),
    Case("record-pick-place-camera", "record pick-place --root {new} --camera nosuchcam --episodes 1", "has no camera 'nosuchcam' (observation.images.nosuchcam); its cameras: frontview"),
    # -- import ------------------------------------------------------------------------------------------
    Case("import-unknown", "import nosuch", "invalid choice: 'nosuch'"),
    Case("import-cad120-missing-dir", "import cad120 {tmp}/none --out {new}", "{tmp}/none: no activityLabel.txt found"),
    Case("import-cad120-empty-dir", "import cad120 {tmp}/empty --out {new}", "{tmp}/empty: no activityLabel.txt found", files={"empty/.keep": ""}),
    Case("import-cad120-bad-labels", "import cad120 {tmp}/cad --out {new}", "activityLabel.txt:1: object entry 'cup' is not id:type", files={"cad/Subject1_annotations/task/0510175411.txt": "1,2,3,oops\n", "cad/Subject1_annotations/task/labeling.txt": "0510175411,1,10,reaching,cup\n", "cad/Subject1_annotations/task/activityLabel.txt": "0510175411,task,subject1,cup\n"}),
    Case("import-cad120-seed", "import cad120 {tmp}/empty --out {new} --seed -1", "--seed must be a non-negative integer, got -1", files={"empty/.keep": ""}),
    Case("import-mop-videos-missing", "import mop-videos {tmp}/none --root {new}", "raw footage folder {tmp}/none does not exist"),
    Case("import-mop-videos-empty", "import mop-videos {tmp}/empty --root {new}", "{tmp}/empty: no take folders with two video files", files={"empty/.keep": ""}),
    Case("import-mop-videos-size", "import mop-videos {tmp}/empty --root {new} --size 0", "--size must be in 32..512, got 0", files={"empty/.keep": ""}),
    Case("import-mop-videos-garbage-video", "import mop-videos {tmp}/raw --root {new}", "first.mp4: OpenCV cannot decode this file", files={"raw/take1/third.mp4": b"not a video", "raw/take1/first.mp4": b"not a video"}),
    Case("import-ros2-missing-bag", "import ros2-bag {tmp}/none.mcap --map {map} --kind baxter-motion --root {new}", "bag {tmp}/none.mcap does not exist"),
    Case("import-ros2-map-no-fps", "import ros2-bag {tmp}/b.mcap --map {tmp}/m.toml --kind baxter-motion --root {new}", "m.toml: missing key 'fps' (required)", files={"b.mcap": b"x", "m.toml": "task = 'x'\n"}),
    Case("import-ros2-map-unknown-key", "import ros2-bag {tmp}/b.mcap --map {tmp}/m.toml --kind baxter-motion --root {new}", "unknown key 'topics'", files={"b.mcap": b"x", "m.toml": "fps = 10\n[topics]\na = 1\n"}),
    Case("import-ros2-missing-map", "import ros2-bag {tmp}/b.mcap --map {tmp}/none.toml --kind baxter-motion --root {new}", "map file {tmp}/none.toml does not exist", files={"b.mcap": b"x"}),
    Case("import-ros2-bad-map", "import ros2-bag {tmp}/b.mcap --map {tmp}/m.toml --kind baxter-motion --root {new}", "m.toml: not valid TOML", files={"b.mcap": b"x", "m.toml": "[[topic\n"}),
    Case("import-ros2-unknown-kind", "import ros2-bag {tmp}/b.mcap --map {map} --kind nosuch --root {new}", "unknown dataset kind 'nosuch'", files={"b.mcap": b"x"}),
    Case("import-ros2-nan-tolerance", "import ros2-bag {tmp}/b.mcap --map {tmp}/m.toml --kind baxter-motion --root {new} --tolerance-ms nan", "--tolerance-ms must be a finite number, got nan", files={"b.mcap": b"x", "m.toml": ""}),
    Case("import-ros2-garbage-bag", "import ros2-bag {tmp}/b.mcap --map {map} --kind baxter-motion --root {new}", "{tmp}/b.mcap is not an MCAP file", files={"b.mcap": b"this is not an mcap file"}),
    # -- dataset info ------------------------------------------------------------------------------------
    Case("info-missing", "dataset info {tmp}/none", "dataset folder {tmp}/none does not exist"),
    Case("info-a-file", "dataset info {tmp}/f", "is not a folder", files={"f": "x"}),
    Case("info-no-meta", "dataset info {tmp}/d", "is not a LeRobot dataset", files={"d/x": "x"}),
    Case("info-json-invalid", "dataset info {ds}", "info.json is not valid JSON", damage=_write(INFO, "{not json")),
    Case("info-json-array", "dataset info {ds}", "must hold a JSON object, got list", damage=_write(INFO, "[1, 2]")),
    Case("info-json-binary", "dataset info {ds}", "not UTF-8 text", damage=_write(INFO, b"\xff\xfe\x00")),
    Case("info-missing-fps", "dataset info {ds}", "missing key 'fps'", damage=_info(fps=None)),
    Case("info-fps-string", "dataset info {ds}", "key 'fps' must be a number, got 'fast'", damage=_info(fps="fast")),
    Case("info-old-version", "dataset info {ds}", "codebase_version is 'v2.1'", damage=_info(codebase_version="v2.1")),
    Case("info-bad-shape", "dataset info {ds}", "shape must be a list of positive integers", damage=_info(features={"action": {"dtype": "float32", "shape": [-2]}})),
    Case("info-tasks-damaged", "dataset info {ds}", "meta/tasks.parquet: unreadable task list", damage=_truncate("meta/tasks.parquet")),
    Case("info-mimic-json-invalid", "dataset info {ds}", "meta/mimic.json is not valid JSON", damage=_write("meta/mimic.json", "{oops")),
    # -- dataset validate -------------------------------------------------------------------------------
    Case("validate-missing", "dataset validate {tmp}/none", "does not exist"),
    Case("validate-nan-action", "dataset validate {ds}", "episode 0: 'action' has 1 non-finite value(s) (first at frame 2, dimension 'q2': nan)", damage=NAN_ACTION),
    Case("validate-fps-edited", "dataset validate {ds}", "differ from 1/fps = 0.04 s", damage=_info(fps=25)),
    Case("validate-data-deleted", "dataset validate {ds}", f"episode 1: its data file {DATA1} is missing", damage=_delete(DATA1)),
    Case("validate-data-truncated", "dataset validate {ds}", f"{DATA1}: unreadable, but it was complete when saved", damage=_truncate(DATA1)),
    Case("validate-data-damaged", "dataset validate {motion}", f"{DATA0}: unreadable, but it was complete when saved", damage=_damage_middle(DATA0)),
    Case("validate-deep-damaged", "dataset validate --deep {ds}", f"{DATA0}: SHA-256 ", damage=_damage_middle(DATA0)),
    Case("validate-stats-invalid", "dataset validate {ds}", "meta/stats.json is not valid JSON", damage=_write("meta/stats.json", "{")),
    Case("validate-total-episodes", "dataset validate {ds}", "total_episodes is 5, meta/episodes lists 2", damage=_info(total_episodes=5)),
    Case("validate-total-frames", "dataset validate {ds}", "total_frames is 99", damage=_info(total_frames=99)),
    Case("validate-jsonl-torn", "dataset validate {ds}", "line 3: not valid JSON (torn by a crash)", damage=lambda r: (r / "meta/mimic_episodes.jsonl").open("a").write('{"episode_ind')),
    Case("validate-extra-column", "dataset validate {ds}", "column(s) 'bogus' not declared in info.json features", damage=_extra_column),
    Case("validate-feature-shape", "dataset validate {ds}", "feature 'action' is float32[2] in the file, info.json says float32[3]", damage=_feature_shape),
    Case("validate-past-limit", "dataset validate {ds}", "'action' outside the joint limits at 1 frame(s) (joints q1)", damage=PAST_LIMIT),
    Case("validate-inf-state", "dataset validate {ds}", "'observation.state' has 1 non-finite value(s)", damage=_column("observation.state", _set(0, 3, float("inf")))),
    Case("validate-leftover-images", "dataset validate {ds}", "images: leftover PNG staging", damage=_write("images/x.png", b"")),
    Case("validate-episodes-meta-deleted", "dataset validate {ds}", "meta/episodes lists 1 episode(s)", damage=_delete("meta/episodes/chunk-000/file-001.parquet")),
    Case("validate-tasks-damaged", "dataset validate {ds}", "meta/tasks.parquet: unreadable parquet", damage=_truncate("meta/tasks.parquet")),
    Case("validate-timestamps", "dataset validate {ds}", "timestamps are not increasing", damage=_scalar_column("timestamp", STEPS)),
    Case("validate-mimic-json-invalid", "dataset validate {ds}", "meta/mimic.json is not valid JSON", damage=_write("meta/mimic.json", "{oops")),
    Case("validate-checksums-invalid", "dataset validate --deep {ds}", "meta/mimic_checksums.json: unreadable", damage=_write("meta/mimic_checksums.json", "{oops")),
    # -- dataset repair ----------------------------------------------------------------------------------
    Case("repair-missing", "dataset repair {tmp}/none", "does not exist"),
    Case("repair-damaged", "dataset repair {motion}", f"cannot repair {{tmp}}/motion: {DATA0}", damage=_damage_middle(DATA0)),
    Case("repair-nan", "dataset repair {ds}", "it restores files and counts, not values", damage=NAN_ACTION),
    Case("repair-source-missing", "dataset repair {ds} --source {tmp}/none", "source {tmp}/none has no meta/mimic.json"),
    Case("repair-source-not-dataset", "dataset repair {ds} --source {tmp}/d", "source {tmp}/d has no meta/mimic.json", files={"d/x": "x"}),
    Case("repair-info-no-checkpoint", "dataset repair {ds}", "and there is no meta/mimic_checkpoint.json to restore it from", damage=_chain(_write(INFO, "{oops"), _delete("meta/mimic_checkpoint.json"))),
    Case("repair-dry-run-damaged", "dataset repair --dry-run {motion}", f"cannot repair {{tmp}}/motion: {DATA0}", damage=_damage_middle(DATA0)),
    # -- dataset push / pull -----------------------------------------------------------------------------
    Case("push-missing", "dataset push {tmp}/none file://{new}", "dataset folder {tmp}/none does not exist"),
    Case("push-data-deleted", "dataset push {ds} file://{new} --no-progress", "not pushed", damage=_delete(DATA1)),
    Case("push-nan", "dataset push {ds} file://{new} --no-progress", "non-finite value", damage=NAN_ACTION),
    Case("push-bad-scheme", "dataset push {ds} nosuch://x/y --no-progress", "cannot open nosuch://x/y: Protocol not known: nosuch"),
    Case("push-bad-storage-option", "dataset push {ds} file://{new} --storage-option novalue --no-progress", "--storage-option 'novalue': expected KEY=VALUE"),
    Case("pull-missing", "dataset pull file://{tmp}/none {new} --no-progress", "file://{tmp}/none has no mimic-manifest.json"),
    Case("pull-not-pushed", "dataset pull file://{tmp}/d {new} --no-progress", "file://{tmp}/d has no mimic-manifest.json", files={"d/x": "x"}),
    # -- replay ------------------------------------------------------------------------------------------
    Case("replay-missing", "replay {tmp}/none --episode 0", "dataset folder {tmp}/none does not exist"),
    Case("replay-episode-range", "replay {motion} --episode 99 --mode kinematic", "episode 99 is out of range"),
    Case("replay-episode-negative", "replay {motion} --episode -1 --mode kinematic", "episode -1 is out of range"),
    Case("replay-episode-not-int", "replay {motion} --episode x", "--episode: invalid int value: 'x'"),
    Case("replay-no-episode", "replay {motion}", "the following arguments are required: --episode"),
    Case("replay-bad-mode", "replay {motion} --episode 0 --mode fast", "invalid choice: 'fast'"),
    Case("replay-nan", "replay {motion} --episode 0 --mode kinematic", "does not validate", damage=_column("action", _set(3, 2, float("nan")))),
    Case("replay-fps-edited", "replay {motion} --episode 0 --mode kinematic", "does not validate", damage=_info(fps=25)),
    Case("replay-threshold-nan", "replay {motion} --episode 0 --threshold-joint-rad nan", "--threshold-joint-rad must be a finite number, got nan"),
    Case("replay-unknown-camera", "replay {motion} --episode 0 --mode kinematic --camera nosuchcam", "unknown camera 'nosuchcam'"),
    Case("replay-unknown-robot", "replay {ds} --episode 0 --mode kinematic", "unknown robot 'fake-arm'"),
    Case("replay-no-mimic-json", "replay {motion} --episode 0", "meta/mimic.json is missing", damage=_delete("meta/mimic.json")),
    Case("replay-no-initial-state", "replay {motion} --episode 0 --mode dynamic", "has no initial_state", damage=_write("meta/mimic_episodes.jsonl", '{"episode_index": 0}\n')),
    # -- train -------------------------------------------------------------------------------------------
    Case("train-unknown", "train nosuch", "invalid choice: 'nosuch'"),
    Case("train-threads-zero", "train correspondence --dataset {ds} --threads 0 --out {new}", "--threads: must be an integer >= 1, got 0"),
    Case("train-threads-negative", "train correspondence --dataset {ds} --threads -2 --out {new}", "--threads: must be an integer >= 1, got -2"),
    Case("train-corr-missing-dataset", "train correspondence --dataset {tmp}/none --out {new}", "dataset folder {tmp}/none does not exist"),
    Case("train-corr-wrong-kind", "train correspondence --dataset {ds} --out {new}", "{tmp}/ds: not a vive-baxter dataset, features missing: observation.eef, demonstrator"),
    Case("train-corr-bad-toml", "train correspondence --dataset {ds} --config {tmp}/r.toml --out {new}", "r.toml: not valid TOML", files={"r.toml": "[[x\n"}),
    Case("train-corr-unknown-key", "train correspondence --dataset {ds} --config {tmp}/r.toml --out {new}", "unknown key 'bogus'", files={"r.toml": "bogus = 1\n"}),
    Case("train-corr-nan-key", "train correspondence --dataset {ds} --config {tmp}/r.toml --out {new}", "must be a finite number, got nan", files={"r.toml": "[mlp]\nlr = nan\n"}),
    Case("train-corr-out-file", "train correspondence --dataset {ds} --out {tmp}/f", "is a file, not a checkpoint folder", files={"f": "x"}),
    Case("train-corr-bad-model", "train correspondence --dataset {ds} --model nosuch --out {new}", "invalid choice: 'nosuch'"),
    Case("train-goal-missing-dataset", "train goal-ioc --dataset {tmp}/none --objective goal --out {new}", "dataset folder {tmp}/none does not exist"),
    Case("train-goal-wrong-kind", "train goal-ioc --dataset {ds} --objective goal --out {new}", "{tmp}/ds: not a goal dataset; missing feature(s)"),
    Case("train-goal-bad-gradient", "train goal-ioc --simulate small --objective goal --gradient nosuch --out {new}", "invalid choice: 'nosuch'"),
    Case("train-goal-no-objective", "train goal-ioc --simulate small --out {new}", "the following arguments are required: --objective"),
    Case("train-tcn-missing-dataset", "train tcn --dataset {tmp}/none --out {new}", "dataset folder {tmp}/none does not exist"),
    Case("train-tcn-wrong-kind", "train tcn --dataset {ds} --out {new}", "the TCN needs video features observation.images.third_person"),
    Case("train-tcn-steps-zero", "train tcn --dataset {ds} --steps 0 --out {new}", "batch_size and steps must be >= 1"),
    Case("train-pilqr-missing-tcn", "train pilqr --dataset {ds} --tcn {tmp}/none --out {new}", "{tmp}/none: config.json is missing"),
    Case("train-pilqr-samples-zero", "train pilqr --dataset {ds} --tcn {ckpt} --samples 0 --out {new}", "samples must be >= 2, got 0"),
    Case("train-tracking-missing-dataset", "train mop-tracking --dataset {tmp}/none --out {new}", "dataset folder {tmp}/none does not exist"),
    Case("train-tracking-init-box", "train mop-tracking --dataset {ds} --init-box 1,2 --out {new}", "--init-box must be 4 comma-separated numbers, got 2"),
    Case("train-tracking-px-nan", "train mop-tracking --dataset {ds} --px-per-m nan --out {new}", "--px-per-m must be a finite number, got nan"),
    Case("train-tracking-wrong-kind", "train mop-tracking --dataset {ds} --out {new}", "no episode with task 'scrub'"),
    # -- eval --------------------------------------------------------------------------------------------
    Case("eval-unknown", "eval nosuch", "invalid choice: 'nosuch'"),
    Case("eval-corr-missing-dataset", "eval correspondence --dataset {tmp}/none --policies {ckpt} --out {new}", "dataset folder {tmp}/none does not exist"),
    Case("eval-corr-wrong-kind", "eval correspondence --dataset {ds} --policies {tmp}/none --out {new}", "not a vive-baxter dataset, features missing"),
    Case("eval-corr-max-folds", "eval correspondence --dataset {ds} --cv --max-folds 0 --out {new}", "--max-folds must be >= 1, got 0"),
    Case("eval-corr-threads", "eval correspondence --dataset {ds} --threads 0 --out {new}", "--threads: must be an integer >= 1, got 0"),
    Case("eval-goal-missing-policy", "eval goal-ioc --simulate small --policies {tmp}/none --out {new}", "{tmp}/none: config.json is missing"),
    Case("eval-goal-wrong-dataset", "eval goal-ioc --dataset {ds} --policies {ckpt} --out {new}", "{tmp}/ckpt: checkpoint type is 'correspondence', expected goal-ioc"),
    Case("eval-mop-missing-checkpoint", "eval mop --checkpoint {tmp}/none --out {new}", "{tmp}/none: config.json is missing"),
    Case("eval-mop-size", "eval mop --checkpoint {ckpt} --size 0 --out {new}", "--size must be in 32..512, got 0"),
    # -- teleop ------------------------------------------------------------------------------------------
    Case("teleop-unknown", "teleop nosuch", "invalid choice: 'nosuch'"),
    Case("teleop-max-seconds-nan", "teleop pick-place --max-seconds nan", "--max-seconds must be a finite number, got nan"),
    Case("teleop-max-seconds-inf", "teleop pick-place --max-seconds inf", "--max-seconds must be a finite number, got inf"),
    Case("teleop-nothing-to-run", "teleop pick-place", "give --policy DIR... and/or --true-ik"),
    Case("teleop-operators-zero", "teleop pick-place --true-ik --operators 0", "--operators and --trials must be >= 1"),
    Case("teleop-missing-policy", "teleop pick-place --policy {tmp}/none --trials 1 --operators 1", "{tmp}/none: config.json is missing"),
    Case("teleop-wrong-policy-tensors", "teleop pick-place --policy {ckpt} --trials 1 --operators 1", "missing tensor 'W' (the linear map)"),
    Case("teleop-true-ik-no-dataset", "teleop pick-place --true-ik --camera-hz 0", "true-ik: no training dataset recorded; give --dataset"),
    Case("teleop-record-exists", "teleop pick-place --true-ik --camera-hz 0 --record {ds}", "{tmp}/ds already exists and is not empty; use --resume to append to it"),
    Case("teleop-record-below-a-file", "teleop pick-place --true-ik --camera-hz 0 --record {tmp}/f/trials", "cannot create the dataset folder {tmp}/f/trials", files={"f": "x"}),
    Case("teleop-record-then-bad-policy", "teleop pick-place --true-ik --camera-hz 0 --record {new}", "true-ik: no training dataset recorded; give --dataset"),
    Case("teleop-record-option-alone", "teleop pick-place --true-ik --resume --record-box-state", "--resume, --record-box-state: only with --record DIR"),
    Case("teleop-record-image-size", "teleop pick-place --true-ik --record {new} --record-image-size 8", "--record-image-size must be in 16..512, got 8"),
    Case("teleop-record-no-cameras", "teleop pick-place --true-ik --record {new} --record-no-cameras", "--record-no-cameras needs --record-box-state"),
    Case("teleop-record-unknown-camera", "teleop pick-place --true-ik --record {new} --record-camera wrist", "unknown camera (--record-camera) 'wrist'; known: "),
    Case("teleop-record-too-short", "teleop pick-place --true-ik --record {new} --max-seconds 0.01", "--max-seconds 0.01 is shorter than one frame of the dataset"),
    Case("teleop-pointing-missing", "teleop pointing --predictor {tmp}/none", "{tmp}/none: config.json is missing"),
    Case("teleop-pointing-threshold", "teleop pointing --predictor {ckpt} --threshold nan", "--threshold must be a finite number, got nan"),
    Case("teleop-pointing-operators", "teleop pointing --predictor {ckpt} --operators 0", "--operators must be >= 1, got 0"),
    # -- policy ------------------------------------------------------------------------------------------
    Case("policy-info-missing", "policy info {tmp}/none", "config.json is missing"),
    Case("policy-info-bad-json", "policy info {ckpt}", "config.json: not valid JSON", damage=_write("config.json", "{oops")),
    Case("policy-info-no-type", "policy info {ckpt}", "config.json: no 'type' field; known policy types:", damage=_ckpt_config(type=None)),
    Case("policy-info-unknown-type", "policy info {ckpt}", "unknown policy type (in {tmp}/ckpt/config.json) 'nosuch'", damage=_ckpt_config(type="nosuch")),
    Case("policy-info-garbage-tensors", "policy info {ckpt}", "not a readable safetensors file", damage=_write("model.safetensors", b"garbage")),
    Case("policy-info-no-tensors", "policy info {ckpt}", "model.safetensors is missing", damage=_delete("model.safetensors")),
    Case("policy-export-missing", "policy export {tmp}/none {new}", "config.json is missing"),
    Case("policy-export-out-exists", "policy export {ckpt} {tmp}/o", "{tmp}/o exists; export writes a new folder (nothing was changed)", files={"o/x": "x"}),
    Case("policy-export-hash", "policy export {ckpt} {new}", "changed after it was saved", damage=_chain(_ckpt_config(model_sha256="0" * 64))),
    # -- view, runlog, bench, demo -----------------------------------------------------------------------
    Case("view-missing", "view {tmp}/none", "{tmp}/none does not exist (expected a run folder with run.rrd, or a .rrd file)"),
    Case("view-text-file", "view {tmp}/f.txt", "{tmp}/f.txt is not a .rrd file or a run folder", files={"f.txt": "x"}),
    Case("view-latest-none", "view latest", "no run folders with a run.rrd under"),
    Case("view-port", "view {tmp}/x.rrd --web --port 99999", "--port/--grpc-port must be in 1..65535, got 99999", files={"x.rrd": b"RRF2"}),
    Case("view-garbage-rrd", "view {tmp}/x.rrd", "x.rrd is not a rerun recording (it does not start with RRF", files={"x.rrd": b"garbage"}),
    Case("view-empty-rrd", "view {tmp}/x.rrd --web", "x.rrd is not a rerun recording", files={"x.rrd": b""}),
    Case("runlog-recover-missing", "runlog recover {tmp}/none", "{tmp}/none: not a mimic run folder"),
    Case("runlog-recover-file", "runlog recover {tmp}/f", "{tmp}/f: not a mimic run folder", files={"f": "x"}),
    Case("runlog-recover-no-run-json", "runlog recover {tmp}/d", "{tmp}/d: not a mimic run folder", files={"d/x": "x"}),
    Case("runlog-recover-bad-run-json", "runlog recover {tmp}/d", "d: not a mimic run folder (Expecting property name", files={"d/run.json": "{oops"}),
    Case("bench-unknown-suite", "bench --suite nosuch", "invalid choice: 'nosuch'"),
    Case("bench-json-missing-folder", "bench --suite goal --quick --json {tmp}/none/rows.json", "the folder {tmp}/none does not exist"),
    Case("bench-json-a-folder", "bench --suite goal --quick --json {tmp}/d", "--json {tmp}/d: is a folder", files={"d/x": "x"}),
    Case("demo-unknown-step", "demo --step nosuch", "invalid choice: 'nosuch'"),
    Case("demo-out-a-file", "demo --out {tmp}/f --step 1-foundation", "--out {tmp}/f is a file", files={"f": "x"}),
    Case("demo-negative-seed", "demo --out {new} --seed -1", "--seed: must be a non-negative integer, got -1"),
]  # fmt: skip


# -- fixtures ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """The pristine datasets and checkpoint the cases copy (made once for the whole table)."""
    return make_datasets(tmp_path_factory.mktemp("bad-inputs"))


def make_datasets(base: Path) -> dict[str, Path]:
    fake = base / "fake"
    src = FakeSource(FakeConfig(frames=6))
    with Recorder(fake, src.spec()) as rec:
        for i in range(2):
            for frame in src.episode(i, np.random.default_rng([0, i])):
                rec.add_frame(frame)
            rec.save_episode(src.episode_meta())
    motion = base / "motion"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MIMIC_RECORDINGS", str(base / "recordings"))
        argv = [
            "record",
            "baxter-motion",
            "--root",
            str(motion),
            "--episodes",
            "1",
            "--episode-seconds",
            "0.5",
        ]
        assert main(argv) == 0
    ckpt = base / "ckpt"
    save_checkpoint(ckpt, "correspondence", {"model": "linear"}, {"w": np.zeros((3, 2), np.float32)})
    bag_map = base / "map.toml"
    bag_map.write_text(
        'fps = 20\n[features."observation.state"]\ntopic = "/joint_states"\ntype = "sensor_msgs/JointState"\n'
        'joints = ["right_s0"]\n'
    )
    return {"ds": fake, "motion": motion, "ckpt": ckpt, "map": bag_map}


def _prepare(case: Case, datasets: dict[str, Path], tmp: Path) -> list[str]:
    values = {"tmp": str(tmp), "new": str(tmp / "new"), "map": str(datasets["map"])}
    for name in ("ds", "motion", "ckpt"):
        if "{" + name + "}" in case.argv:
            copy = tmp / name
            shutil.copytree(datasets[name], copy)
            if case.damage is not None:
                case.damage(copy)
            values[name] = str(copy)
    for rel, content in case.files.items():
        path = tmp / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    return case.argv.format(**values).split()


def run_case(case: Case, datasets: dict[str, Path], tmp: Path) -> int:
    """The exit status of ``mimic`` with the case's arguments (its messages go to stderr)."""
    argv = _prepare(case, datasets, tmp)
    try:
        return main(argv)
    except SystemExit as e:  # argparse's usage errors
        return e.code if isinstance(e.code, int) else 2


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_refused_by_name(case, datasets, tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code = run_case(case, datasets, work)
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    assert code != 0, f"exit 0 on bad input; stdout:\n{out}"
    assert code == case.code, err
    assert case.message.format(tmp=work) in err, err
    assert not (work / "new").exists(), "a refused command left its output behind"
    assert not (work / "datasets").exists() and not (work / "policies").exists()


def test_the_table_covers_every_command():
    words = {c.argv.split()[0] for c in CASES}
    assert {"record", "import", "dataset", "replay", "train", "eval", "teleop", "policy", "view"} <= words
    assert {"runlog", "bench", "demo"} <= words
    assert len(CASES) >= 100
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("cid", ["record-negative-seed", "info-json-invalid"])
def test_cases_through_a_real_process(cid, datasets, tmp_path):
    """The same refusals from ``python -m mimic.cli`` (exit status and stderr of a real process)."""
    case = next(c for c in CASES if c.id == cid)
    argv = _prepare(case, datasets, tmp_path)
    env = {**os.environ, "MIMIC_RECORDINGS": str(tmp_path / "recordings")}
    proc = subprocess.run(
        [sys.executable, "-m", "mimic.cli", *argv],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == case.code, proc.stderr
    assert case.message.format(tmp=tmp_path) in proc.stderr
    assert not (tmp_path / "new").exists()
