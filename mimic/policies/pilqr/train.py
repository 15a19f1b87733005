"""``mimic train pilqr``: PILQR on the simulated UR10e + mop with the TCN reward (thesis §4.2.2, §4.3.6).

Run: ``samples`` rollouts of the initial controller (no feedback, joint targets = home posture plus
exploration noise: the "10 initial random samples"), then ``iterations`` PILQR updates, each followed
by ``samples`` rollouts of the new controller (10 + 15 × 10 rollouts with the defaults). Rollouts go
through :mod:`mimic.policies.pilqr.lockstep` (the shipped recipe's ``backend = "lockstep"``: a batch's
rollouts stepped together) or, with ``--backend process`` / ``ray``, through a torchrl collector
(``--workers`` processes or Ray actors).

Logged per iteration (``train/*``): ``cost`` (mean and std of the samples' total cost), ``cost_tcn``
and ``cost_height`` (the eq. 4.2 and eq. 4.3 parts), ``epsilon`` (KL bound), ``eta`` (LQR-FLM dual),
``kl`` (achieved KL), ``step_mult``, ``residual_fraction`` (share of the cost LQR does not model),
``seconds`` (rollouts, dynamics, lqr_flm, pi2); every ``log_frames_every`` iterations a noise-free
rollout's first- and third-person frames (``rollout/*``).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import to_dict
from mimic.errors import ConfigError
from mimic.policies import runtime
from mimic.policies.mop_tracking.pipeline import first_pose
from mimic.policies.mop_tracking.policy import TrackingPolicy
from mimic.policies.pilqr import weights
from mimic.policies.pilqr.algorithm import Pilqr
from mimic.policies.pilqr.config import BACKENDS, PilqrConfig
from mimic.policies.pilqr.lockstep import make_sampler
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopEnvFactory, human_embeddings, pick_human_episode
from mimic.policies.pilqr.policy import PilqrPolicy
from mimic.policies.pilqr.rollout import MopPolicy, make_cost, rollout
from mimic.policies.tcn.policy import TcnEmbedder
from mimic.robots.ur10e_scene import HOME_Q_RAD

DEFAULT_CONFIG = "policies/pilqr.toml"  # shipped with mimic (mimic.resources)


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--dataset", type=Path, required=True, help="mop-video dataset (human demonstrations)"
    )
    parser.add_argument("--tcn", type=Path, required=True, help="TCN checkpoint folder (mimic train tcn)")
    parser.add_argument("--motion", default="scrub", help="motion to imitate (task name; default scrub)")
    runtime.add_out_argument(parser, "pilqr")
    runtime.add_config_argument(parser, DEFAULT_CONFIG)
    parser.add_argument("--iterations", type=int, default=None, help="PILQR iterations (default 15)")
    parser.add_argument("--samples", type=int, default=None, help="rollouts per iteration (default 10)")
    parser.add_argument("--workers", type=int, default=None, help="rollout workers (default 1)")
    parser.add_argument(
        "--backend", choices=BACKENDS, default=None,
        help="where the rollouts run: torchrl worker processes, Ray actors, or lockstep (a batch's rollouts "
        "stepped together with one TCN call per step, in this process and workers - 1 more; the recipe's: lockstep)",
    )  # fmt: skip
    parser.add_argument(
        "--ray-address",
        default=None,
        help='Ray cluster address for --backend ray (default "local": start one)',
    )
    parser.add_argument("--horizon", type=int, default=None, help="control steps per rollout")
    parser.add_argument(
        "--episode", type=int, default=None, help="human reference episode (default: a held-out one)"
    )
    parser.add_argument("--seed", type=int, default=None, help="override the config's seed")
    parser.add_argument(
        "--init-tracking", type=Path, default=None, metavar="CKPT",
        help="start from method 1's joint targets for the same take (a `mimic train mop-tracking` "
        "checkpoint of --episode) instead of holding the home posture (beyond the thesis)",
    )  # fmt: skip
    parser.add_argument(
        "--start", choices=("first-pose", "home"), default="first-pose",
        help="without --init-tracking: hold the take's first pose (the IK of the mop head in its first frame, "
        "where every run's lead-in ends; default) or the home posture (the thesis's start; no lead-in)",
    )  # fmt: skip
    parser.add_argument(
        "--select-weights", action="store_true",
        help="choose the cost weights (α, β, γ, a1, a2, b, burn-in) by the recipe's [select] criterion on the "
        "TCN's training takes only and write OUT/weights.json + OUT/pilqr.toml (no training)",
    )  # fmt: skip
    runtime.add_threads_argument(parser)


def run_select(args: argparse.Namespace, cfg: PilqrConfig) -> int:
    """``--select-weights``: the grid search of :mod:`mimic.policies.pilqr.weights`."""
    t0 = time.perf_counter()
    embedder = TcnEmbedder.from_pretrained(args.tcn)
    held_out = [str(p) for p in embedder.extra.get("val_demonstrators", [])]
    config = {"pilqr": to_dict(cfg), "tcn": str(args.tcn), "dataset": str(args.dataset), "select": True}
    with runtime.train_log("pilqr-select", config, cfg.algorithm.seed) as log:
        takes = weights.collect(args, cfg, embedder.model, held_out)
        result = weights.select(cfg, takes)
        n = len(weights.grid(cfg.select))
        weights.write_selection(Path(args.out), cfg, result, n)
        log.add_output(Path(args.out) / "weights.json", "selected cost weights and the criterion")
        log.summary(
            criterion=result["criterion"], takes=len(takes), grid_points=n, seconds=time.perf_counter() - t0
        )
    w = ", ".join(f"{k} = {v:g}" for k, v in result["weights"].items())
    text = (f"weights by the [select] rule on {len(takes)} training takes ({n} grid points, {time.perf_counter() - t0:.0f} s): "
            f"{w}; criterion (mean imitation AUC) {result['criterion']:.3f}; train with --config {Path(args.out) / 'pilqr.toml'}")  # fmt: skip
    print(runtime.summary_line("pilqr", text, Path(args.out), log))
    return 0


def load_config(args: argparse.Namespace) -> PilqrConfig:
    def given(*keys: str) -> dict[str, Any]:
        return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}

    over: dict[str, Any] = given("workers", "horizon", "backend", "ray_address")
    if alg := given("iterations", "samples", "seed"):
        over["algorithm"] = alg
    return runtime.load_recipe(PilqrConfig, args.config, over, default=DEFAULT_CONFIG)


def _log_iteration(log: Any, i: int, stats: Any, terms: dict[str, np.ndarray], rollout_s: float) -> None:
    log.set_time(frame=i)
    log.scalars("train/cost", {"mean": stats.cost_mean, "std": stats.cost_std})
    log.scalars("train/cost_tcn", float(terms["tcn"].sum(axis=1).mean()))
    log.scalars("train/cost_height", float(terms["height"].sum(axis=1).mean()))
    for key in ("epsilon", "eta", "kl", "step_mult", "residual_fraction", "pi2_eta_mean", "kl_returned",
                "kl_returned_ratio_max", "pi2_share"):  # fmt: skip
        log.scalars(f"train/{key}", float(getattr(stats, key)))
    log.scalars(
        "train/improvement", {"predicted": stats.predicted_improvement, "actual": stats.actual_improvement}
    )
    log.scalars("train/rejected", float(stats.rejected))
    log.scalars("train/seconds", {"rollouts": rollout_s, **stats.seconds})
    log.scalars("train/kl_ratio_max", float(stats.kl_ratio_max))


def _log_rollout(log: Any, policy: Any, i: int) -> dict[str, Any]:

    out = rollout(policy, cameras=("first_person", "third_person"))
    for t in range(len(out["mop_head_pos_m"])):
        log.set_time(frame=i * 1000 + t, sim_time=t / policy.config.control_hz)
        for cam, frames in out["frames"].items():
            log.image(f"rollout/{cam}", frames[t])
    log.line_strip("world/mop_head_path", out["mop_head_pos_m"])
    return out


def _collect(sampler: Any, controller: Any, i: int) -> Any:
    """One batch of rollouts; rollouts that a simulator error ended are reported and left out."""

    samples = sampler.sample(controller)
    for f in samples.failures:
        print(f"pilqr: iteration {i}: rollout dropped ({f}); going on with {len(samples.X)} rollouts")
    return samples


def _iterate(log: Any, pilqr: Any, sampler: Any, make_policy: Any, cfg: PilqrConfig) -> tuple:
    """Initial samples, then ``iterations`` × (PILQR update + new samples); returns (samples, history)."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    samples = _collect(sampler, pilqr.controller, 0)
    rollout_s = time.perf_counter() - t0
    history = []
    for i in tqdm(range(1, cfg.algorithm.iterations + 1), desc="pilqr", unit="iter"):
        terms = pilqr.cost.terms(samples.X)
        stats = pilqr.iteration(samples)
        _log_iteration(log, i, stats, terms, rollout_s)
        history.append({"iteration": i, **dataclasses.asdict(stats), "rollout_seconds": rollout_s,
                        "failed_rollouts": list(samples.failures)})  # fmt: skip
        t0 = time.perf_counter()
        samples = _collect(sampler, pilqr.controller, i)
        rollout_s = time.perf_counter() - t0
        if i % cfg.log_frames_every == 0 or i == cfg.algorithm.iterations:
            _log_rollout(log, make_policy({}), i)
    return samples, history


