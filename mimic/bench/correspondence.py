"""Correspondence speed (thesis ch. 2, issue §6): MLP vs SVR-RBF inference, MLP training time.

Inference, all measured in this run on the same simulated Vive data:

* single-sample latency p50/p99 (µs) of the MLP — numpy forward pass of the extracted weights with
  the standardisation and the sigmoids' affine parts folded in (:meth:`MLPModel.predict_one_fast`,
  float64 and float32) and ``torch.inference_mode`` with one thread — against SVR-RBF's predict of one sample (numpy kernel expansion over its support
  vectors, the same arrays scikit-learn's ``SVR.predict`` uses); target p50 ≤ 25 µs, p99 ≤ 100 µs,
  far inside one 90 Hz Vive frame (11 ms);
* batch throughput (samples/s, batches of 1024) of both;
* ``select_action`` latency p50/p99 (µs) of the same MLP through the policy contract, one
  ``(1, 14)`` observation tensor per call: the LeRobot policy (``mimic_correspondence``, as
  ``lerobot-eval`` calls it: pre-processor → ``select_action`` → post-processor, and
  ``select_action`` alone) and mimic's :class:`CorrespondencePolicy` (tensor → numpy forward →
  tensor), each against mimic's numpy path (:meth:`MLPModel.predict_one_fast`) in the same run.

Teleoperation loop (:func:`teleop_loop_rows`): one 100 Hz frame of ``mimic teleop pick-place``
without the physics — the operator's step (perception delay, phase logic, visual servo, Vive state
with sway and noise), the MLP (fast single-sample path; with ``--calibrated`` inputs also the body
normalisation) and the One Euro filter — p50/p99 against the MLP alone in the same run; target
p99 ≤ 1 ms (a tenth of the frame).

Training: wall time of the MLP (5 × 64, Adam) on ``--scale paper``-sized right-arm data (44,941
frames, simulated in memory; the simulation is not counted), one torch thread, with the recipe's
hyper-parameters (``policies/correspondence-mlp.toml``: early stopping on the validation split) and
with the §2.4.5 training-loss rule alone; target ≤ 5 min. ``quick`` uses 4,000 frames and a
20-epoch cap.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mimic.bench import BenchRow
from mimic.errors import CheckpointError
from mimic.eval.correspondence import model_config
from mimic.policies.correspondence.config import CorrespondenceConfig, MLPConfig
from mimic.policies.correspondence.data import CorrespondenceData
from mimic.policies.correspondence.mlp import MLPModel
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.policies.correspondence.train import fit_mlp, fit_model
from mimic.policies.lerobot_plugin.export import export_lerobot
from mimic.policies.lerobot_plugin.modeling_mimic_correspondence import MimicCorrespondencePolicy
from mimic.sources.vive import ViveBaxterConfig, ViveBaxterSource, relative_state, simulate_session
from mimic.sources.vive_calibration import normalise_state
from mimic.teleop.one_euro import OneEuroConfig, OneEuroFilter
from mimic.teleop.operator import Operator, Seen
from mimic.teleop.pick_place import VIVE_HZ, _advance, _goal, operator_bodies

SUITE = "correspondence"


def _latencies_us(fn: Callable[[np.ndarray], Any], X: np.ndarray, n: int) -> np.ndarray:
    for x in X[:50]:
        fn(x)  # warm-up
    out = np.empty(n)
    for i in range(n):
        x = X[i % len(X)]
        t0 = time.perf_counter_ns()
        fn(x)
        out[i] = (time.perf_counter_ns() - t0) / 1e3
    return out


def _throughput(fn: Callable[[np.ndarray], Any], X: np.ndarray, reps: int) -> float:
    fn(X)
    t0 = time.perf_counter()
    for _ in range(reps):
        fn(X)
    return reps * len(X) / (time.perf_counter() - t0)


def simulated_arrays(frames_per_demo: list[int], seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, Y, episode)`` of right-arm sessions simulated in memory (no dataset written)."""

    src = ViveBaxterSource(ViveBaxterConfig(demonstrators=max(2, len(frames_per_demo)), body_seed=seed))
    X, Y, E = [], [], []
    for d, n in enumerate(frames_per_demo):
        s = simulate_session(src.body(d), "right", int(n), np.random.default_rng([seed, d]))
        X.append(relative_state(s.vive["left"], s.vive["right"], s.vive["headset"]))
        Y.append(s.q_arm)
        E.append(np.full(int(n), d))
    return np.concatenate(X), np.concatenate(Y), np.concatenate(E)


