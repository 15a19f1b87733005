"""``mimic record KIND``: record a dataset of one kind (see ``mimic.plugins.RECORD_KINDS``).

The generic part lives here: ``--root`` (default ``datasets/<kind>``), ``--episodes``, ``--seed``,
``--config`` (a TOML recipe with one ``[<kind>]`` table, loaded by the kind), ``--resume``; a
progress bar over frames; a run log ``record`` with the per-frame state scalars (at about
``LOG_HZ``) and the summary; one summary line at the end. Episode ``i`` of a new dataset draws
from ``np.random.default_rng([seed, i])`` and records that key as ``"draw": [seed, i]`` in
``meta/mimic_episodes.jsonl``; a resumed recording continues past the largest draw the kept
episodes hold (:func:`next_draw`), so it never repeats one, also after episodes were deleted and
the rest renumbered by ``lerobot-edit-dataset``.
Ctrl-C discards only the episode in progress (exit status 130); the saved ones stay loadable.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mimic import plugins
from mimic.config import non_negative_int, read_toml
from mimic.data.recorder import Recorder
from mimic.data.spec import read_episode_meta
from mimic.errors import ConfigError, MimicError
from mimic.runlog import RunLog
from mimic.sources.base import DemonstrationSource, SizedDemonstrationSource

if TYPE_CHECKING:
    from tqdm import tqdm

    from mimic.data.recorder import Recorder
    from mimic.runlog import RunLog

LOG_HZ = 10.0  # state scalars logged to the run log per second of recording
VALUE_OPTIONS = ("--root", "--episodes", "--seed", "--config")  # generic options taking a value
DATASET_OPTIONS = ("root", "episodes", "resume")  # generic options a raw-footage kind has no use for


def next_draw(root: Path, seed: int, first: int) -> int:
    """The draw number of the first new episode of ``root``: past every kept episode's draw with the
    same base ``seed`` and at least ``first`` (the saved episode count).

    A line without ``"draw"`` was recorded before draws were stored; its draw was its index then
    (``mimic dataset repair --source`` stores the source index as the draw with an unknown seed).
    """
    draws = [first - 1]
    for meta in read_episode_meta(root):
        draw = meta.get("draw")
        if isinstance(draw, list) and len(draw) == 2 and isinstance(draw[1], int):
            if draw[0] is None or draw[0] == seed:
                draws.append(draw[1])
        elif isinstance(meta.get("episode_index"), int):
            draws.append(int(meta["episode_index"]))
    return max(draws) + 1


def _kind_word(argv: Sequence[str]) -> str | None:
    """The word after ``record`` that is not an option or an option's value."""
    words = list(argv)
    i = words.index("record") + 1 if "record" in words else 0
    while i < len(words):
        w = words[i]
        if w in VALUE_OPTIONS:
            i += 2
        elif w.startswith("-"):
            i += 1
        else:
            return w
    return None


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    kinds = plugins.RECORD_KINDS
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = (
        "dataset kinds:\n" + kinds.describe() + "\n\nRun `mimic record KIND --help` for a kind's options."
    )
    parser.add_argument("kind", metavar="KIND", help="dataset kind: " + ", ".join(kinds.names()))
    parser.add_argument("--root", type=Path, default=None, help="dataset folder (default: datasets/<KIND>)")
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="episodes to record (default: the kind's natural count, e.g. every demonstrator × arm; else 1)",
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help="base seed (>= 0); episode i of a new dataset uses [seed, i] (default 0)",
    )
    parser.add_argument(
        "--config", type=Path, default=None, metavar="FILE", help="TOML recipe with a [KIND] table"
    )
    parser.add_argument(
        "--resume", action="store_true", help="append to an existing dataset of the same spec"
    )
    kind = _kind_word(argv)
    if kind is None:
        return
    module = load_kind(kind)
    group = parser.add_argument_group(f"{kind} options")
    module.add_arguments(group, argv)


def load_kind(kind: str) -> Any:
    """The module of ``kind`` (an unknown kind lists the known ones)."""
    target = plugins.RECORD_KINDS.entry(kind).target  # UnknownNameError lists the known kinds
    try:
        return plugins.RECORD_KINDS.load(kind)
    except ModuleNotFoundError as e:
        if e.name is None or not target.startswith(e.name):
            raise
        raise MimicError(
            f"dataset kind {kind!r} is registered but its module {target} is not there yet"
        ) from e


