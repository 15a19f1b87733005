"""``mimic teleop pick-place``: closed-loop VR teleoperation of Baxter through a correspondence model (Table IV).

Thesis §2.4.6.2: a teleoperator moves Baxter's arm from neutral to the white box at A, grasps it,
and carries it to B; a trial succeeds when that happens within one minute. Here the scene is
:mod:`mimic.robots.baxter_pick_place` (MuJoCo physics, real gripper contacts), the teleoperator is
:class:`mimic.teleop.operator.Operator` (200 ms visual delay), and every Vive frame
(``VIVE_HZ`` = 100 Hz: the rate nearest the Vive's 90 Hz that is a whole number of 2 ms physics
steps) the controller poses go through the model (``predict(state) -> 7 joints``) and the right arm
tracks them with the adapter's joint-position control, at most at Baxter's joint speed limits. Success: the box rests within
``TOLERANCE_M`` (4 cm, horizontal) of B, released, before ``max_seconds`` (60 s).

Every policy, the true-IK oracle included, gets exactly the same input: the Vive state the operator's
controllers produce (sway, tracking noise, the 200 ms visual delay of the operator's loop), and its
joint output goes through the same One Euro filter (:mod:`mimic.teleop.one_euro`, default on,
``--no-filter`` off). Before the clock starts the operator calibrates (arms out / arms down), takes
the ready pose, and the arm is engaged at the policy's (filtered) output for that pose and left to
settle for :data:`ENGAGE_S`, so a trial starts from where the model puts the arm, not from Baxter's
neutral posture.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.errors import ConfigError
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.robots import baxter_pick_place as scene
from mimic.robots.baxter import BaxterAdapter
from mimic.robots.baxter_model import baxter_kinematics, joint_names, neutral_q
from mimic.robots.render_env import setup_rendering
from mimic.runlog import RunLog
from mimic.sources import vive_body as vb
from mimic.sources.vive import fk_eef
from mimic.sources.vive_body import sample_body
from mimic.sources.vive_calibration import normalise_state
from mimic.sources.vive_trainer import WorkspaceMap, rest_q, true_ik
from mimic.teleop.one_euro import OneEuroConfig, OneEuroFilter
from mimic.teleop.operator import (
    DWELL_S,
    GRASP_TOL_M,
    RETRY_S,
    STEADY_M,
    HandRange,
    Operator,
    Seen,
    hand_range_from_dataset,
    rotation_log,
)
from mimic.teleop.pick_place_report import TrialResult, jitter_table, table4, table4_rows

VIVE_HZ = 100.0
TOLERANCE_M = 0.04
PRE_GRASP_M, CARRY_M = 0.10, 0.12
# Baxter's joint speed limits (rad/s, s0 s1 e0 e1 w0 w1 w2; Rethink hardware specification): its
# position controller never moves a joint faster, whatever the command.
JOINT_SPEED_RAD_S = np.array([2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0])
_UP = np.array([0.0, 0.0, 1.0])
ENGAGE_S = 0.5  # the arm settles at the policy's output for the ready pose before the clock starts
Policy = Callable[[np.ndarray, Operator], np.ndarray]  # (state (14,), operator) -> right-arm joints (7,)


def true_ik_policy() -> Policy:
    """The oracle: the generator's own map + IK of the hand pose *the Vive reports* (same input as a model).

    The controlling controller's pose in ``state`` is relative to the measured headset; the oracle
    puts it back in the operator's body frame with the headset where it sits in a still, upright
    head (it knows the body: that is what makes it the oracle), so head and torso sway, Vive noise
    and the operator's delay reach it exactly as they reach a learned model; only the learned map's
    error is missing.
    """

    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q = {"q": rest_q("right")}

    def policy(state: np.ndarray, op: Operator) -> np.ndarray:
        b = op.body
        head_b = b.neck_b() + np.array([vb.HEADSET_FORWARD_M, 0.0, b.eye_above_chin_m])
        _, R0 = b.T_world_body()
        p_b = head_b + R0.inv().apply(np.asarray(state[7:10]))  # right_w − headset_w, headset still
        rv_b = (R0.inv() * Rotation.from_quat(state[10:14])).as_rotvec()
        q["q"] = true_ik("right", WorkspaceMap(b, "right"), p_b, rv_b, q["q"])
        return q["q"][idx]

    return policy


def model_policy(model: Any, calibrated: bool = False) -> Policy:
    """A correspondence model as a policy; ``calibrated`` models get the operator's calibration."""

    fast = model.predict_one_fast() if hasattr(model, "predict_one_fast") else model.predict
    if calibrated:
        return lambda state, op: fast(normalise_state(state, op.calibration))
    return lambda state, op: fast(state)


