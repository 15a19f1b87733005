"""``mimic teleop pick-place``: closed-loop VR teleoperation of Baxter through a correspondence model (Table IV).

The trial (scene, operator, policy, arm) is :mod:`mimic.teleop.pick_place_trial`, the operator's task
phases :mod:`mimic.teleop.pick_place_phases`, the tables :mod:`mimic.teleop.pick_place_report`,
where the task sits in the demonstrators' range :mod:`mimic.teleop.pick_place_range`. This module is
the command: it reads the checkpoints and the demonstrators' datasets (their hand range and their
population, from which the teleoperators are drawn), runs every policy on the same operators and
layouts, and writes ``table4.md`` and ``results.json`` to the run log. With ``--record DIR`` every
trial is also saved as one episode of a ``pick-place`` LeRobot dataset
(:mod:`mimic.teleop.pick_place_dataset`), opened before the first trial.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.kinds.pick_place import KIND
from mimic.errors import ConfigError
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.robots import baxter_pick_place as scene
from mimic.robots.render_env import setup_rendering
from mimic.runlog import RunLog
from mimic.sources.vive_body import Population
from mimic.teleop.one_euro import OneEuroConfig
from mimic.teleop.operator import HandRange, demonstrator_hands, hand_range_from_dataset
from mimic.teleop.pick_place_control import measure_controllability
from mimic.teleop.pick_place_dataset import TrialDataset, TrialDatasetConfig
from mimic.teleop.pick_place_output import Table4Doc, combine, load_table4, write_table4
from mimic.teleop.pick_place_phases import advance, phase_goal
from mimic.teleop.pick_place_range import range_report, range_rows, recipe_population
from mimic.teleop.pick_place_report import TrialResult
from mimic.teleop.pick_place_trial import (
    JOINT_SPEED_RAD_S,
    VIVE_HZ,
    Policy,
    hold_still_jitter,
    model_policy,
    operator_bodies,
    run_trial,
    true_ik_policy,
)

# the names other modules import from here (the recorder and the bench drive the same operator)
_goal, _advance = phase_goal, advance
__all__ = [
    "JOINT_SPEED_RAD_S",
    "VIVE_HZ",
    "_advance",
    "_goal",
    "add_arguments",
    "model_policy",
    "operator_bodies",
    "run",
    "run_trial",
    "true_ik_policy",
]


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--policy",
        type=Path,
        nargs="*",
        default=[],
        help="correspondence checkpoint folder(s); --calibrated checkpoints get the operator's calibration",
    )
    parser.add_argument(
        "--true-ik",
        action="store_true",
        help="also run the oracle (the generator's map + IK of the Vive pose)",
    )
    parser.add_argument(
        "--dataset",
        type=Path,
        default=None,
        help="dataset whose demonstrators' hand range the operator keeps to and whose population the "
        "operators are drawn from (default: each checkpoint's training dataset; the oracle uses this or "
        "the first checkpoint's)",
    )
    parser.add_argument(
        "--operators", type=int, default=2, help="teleoperators (different bodies; default 2)"
    )
    parser.add_argument("--trials", type=int, default=5, help="randomised trials per operator (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the operators and trial layouts")
    parser.add_argument(
        "--max-seconds", type=float, default=60.0, help="time limit of a trial (default 60 s)"
    )
    parser.add_argument(
        "--camera-hz", type=float, default=2.0, help="camera frames per second in the run log (0: none)"
    )
    parser.add_argument(
        "--no-filter", action="store_true", help="no One Euro filter on the joint output (default: on)"
    )
    d = OneEuroConfig()
    parser.add_argument(
        "--filter-min-cutoff", type=float, default=d.min_cutoff_hz, help="One Euro min cutoff (Hz)"
    )
    parser.add_argument("--filter-beta", type=float, default=d.beta, help="One Euro beta (Hz per rad/s)")
    parser.add_argument(
        "--combine",
        type=Path,
        nargs="+",
        default=None,
        metavar="RUN_DIR",
        help="run no trials: one Table IV of these runs' results.json (paired: same --seed, operators, population)",
    )
    parser.add_argument(
        "--jitter-seconds",
        type=float,
        default=5.0,
        help="hand-still jitter measurement per policy and operator, with and without the filter (0: skip)",
    )
    _add_record_arguments(parser)


def _add_record_arguments(parser: argparse.ArgumentParser) -> None:
    d = TrialDatasetConfig()
    g = parser.add_argument_group(
        "recording the trials (a pick-place LeRobot dataset, one episode per trial)"
    )
    g.add_argument(
        "--record", type=Path, default=None, metavar="DIR", help="save every trial to this dataset"
    )
    g.add_argument(
        "--resume", action="store_true", help="with --record: append to an existing dataset of the same spec"
    )
    g.add_argument(
        "--record-camera",
        action="append",
        default=None,
        metavar="NAME",
        help=f"store this camera as observation.images.NAME (repeatable; default {d.cameras[0]})",
    )
    g.add_argument(
        "--record-no-cameras", action="store_true", help="store no camera (needs --record-box-state)"
    )
    g.add_argument(
        "--record-image-size",
        type=int,
        default=None,
        help=f"square image side (pixels; default {d.image_size})",
    )
    g.add_argument(
        "--record-box-state",
        action="store_true",
        help="also store the box centre as observation.environment_state (for state-only policies)",
    )


@dataclass
class _Entry:
    """One row of Table IV: a policy, how to build it fresh for a trial, and its demonstrators' dataset."""

    name: str
    model: Any  # None: the oracle
    calibrated: bool
    dataset: Path | None

    def make(self) -> Policy:
        """A fresh policy for one trial (a task-space map forgets its IK warm start)."""
        if self.model is None:
            return true_ik_policy()
        if hasattr(self.model, "reset"):
            self.model.reset()
        return model_policy(self.model, self.calibrated)