def check_recipe(path: Path, kind: str) -> dict[str, Any]:
    """The recipe ``path`` as a dict; it must be TOML holding exactly one ``[kind]`` table."""
    data = read_toml(path)
    unknown = sorted(k for k in data if k != kind)
    if unknown:
        raise ConfigError(
            f"{path}: unknown key(s) {', '.join(map(repr, unknown))}; a {kind} recipe holds one [{kind}] table"
        )
    if not isinstance(data.get(kind), dict):
        raise ConfigError(f"{path}: no [{kind}] table (a {kind} recipe holds its settings there)")
    return data[kind]


def run(args: argparse.Namespace) -> int:
    module = load_kind(args.kind)
    if not hasattr(module, "make_source"):  # a kind that writes no dataset (e.g. raw footage)
        given = [f"--{k}" for k in DATASET_OPTIONS if getattr(args, k, None) not in (None, False)]
        if given:
            raise ConfigError(
                f"record {args.kind} writes raw footage, not a dataset: {', '.join(given)} "
                f"{'has' if len(given) == 1 else 'have'} no effect (see `mimic record {args.kind} --help`; "
                "a dataset is made from the footage by `mimic import`)"
            )
        return int(module.run(args) or 0)
    if args.episodes is not None and args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    recipe = check_recipe(args.config, args.kind) if args.config else {}
    root = args.root or Path("datasets") / args.kind
    source: DemonstrationSource = module.make_source(args)
    try:
        return _record(args, source, root, recipe)
    finally:
        source.close()


def _record(args: argparse.Namespace, source: DemonstrationSource, root: Path, recipe: dict[str, Any]) -> int:
    from tqdm import tqdm

    spec = source.spec()
    config = {
        "kind": args.kind,
        "root": str(root),
        "episodes": args.episodes,
        "resume": args.resume,
        "recipe": recipe,
    }
    stats = {"episodes": 0, "frames": 0}
    with (
        RunLog("record", config=config, seed=args.seed) as log,
        Recorder(root, spec, resume=args.resume) as rec,
    ):
        t0, first = time.monotonic(), rec.num_episodes
        if args.episodes is None:  # the source's natural size (demonstrators × arms, ...), less what exists
            if isinstance(source, SizedDemonstrationSource):
                args.episodes = max(source.default_episodes - first, 0)
            else:
                args.episodes = 1
        if rec.lock.took_over:
            print(
                f"mimic record: took over the lock of pid {rec.lock.took_over} (no longer running)",
                file=sys.stderr,
            )
        bar = tqdm(total=None, unit="frame", desc=f"record {args.kind}", dynamic_ncols=True)
        draw = next_draw(root, args.seed, first)
        try:
            for i in range(first, first + args.episodes):
                bar.set_postfix_str(f"episode {i - first + 1}/{args.episodes}")
                _record_episode(source, rec, log, (i, draw + i - first), args.seed, bar, stats)
                stats["episodes"] += 1
        except KeyboardInterrupt:
            bar.close()
            print(f"mimic record: interrupted; kept {rec.num_episodes} complete episode(s) in {root}")
            raise
        bar.close()
        dt = time.monotonic() - t0
        log.summary(
            **stats, seconds=round(dt, 3), frames_per_s=stats["frames"] / dt, total_episodes=rec.num_episodes
        )
        log.add_output(root, f"LeRobot dataset ({args.kind})")
    print(
        f"recorded {stats['episodes']} episode(s), {stats['frames']} frames in {dt:.1f} s "
        f"({stats['frames'] / dt:.0f} frames/s) -> {root} ({rec.num_episodes} episodes in all); run log {log.dir}"
    )
    return 0


def _record_episode(
    source: DemonstrationSource,
    rec: Recorder,
    log: RunLog,
    at: tuple[int, int],
    seed: int,
    bar: tqdm,
    stats: dict[str, int],
) -> None:
    """Record episode ``at[0]`` from ``np.random.default_rng([seed, at[1]])`` (its draw)."""
    (i, draw), spec = at, rec.spec
    every = max(1, round(spec.fps / LOG_HZ))
    names = spec.names("observation.state") if "observation.state" in spec.features else []
    cameras = spec.camera_keys()
    for t, frame in enumerate(source.episode(i, np.random.default_rng([seed, draw]))):
        if t % every == 0:
            log.set_time(frame=stats["frames"], sim_time=t / spec.fps)
            if names:
                log.scalars(
                    "record/observation.state",
                    dict(zip(names, map(float, frame["observation.state"]), strict=True)),
                )
            if t % (every * round(LOG_HZ)) == 0:
                for key in cameras:
                    log.image(f"camera/{key.rsplit('.', 1)[-1]}", np.asarray(frame[key]))
        rec.add_frame(frame)
        stats["frames"] += 1
        bar.update(1)
    rec.save_episode({**source.episode_meta(), "draw": [seed, draw]})