def step_end_frames(frame_index: np.ndarray) -> np.ndarray:
    """The human frame at the *end* of each control step, (T,): ``frame_index[t + 1]``, the last one
    extrapolated by the step's frame count. The target commanded during step t is the pose wanted
    when it ends (one clock, docs/mop.md)."""
    idx = np.asarray(frame_index, dtype=int)
    step = int(idx[-1] - idx[-2]) if len(idx) > 1 else 1
    return np.append(idx[1:], idx[-1] + step)


def tracking_controller(
    ckpt: Path, episode: int, frame_index: np.ndarray, variance: float
) -> tuple[LinearGaussianController, np.ndarray]:
    """The open-loop controller that replays method 1's joint targets at PILQR's control steps, and
    its start pose.

    ``k_t = q_rad[step_end_frames(frame_index)[t]]`` of a mop-tracking checkpoint of the same take
    (its targets are per video frame; the target of step t is the pose for the frame at the step's
    end), ``K_t = 0``, ``Σ_t = variance·I``; the start pose (end of the lead-in) is
    ``q_rad[frame_index[0]]``, as method 1's execution starts.
    """
    track = TrackingPolicy.from_pretrained(ckpt)
    if track.config.episode != episode:
        raise ConfigError(
            f"--init-tracking {ckpt}: a tracking checkpoint of episode {track.config.episode}, but PILQR "
            f"imitates episode {episode} (give --episode {track.config.episode} or that take's checkpoint)"
        )
    q = track.q_rad
    ends = step_end_frames(frame_index)
    if int(ends[-1]) >= len(q):
        raise ConfigError(
            f"--init-tracking {ckpt}: {len(q)} frames of joint targets, PILQR's horizon needs frame "
            f"{int(ends[-1])} (is it from another dataset?)"
        )
    T, dU = len(frame_index), q.shape[1]
    pol = LinearGaussianController(
        np.zeros((T, dU, LAYOUT.dim)), q[ends].astype(float), np.tile(variance * np.eye(dU), (T, 1, 1))
    )
    return pol, q[int(frame_index[0])].astype(float)