def _policies(args: argparse.Namespace) -> list[_Entry]:
    """The rows, checkpoints read first (a bad one is named before anything runs)."""

    out: list[_Entry] = []
    for p in args.policy:
        loaded = CorrespondencePolicy.from_pretrained(p)  # mimic's or lerobot-train's layout
        if loaded.arm != "right":
            raise ConfigError(
                f"{p}: the pick-and-place task uses the right arm; this model is for the {loaded.arm} arm"
            )
        cal = bool(loaded.config.calibrated)
        name = loaded.label  # the family with its layout / target suffix, e.g. linear, mlp-2c-joint
        ds = loaded.extra.get("dataset")
        out.append(_Entry(name, loaded.model, cal, Path(ds) if ds else None))
    names = [e.name for e in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"--policy: two checkpoints of the same model and options ({', '.join(names)})")
    if args.true_ik:
        first = args.dataset or next((e.dataset for e in out if e.dataset is not None), None)
        out.insert(0, _Entry("true-ik", None, False, first))
    return out


def _check_args(args: argparse.Namespace) -> None:
    if not args.policy and not args.true_ik:
        raise ConfigError("give --policy DIR... and/or --true-ik")
    if args.operators < 1 or args.trials < 1 or args.max_seconds <= 0 or args.jitter_seconds < 0:
        raise ConfigError(
            "--operators and --trials must be >= 1, --max-seconds > 0 and --jitter-seconds >= 0"
        )


def _record_config(args: argparse.Namespace) -> TrialDatasetConfig | None:
    """The ``--record`` dataset's config (None without ``--record``); record options without it are an error."""
    options = {
        "--resume": args.resume,
        "--record-camera": args.record_camera is not None,
        "--record-no-cameras": args.record_no_cameras,
        "--record-image-size": args.record_image_size is not None,
        "--record-box-state": args.record_box_state,
    }
    if args.record is None:
        given = [o for o, v in options.items() if v]
        if given:
            raise ConfigError(f"{', '.join(given)}: only with --record DIR (the dataset of the trials)")
        return None
    if args.combine:
        raise ConfigError("--record: --combine runs no trials, so there is nothing to record")
    if args.record_no_cameras and args.record_camera:
        raise ConfigError("--record-camera and --record-no-cameras contradict each other; give one")
    d = TrialDatasetConfig()
    cameras = () if args.record_no_cameras else tuple(args.record_camera or d.cameras)
    size = d.image_size if args.record_image_size is None else args.record_image_size
    cfg = TrialDatasetConfig(cameras=cameras, image_size=size, box_state=args.record_box_state)
    if args.max_seconds < 1.0 / cfg.fps:
        raise ConfigError(
            f"--record: --max-seconds {args.max_seconds:g} is shorter than one frame of the dataset "
            f"(1 / {cfg.fps} Hz); give at least {1.0 / cfg.fps:g}"
        )
    return cfg