def _goal(op: Operator, seen: Seen, B: np.ndarray, grasp_box: np.ndarray) -> np.ndarray:
    """The grip-site goal of the phase; far from the target the operator aims higher (clears the box)."""
    phase = op.phase
    if phase == "reach":
        clear = min(0.4 * float(np.linalg.norm((seen.box_m - seen.grip_m)[:2])), 0.15)
        return seen.box_m + (PRE_GRASP_M + clear) * _UP
    if phase == "descend":
        return seen.box_m
    if phase == "grasp":
        return grasp_box
    if phase == "lift":
        return grasp_box + CARRY_M * _UP
    if phase in ("lower", "release"):
        return B + 0.005 * _UP
    if phase in ("carry", "retreat", "done"):
        return B + CARRY_M * _UP
    raise KeyError(phase)


def _advance(op: Operator, seen: Seen, err_m: float, rot_err: float, dt: float) -> str | None:
    """The operator's phase logic on what it sees; returns a gripper command ("close"/"open") or None.

    The behaviours and their reasons are in :mod:`mimic.teleop.operator` (dwell, lift-and-retry).
    """
    op.phase_t += dt
    op.note_seen(seen.grip_m)
    nxt, cmd = None, None
    holding = np.linalg.norm(seen.box_m - seen.grip_m) < 0.05
    if op.phase == "reach" and err_m < 0.025 and rot_err < 0.35:
        nxt = "descend"
    elif op.phase == "descend" and op.steady_on(seen.box_m, GRASP_TOL_M, STEADY_M, DWELL_S):
        nxt, cmd = "grasp", "close"
    elif op.phase == "descend" and op.phase_t > RETRY_S:
        nxt = "reach"  # could not settle the gripper on the box: lift and try again
        op.retries += 1
    elif op.phase == "grasp" and op.phase_t > 0.8:
        nxt = "lift"
    elif op.phase in ("lift", "carry", "lower") and not holding:
        nxt, cmd = "reach", "open"  # the box did not come up, or dropped: open, go back up, retry
        op.retries += 1
    elif op.phase == "lift" and err_m < 0.03:
        nxt = "carry"
    elif op.phase == "carry" and err_m < 0.025:
        nxt = "lower"
    elif op.phase == "lower" and (err_m < 0.012 or (op.phase_t > 5.0 and err_m < 0.02)):
        nxt, cmd = "release", "open"
    elif op.phase == "release" and op.phase_t > 0.6:
        nxt = "retreat"
    if nxt is not None:
        op.phase, op.phase_t = nxt, 0.0
    return cmd