def _models(X: np.ndarray, Y: np.ndarray, E: np.ndarray) -> tuple[Any, Any]:
    import torch

    torch.set_num_threads(1)
    d = CorrespondenceData(X, Y, np.zeros((len(X), 7)), E, np.full(len(X), "right"), E, root=None)  # type: ignore[arg-type]
    mlp = fit_model(
        d,
        CorrespondenceConfig(
            model="mlp", inputs="both", target="joint", mlp=MLPConfig(max_epochs=3, window=2)
        ),
        progress=False,
    )
    svr = fit_model(d, CorrespondenceConfig(model="svr-rbf", inputs="both", target="joint"), progress=False)
    return mlp, svr


def inference_rows(mlp: Any, svr: Any, X: np.ndarray, n: int) -> list[BenchRow]:
    import torch

    torch.set_num_threads(1)
    net = mlp.to_torch().float()
    std = mlp.std

    def torch_one(x: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            z = torch.from_numpy(((x - std.x_mean) / std.x_std).astype(np.float32))
            return net(z).numpy() * std.y_std + std.y_mean

    impls = (
        ("numpy", mlp.predict_one_fast()),
        ("numpy32", mlp.predict_one_fast(np.float32)),
        ("torch", torch_one),
        ("svr", svr.predict),
    )
    lat = {k: _latencies_us(f, X, n) for k, f in impls}
    p = {k: (float(np.percentile(v, 50)), float(np.percentile(v, 99))) for k, v in lat.items()}
    sv = svr.S.shape[0]
    note = f"SVR-RBF has {sv} support vectors (subsample {svr.info.get('subsample')})"
    targets = ((0, "p50", 25.0), (1, "p99", 100.0))  # (index into p[...], percentile, target µs)
    rows = [
        BenchRow(
            SUITE,
            f"MLP 1-sample {pct} ({impl})",
            p[key][i],
            "µs",
            f"SVR-RBF 1-sample {pct}",
            p["svr"][i],
            f"<= {target:g} µs",
            p[key][i] <= target,
            note if (key, i) == ("numpy", 0) else "",
        )
        for key, impl in (("numpy", "numpy"), ("numpy32", "numpy float32"), ("torch", "torch, 1 thread"))
        for i, pct, target in targets
    ]
    B = X[:1024] if len(X) >= 1024 else np.resize(X, (1024, 14))
    reps = 5 if n <= 2000 else 20
    mt, st = _throughput(mlp.predict, B, reps), _throughput(svr.predict, B, max(1, reps // 5))
    rows.append(
        BenchRow(SUITE, "MLP batch throughput (numpy, 1024)", mt, "samples/s", "SVR-RBF batch throughput", st)
    )
    return rows


def select_action_rows(mlp: Any, X: np.ndarray, n: int) -> list[BenchRow]:
    """``select_action`` p50/p99 through the LeRobot wrapper and mimic's policy vs the numpy path."""
    import tempfile

    import torch
    from lerobot.policies.factory import make_pre_post_processors

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        CorrespondencePolicy(mlp).save_pretrained(Path(tmp) / "mimic")
        out = export_lerobot(Path(tmp) / "mimic", Path(tmp) / "lerobot")
        lr = MimicCorrespondencePolicy.from_pretrained(out)
        pre, post = make_pre_post_processors(lr.config, pretrained_path=str(out))
    ours = CorrespondencePolicy(mlp)
    obs = [{"observation.state": torch.as_tensor(x[None], dtype=torch.float32)} for x in X[:1000]]
    k = iter(range(10**9))

    def lerobot_full(_: np.ndarray) -> Any:
        return post(lr.select_action(pre(obs[next(k) % len(obs)])))

    def lerobot_bare(_: np.ndarray) -> Any:
        return lr.select_action(obs[next(k) % len(obs)])

    def mimic_policy(_: np.ndarray) -> Any:
        return ours.select_action(obs[next(k) % len(obs)])

    base = _latencies_us(mlp.predict_one_fast(), X, n)
    rows = []
    for label, fn in (("LeRobot policy + processors", lerobot_full), ("LeRobot policy alone", lerobot_bare),
                      ("mimic CorrespondencePolicy", mimic_policy)):  # fmt: skip
        lat = _latencies_us(fn, X, n)
        for pct in (50, 99):
            rows.append(BenchRow(
                SUITE, f"MLP select_action p{pct} ({label})", float(np.percentile(lat, pct)), "µs",
                f"MLP 1-sample p{pct} (mimic numpy path)", float(np.percentile(base, pct)),
                note="one (1, 14) float32 tensor per call, 1 torch thread" if pct == 50 else "",
            ))  # fmt: skip
    return rows


def training_rows(quick: bool) -> list[BenchRow]:
    """MLP training time on ``--scale paper``-sized right-arm data: the recipe and the thesis's rule."""
    import torch

    frames = [400] * 10 if quick else list(ViveBaxterConfig(scale="paper").session_frames()["right"])
    t0 = time.perf_counter()
    X, Y, E = simulated_arrays(frames, seed=1)
    sim_s = time.perf_counter() - t0
    recipe = model_config("mlp", "right", 0, None)  # mimic's shipped policies/correspondence-mlp.toml
    # the thesis: its 5 x 64 sigmoid net and its stopping rule alone (no early stopping)
    thesis = dataclasses.replace(recipe, mlp=dataclasses.replace(recipe.mlp, patience=0, depth=5, width=64))
    if quick:
        recipe, thesis = (
            dataclasses.replace(
                c, mlp=dataclasses.replace(c.mlp, max_epochs=20, window=min(c.mlp.window, 20))
            )
            for c in (recipe, thesis)
        )
    torch.set_num_threads(1)  # as `mimic train correspondence`: one thread trains a 64-wide net fastest
    rows = []
    for label, cfg in (("recipe (early stopping)", recipe), ("thesis rule only", thesis)):
        t0 = time.perf_counter()
        m = fit_mlp(X, Y, E, cfg, progress=False)
        dt = time.perf_counter() - t0
        if not isinstance(m, MLPModel):
            raise CheckpointError(f"fit_mlp returned a {type(m).__name__}, not an MLP (no training info)")
        info = m.info
        note = (
            f"{len(X)} frames (simulated in {sim_s:.0f} s, not counted), batch {cfg.mlp.batch_size}, "
            f"{info['epochs']} epochs, converged={info['converged']}, best epoch {info['best_epoch']} "
            f"(rule: loss range < {cfg.mlp.tol} over {cfg.mlp.window} epochs; patience {cfg.mlp.patience}; "
            f"cap {cfg.mlp.max_epochs})"
        )
        name = f"MLP training, {label}" + (" (quick: 4k frames, 20-epoch cap)" if quick else ", paper scale")
        stopped = bool(info["converged"]) or info["best_epoch"] is not None  # its rule fired, not the cap
        met = None if quick else stopped and dt <= 300.0
        rows.append(BenchRow(SUITE, name, dt, "s", "", None, "<= 300 s on 2 cores", met, note))
    return rows


def teleop_loop_rows(mlp: Any, n: int) -> list[BenchRow]:
    """p50/p99 of one teleop frame (operator step + model + filter), raw and calibrated inputs."""

    dt = 1.0 / VIVE_HZ
    fast = mlp.predict_one_fast()
    B, up = np.array([0.0, -0.1, 0.82]), np.array([0.0, 0.0, 1.0])

    def make_frame(calibrated: bool) -> Callable[[np.ndarray], np.ndarray]:
        op = Operator(operator_bodies(1, 0)[0], dt, np.random.default_rng(0))
        filt = OneEuroFilter(OneEuroConfig(), dt)
        rng = np.random.default_rng(1)

        def frame(x: np.ndarray) -> np.ndarray:
            grip = np.array([0.0, -0.4, 0.95]) + 0.01 * rng.standard_normal(3)
            seen = op.see(Seen(grip, np.eye(3), np.array([0.0, -0.4, 0.82])))
            goal = _goal(op, seen, B, B + 0.1 * up)
            _advance(op, seen, float(np.linalg.norm(goal - seen.grip_m)), 0.1, dt)
            op.servo(goal, np.eye(3), seen)
            state = op.vive_state()
            return filt(fast(normalise_state(state, op.calibration) if calibrated else state))

        return frame

    out = {
        label: _latencies_us(make_frame(cal), np.zeros((1, 14)), n)
        for label, cal in (("raw", False), ("calibrated", True))
    }
    base = _latencies_us(fast, np.zeros((1, 14)) + 0.1, n)
    rows = []
    for label, lat in out.items():
        for pct in (50, 99):
            v = float(np.percentile(lat, pct))
            rows.append(
                BenchRow(
                    SUITE,
                    f"teleop loop p{pct} (operator + MLP + One Euro, {label} inputs)",
                    v,
                    "µs",
                    f"MLP 1-sample p{pct} alone",
                    float(np.percentile(base, pct)),
                    "<= 1000 µs" if pct == 99 else "",
                    v <= 1000.0 if pct == 99 else None,
                    "no physics: the operator, the model and the filter of one 100 Hz frame",
                )
            )
    return rows


def run(quick: bool) -> list[BenchRow]:
    """The suite's rows (see module docstring)."""
    X, Y, E = simulated_arrays([1000] * 4 if quick else [1000] * 5, seed=0)
    mlp, svr = _models(X, Y, E)
    rows = inference_rows(mlp, svr, X, 2000 if quick else 20000)
    rows += select_action_rows(mlp, X, 2000 if quick else 20000)
    rows += teleop_loop_rows(mlp, 2000 if quick else 20000)
    rows += training_rows(quick)
    return rows
