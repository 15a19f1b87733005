"""`mimic eval goal-ioc --dataset DIR --policies DIR...`: Tables V-VI, Figure 10, calibration.

Methods: the nearest-goal baseline, logistic regression (fitted here on the training layout /
split, :mod:`mimic.policies.goal_ioc.baselines`), and each goal-ioc checkpoint given (labelled by
the objective it was trained for). The test set is ``layout == 1``. A pointing dataset gives
Table V and Figure 10 a-c, a CAD-120 dataset Table VI and Figure 10 d. Writes ``report.md``,
``results.json`` and the PNGs to ``--out``.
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

from mimic.eval import goal_metrics as gm
from mimic.policies.goal_ioc.objective import TrajectorySet

LABELS = {"trajectory": "Trajectory likelihood", "goal": "Goal likelihood"}
THESIS_V = {  # thesis Table V accuracy (%) at 20/40/60/80/100 %
    "Nearest goal": [21.4, 28.6, 58.6, 100, 100],
    "Trajectory likelihood": [28.6, 28.6, 64.3, 100, 100],
    "Goal likelihood": [28.6, 35.7, 92.8, 100, 100],
}
THESIS_VI = {
    "Trajectory likelihood": [80.9, 82.5, 84.1, 90.4, 100],
    "Goal likelihood": [81.8, 86.4, 90.1, 100, 100],
}
GRID = np.linspace(0.05, 1.0, 20)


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

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items()}


def method_posteriors(
    train: TrajectorySet, test: TrajectorySet, models: Sequence[Any], baselines: bool = True
) -> dict[str, list[np.ndarray]]:
    """Per method, the test log-posteriors (T_i, G_i)."""
    from mimic.policies.goal_ioc.baselines import LogisticGoalModel, nearest_log_posterior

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
        while name in out:
            name += "'"
        out[name] = m.log_posteriors(test)
    return out


def evaluate(
    kind: str, train: TrajectorySet, test: TrajectorySet, posts: dict[str, list[np.ndarray]]
) -> GoalEvaluation:
    truth = np.asarray(test.goal_index)
    classes = (
        [np.asarray(m["classes"]) for m in test.meta] if test.meta and "classes" in test.meta[0] else None
    )
    ev = GoalEvaluation(kind, len(train), len(test))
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
    return ev


def _example_index(test: TrajectorySet) -> int:
    """A test trajectory toward goal #3 without assistance (as in Figure 10 b, c), else the first."""
    for i, (g, m) in enumerate(zip(test.goal_index, test.meta or [{}] * len(test), strict=True)):
        if int(g) == 3 and m.get("assist_mode", 0) == 0:
            return i
    return 0


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--dataset", type=Path, help="goal dataset (pointing or cad120)")
    src.add_argument(
        "--simulate", choices=("small", "full"), help="simulate the pointing stand-in in memory instead"
    )
    parser.add_argument("--policies", type=Path, nargs="+", required=True, help="goal-ioc checkpoint folders")
    parser.add_argument(
        "--out", type=Path, default=None, help="report folder (default reports/goal-ioc-<dataset>)"
    )
    parser.add_argument(
        "--no-baselines", action="store_true", help="skip nearest goal and logistic regression"
    )


def run(args: argparse.Namespace) -> int:
    from mimic.data.spec import read_spec
    from mimic.eval.goal_report import write_report
    from mimic.policies.goal_ioc.data import read_episodes, to_trajectories
    from mimic.policies.goal_ioc.policy import GoalIOCPolicy
    from mimic.runlog import RunLog

    name = args.dataset.name if args.dataset else f"pointing-{args.simulate}"
    out = args.out or Path("reports") / f"goal-ioc-{name}"
    spec = read_spec(args.dataset) if args.dataset else None
    kind = spec.kind if spec else "pointing"
    models = [GoalIOCPolicy.from_pretrained(p).model for p in args.policies]
    t0 = time.perf_counter()
    with RunLog(
        "eval-goal-ioc", config={"dataset": name, "policies": [str(p) for p in args.policies]}
    ) as log:
        if args.simulate:
            from mimic.policies.goal_ioc.data import simulated_trajectories

            train, _ = simulated_trajectories(args.simulate, layout=0)
            test, _ = simulated_trajectories(args.simulate, layout=1)
        else:
            episodes, fps = read_episodes(args.dataset)
            train, test = to_trajectories(episodes, 1.0 / fps, 0), to_trajectories(episodes, 1.0 / fps, 1)
        ev = evaluate(kind, train, test, method_posteriors(train, test, models, not args.no_baselines))
        md = write_report(ev, out)
        for path in sorted(out.iterdir()):
            log.add_output(path, "goal-ioc evaluation report")
        acc60 = {n: t["Accuracy"][2] for n, t in ev.tables.items()}
        log.summary(accuracy_at_60=acc60, ece=ev.ece, reach_50=ev.reach_50, n_test=len(test))
    print(md)
    summary = ", ".join(f"{n} {a:.1f} %" for n, a in acc60.items())
    print(f"goal-ioc eval: {len(test)} test trajectories, accuracy at 60 %: {summary}; "
          f"{time.perf_counter() - t0:.1f} s -> {out}; run log {log.dir}")  # fmt: skip
    (out / "results.json").write_text(json.dumps(ev.to_json(), indent=1))
    return 0