def run_trial(
    policy: Policy,
    body: Any,
    seed: int,
    max_seconds: float = 60.0,
    log: Any = None,
    camera_hz: float = 2.0,
    name: str = "policy",
    operator_id: int = 0,
    trial: int = 0,
    hand_range: HandRange | None = None,
    output_filter: OneEuroConfig | None = None,
) -> TrialResult:
    """One randomised pick-and-place trial; logs joints/poses (10 Hz) and the camera to ``log`` if given.

    ``hand_range``: the demonstrators' range the operator keeps to (None: the reach only);
    ``output_filter``: the One Euro filter on the policy's joints (None: the default, on).
    """

    setup_rendering()  # before robosuite/mujoco are imported (the scene's objects import them)

    rng = np.random.default_rng(seed)
    layout = scene.sample_layout(rng)
    adapter = BaxterAdapter(
        scene=scene.pick_place_scene(layout),
        control_freq_hz=VIVE_HZ,
        cameras=(scene.VIEW_CAMERA,) if log is not None and camera_hz > 0 else None,
    )
    try:
        adapter.reset(seed)
        adapter.set_gripper("right", -1.0)
        right = np.array(
            [adapter.joint_names.index(f"right_{j}") for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
        )
        lo, hi = adapter.joint_limits()
        q_cmd = adapter.joint_positions()
        q_cmd[[adapter.joint_names.index(n) for n in adapter.joint_names if n.startswith("left_")]] = (
            neutral_q()[7:]
        )
        dt = 1.0 / VIVE_HZ
        op = Operator(body, dt, rng, hand_range=hand_range)
        filt = OneEuroFilter(output_filter or OneEuroConfig(), dt)
        # engage: the arm at the policy's output for the ready pose, settled, before the clock starts
        q_cmd[right] = np.clip(policy(op.vive_state(), op), lo[right], hi[right])
        filt.reset(q_cmd[right])
        adapter.set_joint_positions(q_cmd)
        for _ in range(int(ENGAGE_S * VIVE_HZ)):
            adapter.apply_joint_targets(q_cmd)
        _, R0 = scene.grip_site(adapter)
        R_goal = Rotation.align_vectors([[0.0, 0.0, -1.0]], [R0[:, 2]])[0].as_matrix() @ R0
        grasp_box = scene.box_position(adapter)
        t, success = 0.0, False
        for k in range(int(max_seconds * VIVE_HZ)):
            grip, R_grip = scene.grip_site(adapter)
            seen = op.see(Seen(grip, R_grip, scene.box_position(adapter)))
            goal = _goal(op, seen, layout.B_m, grasp_box)
            err = float(np.linalg.norm(goal - seen.grip_m))
            rot_err = float(np.linalg.norm(rotation_log(R_goal @ seen.R_grip.T)))
            phase_before = op.phase
            cmd = _advance(op, seen, err, rot_err, dt)
            if cmd is not None:
                adapter.set_gripper("right", 1.0 if cmd == "close" else -1.0)
            if op.phase == "grasp" and phase_before != "grasp":
                grasp_box = seen.box_m.copy()
            op.servo(_goal(op, seen, layout.B_m, grasp_box), R_goal, seen)
            q_want = np.clip(filt(policy(op.vive_state(), op)), lo[right], hi[right])
            q_cmd[right] += np.clip(q_want - q_cmd[right], -JOINT_SPEED_RAD_S * dt, JOINT_SPEED_RAD_S * dt)
            adapter.apply_joint_targets(q_cmd)
            t = (k + 1) * dt
            box = scene.box_position(adapter)
            if log is not None:
                _log_step(log, adapter, k, t, q_cmd, camera_hz, op.phase, err)
            if op.phase in ("release", "retreat") and _placed(box, layout.B_m, adapter):
                success = True
                break
        box = scene.box_position(adapter)
        return TrialResult(
            name,
            operator_id,
            trial,
            success,
            t,
            op.phase,
            float(np.linalg.norm((box - layout.B_m)[:2])),
            op.retries,
        )
    finally:
        adapter.close()


def hold_still_jitter(
    policy: Policy, body: Any, seed: int, output_filter: OneEuroConfig, seconds: float = 5.0
) -> dict[str, float]:
    """Gripper jitter with the hand held still: RMS distance (m) of the FK hand from its mean.

    The operator holds the ready pose (head, torso and resting hand sway; the Vive adds noise) for
    ``seconds`` at 100 Hz; the same states go through the policy, and its joints are measured raw and
    through the filter (after a 1 s warm-up of the filter). Kinematic: no physics, no speed limits.
    """

    dt = 1.0 / VIVE_HZ
    op = Operator(body, dt, np.random.default_rng(seed))
    filt = OneEuroFilter(dataclasses.replace(output_filter, enabled=True), dt)
    raw, smooth = [], []
    for _ in range(int((seconds + 1.0) * VIVE_HZ)):
        q = np.asarray(policy(op.vive_state(), op), dtype=float)
        raw.append(q)
        smooth.append(filt(q))
    warm = int(VIVE_HZ)

    def rms(Q: list[np.ndarray]) -> float:
        p = fk_eef("right", np.asarray(Q[warm:]))[:, :3]
        return float(np.sqrt(np.mean(np.sum((p - p.mean(0)) ** 2, axis=1))))

    return {"raw_m": rms(raw), "filtered_m": rms(smooth)}


def _placed(box: np.ndarray, B: np.ndarray, adapter: Any) -> bool:
    resting = box[2] < scene.TABLE_TOP_Z_M + scene.BOX_HALF_M + 0.01
    grip, _ = scene.grip_site(adapter)
    return bool(resting and np.linalg.norm((box - B)[:2]) < TOLERANCE_M and np.linalg.norm(grip - box) > 0.03)


def _log_step(
    log: Any, adapter: Any, k: int, t: float, q_cmd: np.ndarray, camera_hz: float, phase: str, err: float
) -> None:
    every = int(VIVE_HZ / 10)
    if k % every:
        return
    log.set_time(frame=k, sim_time=t)
    log.joints("robot/joints", list(adapter.joint_names), commanded=q_cmd, achieved=adapter.joint_positions())
    log.transforms("world/robot", adapter.link_poses())
    log.scalars("teleop/servo_error_m", err)
    log.text("teleop/phase", phase)
    if camera_hz > 0 and k % int(VIVE_HZ / camera_hz) == 0:
        log.image(f"camera/{scene.VIEW_CAMERA}", adapter.render(scene.VIEW_CAMERA, 160, 120))


def operator_bodies(n: int, seed: int) -> list[Any]:
    """``n`` teleoperators drawn from the same population as the demonstrators (ids 100, 101, ...)."""

    return [sample_body(100 + i, np.random.default_rng([seed, 100 + i])) for i in range(n)]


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
        help="dataset whose demonstrators' hand range the operator keeps to (default: each checkpoint's "
        "training dataset; the oracle uses this or the first checkpoint's)",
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
        "--jitter-seconds",
        type=float,
        default=5.0,
        help="hand-still jitter measurement per policy and operator, with and without the filter (0: skip)",
    )