def _sources(entries: list[_Entry], dataset: Path | None) -> list[Path]:
    """Each row's demonstrators' dataset (``--dataset`` or the checkpoint's), aligned with ``entries``."""
    out = []
    for e in entries:
        src = dataset or e.dataset
        if src is None:
            raise ConfigError(
                f"{e.name}: no training dataset recorded; give --dataset (the demonstrators' range)"
            )
        out.append(src)
    return out


@dataclass
class _Plan:
    """What every row shares: the operators, their population, the ranges, the filter."""

    entries: list[_Entry]
    sources: list[Path]
    ranges: dict[Path, HandRange]
    population: Population
    population_source: str
    bodies: list[Any]
    filt: OneEuroConfig


def _plan(args: argparse.Namespace) -> _Plan:
    filt = OneEuroConfig(not args.no_filter, args.filter_min_cutoff, args.filter_beta)
    entries = _policies(args)
    sources = _sources(entries, args.dataset)
    ranges = {src: hand_range_from_dataset(src) for src in dict.fromkeys(sources)}  # every dataset read first
    population, pop_source = recipe_population(sources)
    bodies = operator_bodies(args.operators, args.seed, population)
    return _Plan(entries, sources, ranges, population, pop_source, bodies, filt)


def _trial_seed(seed: int, operator: int, trial: int) -> int:
    return 1000 * seed + 10 * operator + trial


def _run_all(
    args: argparse.Namespace, plan: _Plan, log: RunLog, data: TrialDataset | None = None
) -> tuple[list[TrialResult], dict[str, Any]]:
    """Every row × operator × trial (trials.json rewritten after each, so an interrupted run keeps them;
    with ``data``, each trial saved as an episode once it ended)."""
    from tqdm import tqdm

    results: list[TrialResult] = []
    jitter: dict[str, list[dict[str, float]]] = {}
    bar = tqdm(total=len(plan.entries) * len(plan.bodies) * args.trials, unit="trial", desc="pick-place")
    for e, src in zip(plan.entries, plan.sources, strict=True):
        for o, body in enumerate(plan.bodies):
            if args.jitter_seconds > 0:
                j = hold_still_jitter(
                    e.make(), body, 10_000 + o, plan.filt, args.jitter_seconds, plan.population
                )
                jitter.setdefault(e.name, []).append(j)
            for t in range(args.trials):
                log.text("teleop", f"trial: {e.name}, operator {o}, trial {t}")
                frames = data.frames() if data is not None else None
                r = run_trial(
                    e.make(),
                    body,
                    seed=_trial_seed(args.seed, o, t),
                    max_seconds=args.max_seconds,
                    log=log,
                    camera_hz=args.camera_hz,
                    name=e.name,
                    operator_id=o,
                    trial=t,
                    hand_range=plan.ranges[src],
                    output_filter=plan.filt,
                    population=plan.population,
                    frames=frames,
                )
                if data is not None and frames is not None:
                    data.save(frames, r)
                results.append(r)
                log.text("teleop", f"result: {asdict(r)}")
                (log.dir / "trials.json").write_text(json.dumps([asdict(x) for x in results], indent=2))
                bar.update(1)
                bar.set_postfix_str(f"{e.name}: {sum(x.success for x in results if x.policy == e.name)} ok")
    bar.close()
    return results, jitter