def initial_controller(
    args: argparse.Namespace, cfg: PilqrConfig, episode: int, frame_index: np.ndarray
) -> tuple[LinearGaussianController, np.ndarray]:
    """(controller, start pose): method 1's targets (``--init-tracking``), or holding the take's first
    pose (the IK of the mop head in its first frame, :func:`first_pose`) where the lead-in ends."""
    alg = cfg.algorithm
    if args.init_tracking is not None:
        return tracking_controller(args.init_tracking, episode, frame_index, alg.init_variance)
    q0 = (
        HOME_Q_RAD.copy()
        if getattr(args, "start", "first-pose") == "home"
        else first_pose(Path(args.dataset), episode)
    )
    return LinearGaussianController.constant(cfg.horizon, LAYOUT.dim, q0, alg.init_variance), q0


def _finish_summary(pilqr: Pilqr, pol0: LinearGaussianController, make_policy: Any, history: list[dict],
                    t_start: float) -> dict[str, Any]:  # fmt: skip
    """Pick the returned controller and summarise the run.

    The controller returned is the best one the rollouts measured (:attr:`Pilqr.best_controller`)
    unless its noise-free rollout costs more than the start's: a run never ends above its start.
    """
    pol0_policy = dataclasses.replace(make_policy({}), controller=pol0)
    c0 = float(rollout(pol0_policy, cameras=())["cost"].sum())
    best = make_policy({})
    c1 = float(rollout(best, cameras=())["cost"].sum())
    if c1 > c0:
        pilqr.best_controller, c1, returned = pol0, c0, "start"
    else:
        returned = "best" if pilqr.best_controller is not pol0 else "start"
    alg = pilqr.cfg
    ratios = [h["kl_returned_ratio_max"] for h in history if np.isfinite(h["kl_returned_ratio_max"])]
    return {
        "initial_cost": c0, "final_cost": c1, "returned": returned,
        "initial_cost_mean": history[0]["cost_mean"], "best_cost_mean": float(pilqr.best_cost),
        "rejected_steps": int(sum(h["rejected"] for h in history)),
        "kl_returned_ratio_max": float(max(ratios)) if ratios else float("nan"),
        "predicted_improvement": [h["predicted_improvement"] for h in history],
        "actual_improvement": [h["actual_improvement"] for h in history],
        "kl_returned": [h["kl_returned"] for h in history],
        "rollouts": alg.samples * (alg.iterations + 1), "seconds": time.perf_counter() - t_start,
    }  # fmt: skip