def _policies(args: argparse.Namespace) -> list[tuple[str, Any, bool, Path | None]]:
    """``(name, model or None for the oracle, calibrated, training dataset)``; bad checkpoints named first."""

    out: list[tuple[str, Any, bool, Path | None]] = []
    for p in args.policy:
        loaded = CorrespondencePolicy.from_pretrained(p)  # mimic's or lerobot-train's layout
        if loaded.arm != "right":
            raise ConfigError(
                f"{p}: the pick-and-place task uses the right arm; this model is for the {loaded.arm} arm"
            )
        cal = bool(loaded.config.calibrated)
        name = loaded.model.name + ("-cal" if cal else "") + ("-lag" if loaded.config.align_lag else "")
        ds = loaded.extra.get("dataset")
        out.append((name, loaded.model, cal, Path(ds) if ds else None))
    names = [n for n, *_ in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"--policy: two checkpoints of the same model and options ({', '.join(names)})")
    if args.true_ik:
        first = args.dataset or next((d for *_, d in out if d is not None), None)
        out.insert(0, ("true-ik", None, False, first))
    return out


def run(args: argparse.Namespace) -> int:

    setup_rendering()
    from tqdm import tqdm

    if not args.policy and not args.true_ik:
        raise ConfigError("give --policy DIR... and/or --true-ik")
    if args.operators < 1 or args.trials < 1 or args.max_seconds <= 0 or args.jitter_seconds < 0:
        raise ConfigError(
            "--operators and --trials must be >= 1, --max-seconds > 0 and --jitter-seconds >= 0"
        )
    filt = OneEuroConfig(not args.no_filter, args.filter_min_cutoff, args.filter_beta)
    policies = _policies(args)
    ranges: dict[Path, HandRange] = {}
    sources: list[Path] = []  # each policy's demonstrator dataset, aligned with ``policies``
    for name, _, _, ds in policies:
        src = args.dataset or ds
        if src is None:
            raise ConfigError(
                f"{name}: no training dataset recorded; give --dataset (the demonstrators' range)"
            )
        sources.append(src)
        if src not in ranges:
            ranges[src] = hand_range_from_dataset(src)  # every dataset read before anything runs
    bodies = operator_bodies(args.operators, args.seed)
    results: list[TrialResult] = []
    jitter: dict[str, list[dict[str, float]]] = {}
    cfg = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if not k.startswith("_")}
    with RunLog(
        "teleop-pick-place", config=cfg | {"policy": [str(p) for p in args.policy]}, seed=args.seed
    ) as log:
        bar = tqdm(total=len(policies) * len(bodies) * args.trials, unit="trial", desc="pick-place")
        for (name, model, cal, _), src in zip(policies, sources, strict=True):
            hr = ranges[src]

            def make() -> Policy:
                return true_ik_policy() if model is None else model_policy(model, cal)  # noqa: B023

            for o, body in enumerate(bodies):
                if args.jitter_seconds > 0:
                    j = hold_still_jitter(make(), body, 10_000 + o, filt, args.jitter_seconds)
                    jitter.setdefault(name, []).append(j)
                for t in range(args.trials):
                    log.text("teleop", f"trial: {name}, operator {o}, trial {t}")
                    r = run_trial(
                        make(),
                        body,
                        seed=1000 * args.seed + 10 * o + t,
                        max_seconds=args.max_seconds,
                        log=log,
                        camera_hz=args.camera_hz,
                        name=name,
                        operator_id=o,
                        trial=t,
                        hand_range=hr,
                        output_filter=filt,
                    )
                    results.append(r)
                    log.text("teleop", f"result: {asdict(r)}")
                    # after every trial, so an interrupted run keeps what it measured
                    (log.dir / "trials.json").write_text(json.dumps([asdict(x) for x in results], indent=2))
                    bar.update(1)
                    bar.set_postfix_str(f"{name}: {sum(x.success for x in results if x.policy == name)} ok")
        bar.close()
        table = table4(results)
        if jitter:
            table += "\n\n" + jitter_table(jitter)
        md = log.dir / "table4.md"
        md.write_text(table + "\n")
        doc = {
            "table4": table4_rows(results),
            "jitter": jitter,
            "filter": asdict(filt),
            "hand_range": {
                str(k): {"u_lo": v.u_lo.tolist(), "u_hi": v.u_hi.tolist(), "wrist_max_rad": v.wrist_max_rad}
                for k, v in ranges.items()
            },
            "trials": [asdict(r) for r in results],
        }
        (log.dir / "results.json").write_text(json.dumps(doc, indent=2))
        (log.dir / "trials.json").write_text(json.dumps([asdict(r) for r in results], indent=2))
        log.add_output(md, "Table IV")
        rates = {n: float(np.mean([r.success for r in results if r.policy == n])) for n, *_ in policies}
        log.summary(**{f"{n}_success": v for n, v in rates.items()})
    print(table)
    print(
        "teleop pick-place: "
        + ", ".join(f"{n} {100 * v:.0f}% success" for n, v in rates.items())
        + f"; run log {log.dir}"
    )
    return 0
