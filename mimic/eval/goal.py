"""`mimic eval goal-ioc --dataset DIR --policies DIR...`: Tables V-VI, Figure 10, calibration.

Methods: the nearest-goal baseline, logistic regression (fitted here on the training layout /
split, :mod:`mimic.policies.goal_ioc.baselines`), and each goal-ioc checkpoint given (labelled by
the objective it was trained for). The test set is ``layout == 1``. A pointing dataset gives
Table V and Figure 10 a-c, a CAD-120 dataset Table VI and Figure 10 d. Writes ``report.md``,
``results.json`` and the PNGs to ``--out``.

``--protocol online`` (default): every method sees only the prefix; the inverse-LQR models
marginalise the unknown length with the prior they learnt from training lengths
(:mod:`mimic.policies.goal_ioc.horizon`). ``--protocol known-length``: the thesis's protocol, in
which the inverse-LQR models are given each test trajectory's true length (the baselines are the
same under both). A checkpoint whose goal objective was trained under the other protocol is
evaluated all the same, and the report says so. Every accuracy, log loss and ECE comes with
bootstrap 95 % intervals (:mod:`mimic.eval.goal_intervals`) and goal likelihood is compared with
trajectory likelihood, paired, at every fraction.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from mimic.data.spec import read_spec
from mimic.eval import goal_intervals as gi
from mimic.eval import goal_metrics as gm
from mimic.eval import goal_time as gt
from mimic.eval.goal_metrics import GRID
from mimic.eval.goal_report import write_report
from mimic.policies.goal_ioc.baselines import LogisticGoalModel, nearest_log_posterior
from mimic.policies.goal_ioc.data import read_episodes, simulated_trajectories, to_trajectories
from mimic.policies.goal_ioc.objective import TrajectorySet
from mimic.policies.goal_ioc.policy import GoalIOCPolicy
from mimic.runlog import RunLog

LABELS = {"trajectory": "Trajectory likelihood", "goal": "Goal likelihood"}


@dataclass
class GoalEvaluation:
    """Everything the report shows, computed from test log-posteriors."""

    kind: str  # dataset kind: "pointing" or "cad120"
    n_train: int
    n_test: int
    tables: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    log_loss: dict[str, list[float]] = field(default_factory=dict)
    p_true: dict[str, list[float]] = field(default_factory=dict)
    ece: dict[str, float] = field(default_factory=dict)
    reach_50: dict[str, float | None] = field(default_factory=dict)  # first fraction with mean P(true) ≥ 0.5
    example: dict[str, Any] = field(default_factory=dict)  # one trajectory's posteriors (Figure 10 b, c)
    examples: list[dict[str, Any]] = field(default_factory=list)  # one per operator (online figure)
    protocol: str = "online"  # evaluation protocol
    intervals: dict[str, dict[str, Any]] = field(default_factory=dict)  # bootstrap over trajectories
    operator_intervals: dict[str, dict[str, Any]] = field(default_factory=dict)  # ... over operators
    paired: dict[str, Any] = field(default_factory=dict)  # goal − trajectory likelihood per fraction
    training: dict[str, dict[str, Any]] = field(default_factory=dict)  # per IOC model: how it was trained
    n_operators: int = 0
    time_from_onset: dict[str, Any] = field(default_factory=dict)  # accuracy against ms after onset

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items()}


def method_posteriors(
    train: TrajectorySet, test: TrajectorySet, models: Sequence[Any], baselines: bool = True,
    protocol: str = "online",
) -> dict[str, list[np.ndarray]]:  # fmt: skip
    """Per method, the test log-posteriors (T_i, G_i)."""

    out: dict[str, list[np.ndarray]] = {}
    if baselines:
        out["Nearest goal"] = [
            nearest_log_posterior(s, g) for s, g in zip(test.states, test.goals, strict=True)
        ]
        lr = LogisticGoalModel.fit(train)
        out["Logistic regression"] = [
            lr.log_posterior(s, g) for s, g in zip(test.states, test.goals, strict=True)
        ]
    for m in models:
        name = LABELS.get(m.objective, m.objective)
        if m.objective == "goal" and m.protocol != protocol:  # e.g. trained known-length, evaluated online
            name += f" (trained {m.protocol})"
        while name in out:
            name += "'"
        out[name] = m.log_posteriors(test, protocol)
    return out


def training_info(models: Sequence[Any], names: Sequence[str], protocol: str) -> dict[str, dict[str, Any]]:
    """Per IOC model: objective, optimiser, iterations used, final J, convergence, protocol note."""
    out = {}
    for m, name in zip(models, names, strict=True):
        stages = {}
        for obj in ("trajectory", "goal"):
            h = m.history.get(obj) or m.history.get("init", {}).get(obj)
            if h:
                stages[obj] = {
                    k: h.get(k) for k in ("optimizer", "iters", "cap", "converged", "final_objective")
                }
        trained = m.protocol
        note = ""
        if m.objective == "goal" and trained != protocol:
            note = f"goal objective trained under {trained}, evaluated under {protocol}"
        out[name] = {"objective": m.objective, "trained_protocol": trained, "stages": stages, "note": note}
    return out


def evaluate(
    kind: str, train: TrajectorySet, test: TrajectorySet, posts: dict[str, list[np.ndarray]],
    protocol: str = "online", seed: int = 0, fps: float | None = None,
) -> GoalEvaluation:  # fmt: skip
    truth = np.asarray(test.goal_index)
    classes = (
        [np.asarray(m["classes"]) for m in test.meta] if test.meta and "classes" in test.meta[0] else None
    )
    ev = GoalEvaluation(kind, len(train), len(test), protocol=protocol)
    rng = np.random.default_rng(seed)
    sets = gi.resamples(np.arange(len(test)), rng)
    ops = np.array([m.get("operator_id", 0) for m in test.meta]) if test.meta else np.zeros(len(test))
    ev.n_operators = len(np.unique(ops))
    op_sets = gi.resamples(ops, rng) if ev.n_operators > 1 else None
    outcomes = {name: gi.Outcomes.of(lps, truth, classes) for name, lps in posts.items()}
    for name, o in outcomes.items():
        ev.intervals[name] = gi.intervals(o, sets)
        if op_sets is not None:
            ev.operator_intervals[name] = gi.intervals(o, op_sets)
    if "Goal likelihood" in outcomes and "Trajectory likelihood" in outcomes:
        ev.paired = gi.paired(outcomes["Goal likelihood"], outcomes["Trajectory likelihood"], sets)
    if fps is not None:
        ev.time_from_onset = gt.time_table(posts, [s[:, :3] for s in test.states], truth, fps, sets)
    for name, lps in posts.items():
        ev.tables[name] = gm.table(lps, truth, classes)
        ev.log_loss[name] = gm.log_loss_curve(lps, truth, GRID).tolist()
        p = gm.true_goal_probability(lps, truth, GRID)
        ev.p_true[name] = p.tolist()
        ev.ece[name] = gm.expected_calibration_error(lps, truth)
        ev.reach_50[name] = gm.first_fraction(p, GRID, 0.5)
    i = _example_index(test)
    ev.example = {
        "index": i,
        "goal": int(truth[i]),
        **{n: np.exp(lps[i]).tolist() for n, lps in posts.items()},
    }
    for op in np.unique(ops)[:4]:
        k = _example_index(test, int(op))
        ev.examples.append({"index": k, "operator": int(op), "goal": int(truth[k]),
                            **{n: np.exp(posts[n][k]).tolist() for n in posts if n in LABELS.values()}})  # fmt: skip
    return ev


def _example_index(test: TrajectorySet, operator: int | None = None) -> int:
    """A test trajectory toward goal #3 without assistance (as in Figure 10 b, c), else the first.

    With ``operator``, one of that operator's trajectories (goal #3 unassisted when there is one).
    """
    meta = test.meta or [{}] * len(test)
    mine = [i for i, m in enumerate(meta) if operator is None or m.get("operator_id", 0) == operator]
    for i in mine:
        if int(test.goal_index[i]) == 3 and meta[i].get("assist_mode", 0) == 0:
            return i
    return mine[0] if mine else 0


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--dataset", type=Path, help="goal dataset (pointing or cad120)")
    src.add_argument(
        "--simulate", choices=("small", "full"), help="simulate the pointing stand-in in memory instead"
    )
    parser.add_argument(
        "--simulate-recipe", type=Path, default=None,
        help="--simulate: a [pointing] recipe (layout_seed, train_repeats, ...; datasets/pointing.toml)",
    )  # fmt: skip
    parser.add_argument("--simulate-seed", type=int, default=0, help="--simulate: the episodes' seed")
    parser.add_argument("--policies", type=Path, nargs="+", required=True, help="goal-ioc checkpoint folders")
    parser.add_argument(
        "--out", type=Path, default=None, help="report folder (default reports/goal-ioc-<dataset>)"
    )
    parser.add_argument(
        "--no-baselines", action="store_true", help="skip nearest goal and logistic regression"
    )
    parser.add_argument(
        "--protocol", choices=("online", "known-length"), default="online",
        help="online (default): only the prefix is known; known-length: the thesis's protocol (true length given)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="bootstrap resampling seed")


def run(args: argparse.Namespace) -> int:
    with threadpool_limits(limits=1):  # small matrices: BLAS threads only contend
        return _run(args)


def _run(args: argparse.Namespace) -> int:

    name = args.dataset.name if args.dataset else f"pointing-{args.simulate}"
    out = args.out or Path("reports") / f"goal-ioc-{name}-{args.protocol}"
    spec = read_spec(args.dataset) if args.dataset else None
    kind = spec.kind if spec else "pointing"
    models = [GoalIOCPolicy.from_pretrained(p).model for p in args.policies]
    t0 = time.perf_counter()
    with RunLog(
        "eval-goal-ioc",
        config={"dataset": name, "policies": [str(p) for p in args.policies], "protocol": args.protocol},
        seed=args.seed,
    ) as log:
        if args.simulate:
            train, dt = simulated_trajectories(args.simulate, args.simulate_seed, 0, args.simulate_recipe)
            test, _ = simulated_trajectories(args.simulate, args.simulate_seed, 1, args.simulate_recipe)
            fps = round(1.0 / dt)
        else:
            episodes, fps = read_episodes(args.dataset)
            train, test = to_trajectories(episodes, 1.0 / fps, 0), to_trajectories(episodes, 1.0 / fps, 1)
        posts = method_posteriors(train, test, models, not args.no_baselines, args.protocol)
        ev = evaluate(kind, train, test, posts, args.protocol, args.seed, fps)
        ev.training = training_info(models, [n for n in posts if n not in ("Nearest goal", "Logistic regression")],
                                    args.protocol)  # fmt: skip
        md = write_report(ev, out)
        for path in sorted(out.iterdir()):
            log.add_output(path, "goal-ioc evaluation report")
        acc60 = {n: t["Accuracy"][2] for n, t in ev.tables.items()}
        log.summary(
            accuracy_at_60=acc60, ece=ev.ece, reach_50=ev.reach_50, n_test=len(test), protocol=args.protocol
        )
    print(md)
    summary = ", ".join(f"{n} {a:.1f} %" for n, a in acc60.items())
    print(f"goal-ioc eval ({args.protocol} protocol): {len(test)} test trajectories, accuracy at 60 %: {summary}; "
          f"{time.perf_counter() - t0:.1f} s -> {out}; run log {log.dir}")  # fmt: skip
    (out / "results.json").write_text(json.dumps(ev.to_json(), indent=1))
    return 0