def run(args: argparse.Namespace) -> int:

    runtime.set_threads(getattr(args, "threads", 1))
    cfg = load_config(args)
    if getattr(args, "select_weights", False):
        return run_select(args, cfg)
    alg = cfg.algorithm
    embedder = TcnEmbedder.from_pretrained(args.tcn)
    held_out, tcn = embedder.extra.get("val_demonstrators", []), embedder.model
    episode = (
        args.episode if args.episode is not None else pick_human_episode(args.dataset, args.motion, held_out)
    )
    human = human_embeddings(args.dataset, episode, tcn, cfg.horizon, cfg.control_hz)
    cost = make_cost(cfg, human.v)
    pol0, start_q = initial_controller(args, cfg, episode, human.frame_index)
    pilqr = Pilqr(alg, cost, pol0)
    factory = MopEnvFactory(
        str(Path(args.tcn).resolve()), cfg.horizon, cfg.control_hz, cfg.image_size,
        start_q=tuple(float(v) for v in start_q),
    )  # fmt: skip
    meta = {"dataset": str(args.dataset), "motion": human.task, "demonstrator": human.demonstrator,
            "init": getattr(args, "start", "first-pose") if args.init_tracking is None else str(args.init_tracking)}  # fmt: skip

    def make_policy(extra: dict) -> MopPolicy:
        return MopPolicy(
            pilqr.best_controller, cfg, human.v, factory.tcn_dir, episode, human.frame_index,
            {**meta, **extra}, start_q,
        )  # fmt: skip

    config = {"pilqr": to_dict(cfg), **meta, "tcn": str(args.tcn), "episode": episode, "out": str(args.out)}
    t_start = time.perf_counter()
    with runtime.train_log(
        "pilqr", config, alg.seed, recipe=runtime.recipe_file(args.config, DEFAULT_CONFIG)
    ) as log:
        sampler = make_sampler(factory, pol0, cfg)
        try:
            samples, history = _iterate(log, pilqr, sampler, make_policy, cfg)
        finally:
            sampler.shutdown()
        pilqr.observe(samples)  # the last batch can make the last controller the best
        summary = _finish_summary(pilqr, pol0, make_policy, history, t_start)
        policy = PilqrPolicy(make_policy({**summary, "history": history}))
        out = runtime.finish(log, policy, args.out, "PILQR controller checkpoint (model.safetensors + config.json)",
                             **{k: v for k, v in summary.items() if not isinstance(v, list)})  # fmt: skip
    text = (f"{human.task} (episode {episode}), {summary['rollouts']} rollouts in {summary['seconds']:.0f} s "
            f"with {cfg.workers} worker(s) ({cfg.backend}); noise-free cost {summary['initial_cost']:.2f} → "
            f"{summary['final_cost']:.2f} (returned: {summary['returned']}; {summary['rejected_steps']} step(s) undone, "
            f"max KL/ε of a returned step {summary['kl_returned_ratio_max']:.2f})")  # fmt: skip
    print(runtime.summary_line("pilqr", text, out, log))
    return 0
