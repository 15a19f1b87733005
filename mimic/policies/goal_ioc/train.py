"""`mimic train goal-ioc --dataset DIR --objective trajectory|goal --out DIR`.

Trains M and M_f of the inverse LQR on the training layout/split (``layout == 0``):

* ``--objective trajectory``: maximum trajectory likelihood (eq. 3.7/3.8) from a neutral start;
* ``--objective goal``: maximum goal likelihood (Theorem 3.3.2, Algorithm 1) started from the
  trajectory-likelihood optimum (``--init DIR`` of a trajectory checkpoint, or trained first here),
  under ``--protocol online`` (the length of each prefix's trajectory marginalised with the
  training-length prior) or ``known-length`` (the thesis's: the true length is used).

Each objective runs until its stopping rule fires or its iteration cap is reached; the summary
line, the checkpoint (``history``) and the run log say which, with the iterations used, the final
objective and gradient norm. An existing checkpoint in ``--out`` is never overwritten without
``--overwrite``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from mimic.config import to_dict
from mimic.errors import CheckpointError, ConfigError, DatasetError
from mimic.policies import runtime
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.data import load_trajectories, simulated_trajectories
from mimic.policies.goal_ioc.horizon import HorizonPrior
from mimic.policies.goal_ioc.model import GoalIOCModel, fixed_goal_layouts
from mimic.policies.goal_ioc.objective import TrajectorySet
from mimic.policies.goal_ioc.params import initial_params
from mimic.policies.goal_ioc.policy import GoalIOCPolicy
from mimic.policies.goal_ioc.train_loop import fit

TABLE = "goal-ioc"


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
    parser.add_argument(
        "--objective", choices=("trajectory", "goal"), required=True, help="training objective"
    )
    runtime.add_out_argument(parser, "goal-ioc")
    runtime.add_threads_argument(parser)
    parser.add_argument(
        "--config", type=Path, default=None, help="TOML with a [goal-ioc] table (policies/goal-ioc.toml)"
    )
    parser.add_argument(
        "--init", type=Path, default=None, help="goal objective: start from this trajectory checkpoint"
    )
    parser.add_argument("--traj-iters", type=int, default=None, help="override traj_iters")
    parser.add_argument("--goal-iters", type=int, default=None, help="override goal_iters")
    parser.add_argument(
        "--gradient", choices=("analytic", "autodiff", "batched"), default=None, help="override gradient"
    )
    parser.add_argument(
        "--optimizer", choices=("lbfgs", "bfgs", "nadam"), default=None, help="override optimizer"
    )
    parser.add_argument(
        "--protocol", choices=("online", "known-length"), default=None,
        help="goal objective: marginalise the unknown length (online, default) or use the true one",
    )  # fmt: skip
    parser.add_argument("--overwrite", action="store_true", help="replace an existing checkpoint in --out")


def load_config(args: argparse.Namespace) -> GoalIOCConfig:
    over = {
        k: getattr(args, k, None) for k in ("traj_iters", "goal_iters", "gradient", "optimizer", "protocol")
    }
    return runtime.load_recipe(GoalIOCConfig, args.config, over, table=TABLE)


def train_model(
    data: TrajectorySet,
    dt: float,
    objective: str,
    cfg: GoalIOCConfig,
    init: GoalIOCModel | None = None,
    log: Any = None,
) -> GoalIOCModel:
    """Train one model; ``goal`` starts from ``init`` or from a trajectory model trained first."""
    from tqdm import tqdm

    lengths = [len(s) for s in data.states]
    history: dict[str, Any] = {"median_length": int(np.median(lengths))}
    limit = None if data.time_limit_s is None else max(2, round(data.time_limit_s / dt))
    if limit is not None and max(lengths) > limit:
        raise DatasetError(
            f"a training trajectory has {max(lengths)} states, more than the recording's time limit of "
            f"{data.time_limit_s:g} s ({limit} states at dt = {dt:g} s)"
        )
    history["time_limit_states"] = limit
    prior = HorizonPrior.from_lengths(lengths, cfg.horizon_nodes, cfg.horizon_scale, limit)

    def run(params: Any, obj: str, iters: int) -> Any:
        bar = tqdm(total=iters, desc=f"goal-ioc {obj} ({cfg.optimizer})", unit="it", dynamic_ncols=True)

        def step(it: int, J: float) -> None:
            bar.update(1)
            bar.set_postfix_str(f"J={J:.4f}")
            if log is not None:
                log.set_time(frame=it)
                log.scalars(f"train/{obj}", J)

        online = prior if obj == "goal" and cfg.protocol == "online" else None
        res = fit(params, data, obj, cfg, dt, iters, step, online)  # type: ignore[arg-type]
        bar.close()
        history[obj] = {**res.summary(), "cap": iters, "optimizer": cfg.optimizer, "protocol": cfg.protocol}
        proto = cfg.protocol if obj == "goal" else "complete trajectories"
        print(res.line(f"goal-ioc {obj} likelihood ({cfg.optimizer}, {proto})", iters))
        return res.params

    if objective == "trajectory" or init is None:
        params = run(
            initial_params(dt, cfg.init_action_std, cfg.init_goal_std, cfg.eps, cfg.running_cost),
            "trajectory",
            cfg.traj_iters,
        )
    else:
        if abs(init.dt - dt) > 1e-9:
            raise CheckpointError(f"--init model has dt={init.dt} s, the dataset has dt={dt} s")
        if init.params.running_cost != cfg.running_cost:
            raise CheckpointError(
                f"--init model has running_cost={init.params.running_cost!r}, the config asks for "
                f"{cfg.running_cost!r}; train its trajectory model with the same running_cost"
            )
        params = init.params
        history["init"] = init.history
    if objective == "goal":
        params = run(params, "goal", cfg.goal_iters)
    protocol = cfg.protocol if objective == "goal" else "complete trajectories"
    return GoalIOCModel(params, dt, cfg.beta, objective, history, prior, protocol, fixed_goal_layouts(data))


def run(args: argparse.Namespace) -> int:
    # the matrices are 13×13 to 480×130: BLAS threads only contend (20× slower on 2 busy cores)
    with threadpool_limits(limits=1):
        return _run(args)


def _run(args: argparse.Namespace) -> int:

    runtime.set_threads(getattr(args, "threads", 1))
    cfg = load_config(args)
    if args.init is not None and args.objective != "goal":
        raise ConfigError("--init is only used with --objective goal")
    if (args.out / "config.json").exists() and not args.overwrite:
        raise CheckpointError(f"{args.out} already holds a checkpoint; pass --overwrite to replace it")
    if args.simulate:
        data, dt = simulated_trajectories(args.simulate, args.simulate_seed, 0, args.simulate_recipe)
    else:
        data, dt = load_trajectories(args.dataset, layout=0)
    init = GoalIOCPolicy.from_pretrained(args.init).model if args.init else None
    source = str(args.dataset or f"simulate:{args.simulate}")
    t0 = time.perf_counter()
    with runtime.train_log(
        "goal-ioc", {**to_dict(cfg), "objective": args.objective, "dataset": source}, cfg.seed
    ) as log:
        model = train_model(data, dt, args.objective, cfg, init, log)
        h = model.history.get(args.objective, {})
        final, conv, iters = h.get("final_objective"), h.get("converged"), h.get("iters")
        secs = time.perf_counter() - t0
        out = runtime.finish(log, GoalIOCPolicy(model, cfg, {"dataset": source}), args.out,
                             f"goal-ioc checkpoint ({args.objective} likelihood)", objective=args.objective,
                             trajectories=len(data), final_J=final, seconds=secs, iterations=iters,
                             converged=conv, optimizer=cfg.optimizer, protocol=model.protocol)  # fmt: skip
    state = "converged by its rule" if conv else f"NOT CONVERGED (cap {h.get('cap')})"
    gn, cpu = h.get("grad_norm"), h.get("cpu_seconds")
    text = (f"{args.objective} likelihood, {cfg.optimizer}, {model.protocol}, {len(data)} trajectories "
            f"in {secs:.1f} s: {iters} iterations, final J={final if final is None else round(final, 5)}, "
            f"|grad|={gn if gn is None else f'{gn:.2e}'}, {cpu if cpu is None else round(cpu, 1)} s CPU, "
            f"{state}")  # fmt: skip
    print(runtime.summary_line("goal-ioc", text, out, log))
    return 0