def _range_section(args: argparse.Namespace, plan: _Plan) -> tuple[str, list[dict[str, Any]]]:
    """Where the trials' layouts sit among the first dataset's demonstrators' hand positions."""
    layouts = [
        scene.sample_layout(np.random.default_rng(_trial_seed(args.seed, o, t)))
        for o in range(args.operators)
        for t in range(args.trials)
    ]
    src = plan.sources[0]
    demo_u, _ = demonstrator_hands(src)
    rows = range_rows(layouts, demo_u)
    return range_report(rows, demo_u, str(src)), rows


def _control(
    plan: _Plan, jitter: dict[str, list[dict[str, float]]], seed: int
) -> dict[str, dict[str, float]]:
    """Controllability per row over its operators' hand range; the offset is from the ``ik-calibrated``
    row when there is one; the hand-still jitter is the one measured here (filtered, mean over operators)."""
    ref = next((e for e in plan.entries if e.name == "ik-calibrated"), None)
    out: dict[str, dict[str, float]] = {}
    for e, src in zip(plan.entries, plan.sources, strict=True):
        m = measure_controllability(
            e.make, plan.bodies, plan.ranges[src], plan.population, None if ref is None else ref.make, seed
        )
        if e.name in jitter:
            m["jitter_m"] = float(np.mean([j["filtered_m"] for j in jitter[e.name]]))
        out[e.name] = m
    return out


def _doc(
    args: argparse.Namespace, plan: _Plan, results: list[TrialResult], jitter: dict[str, Any]
) -> Table4Doc:
    range_md, range_json = _range_section(args, plan)
    context = {
        "seed": args.seed,
        "filter": asdict(plan.filt),
        "population": asdict(plan.population),
        "population_source": plan.population_source,
        "operators": [b.to_json() for b in plan.bodies],
        "task_in_range": range_json,
        "task_in_range_md": range_md,
        "hand_range": {
            str(k): {"u_lo": v.u_lo.tolist(), "u_hi": v.u_hi.tolist(), "wrist_max_rad": v.wrist_max_rad}
            for k, v in plan.ranges.items()
        },
    }
    return Table4Doc(results, jitter, _control(plan, jitter, args.seed), context)


def _finish(log: RunLog, doc: Table4Doc) -> str:
    """Write the files to the run log, print the table, return the one-line summary."""
    for f in write_table4(log.dir, doc):
        log.add_output(f, "Table IV" if f.suffix == ".md" else f.name)
    names = dict.fromkeys(r.policy for r in doc.results)
    rates = {n: float(np.mean([r.success for r in doc.results if r.policy == n])) for n in names}
    log.summary(**{f"{n}_success": v for n, v in rates.items()})
    print(doc.markdown())
    return "teleop pick-place: " + ", ".join(f"{n} {100 * v:.0f}% success" for n, v in rates.items())


def _combine(args: argparse.Namespace) -> int:
    docs = [load_table4(p) for p in args.combine]
    doc = combine(docs, [str(p) for p in args.combine])
    with RunLog(
        "teleop-pick-place", config={"combine": [str(p) for p in args.combine]}, seed=args.seed
    ) as log:
        line = _finish(log, doc)
    print(f"{line}; {len(doc.results)} trials from {len(docs)} runs; run log {log.dir}")
    return 0


def run(args: argparse.Namespace) -> int:
    record = _record_config(args)
    if args.combine:
        return _combine(args)
    setup_rendering()
    _check_args(args)
    if record is None:
        return _run(args, _plan(args), None)
    with TrialDataset(args.record, record, resume=args.resume) as data:  # a refused DIR: before any trial
        return _run(args, _plan(args), data)


def _run(args: argparse.Namespace, plan: _Plan, data: TrialDataset | None) -> int:
    cfg = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if not k.startswith("_")}
    with RunLog(
        "teleop-pick-place", config=cfg | {"policy": [str(p) for p in args.policy]}, seed=args.seed
    ) as log:
        results, jitter = _run_all(args, plan, log, data)
        line = _finish(log, _doc(args, plan, results, jitter))
        if data is not None:
            log.add_output(data.root, f"LeRobot dataset ({KIND}): the trials, one episode each")
            line += f"; {data.saved} trial(s) saved to {data.root} ({data.num_episodes} episodes in all)"
    print(f"{line}; operators from the {plan.population_source}; run log {log.dir}")
    return 0
