"""``mimic teleop pick-place``: closed-loop VR teleoperation of Baxter through a correspondence model (Table IV).

Thesis §2.4.6.2: a teleoperator moves Baxter's arm from neutral to the white box at A, grasps it,
and carries it to B; a trial succeeds when that happens within one minute. Here the scene is
:mod:`mimic.robots.baxter_pick_place` (MuJoCo physics, real gripper contacts), the teleoperator is
:class:`mimic.teleop.operator.Operator` (200 ms visual delay), and every Vive frame
(``VIVE_HZ`` = 100 Hz: the rate nearest the Vive's 90 Hz that is a whole number of 2 ms physics
steps) the controller poses go through the model (``predict(state) -> 7 joints``) and the right arm
tracks them with the adapter's joint-position control, at most at Baxter's joint speed limits. Success: the box rests within
``TOLERANCE_M`` (4 cm, horizontal) of B, released, before ``max_seconds`` (60 s).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.robots import baxter_pick_place as scene
from mimic.teleop.operator import Operator, Seen

VIVE_HZ = 100.0
TOLERANCE_M = 0.04
PRE_GRASP_M, CARRY_M = 0.10, 0.12
# Baxter's joint speed limits (rad/s, s0 s1 e0 e1 w0 w1 w2; Rethink hardware specification): its
# position controller never moves a joint faster, whatever the command.
JOINT_SPEED_RAD_S = np.array([2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0])
Policy = Callable[[np.ndarray, Operator], np.ndarray]  # (state (14,), operator) -> right-arm joints (7,)


@dataclass
class TrialResult:
    policy: str
    operator: int
    trial: int
    success: bool
    time_s: float  # completion time (or the time limit)
    phase: str  # last phase reached
    box_error_m: float  # final horizontal distance box → B


def true_ik_policy() -> Policy:
    """The oracle: the generator's own map + IK of the operator's true hand pose (no lag, noise, model)."""
    from mimic.robots.baxter_model import baxter_kinematics, joint_names
    from mimic.sources.vive_trainer import WorkspaceMap, rest_q, true_ik

    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q = {"q": rest_q("right")}

    def policy(state: np.ndarray, op: Operator) -> np.ndarray:
        p, rv = op.truth()
        q["q"] = true_ik("right", WorkspaceMap(op.body, "right"), p, rv, q["q"])
        return q["q"][idx]

    return policy


def model_policy(model: Any) -> Policy:
    return lambda state, op: model.predict(state)


def _goal(op: Operator, seen: Seen, B: np.ndarray, grasp_box: np.ndarray) -> np.ndarray:
    """The grip-site goal of the phase; far from the target the operator aims higher (clears the box)."""
    up = np.array([0.0, 0.0, 1.0])
    clear = min(0.4 * float(np.linalg.norm((seen.box_m - seen.grip_m)[:2])), 0.15)
    return {
        "reach": seen.box_m + (PRE_GRASP_M + clear) * up,
        "descend": seen.box_m,
        "grasp": grasp_box,
        "lift": grasp_box + CARRY_M * up,
        "carry": B + CARRY_M * up,
        "lower": B + 0.005 * up,
        "release": B + 0.005 * up,
        "retreat": B + CARRY_M * up,
        "done": B + CARRY_M * up,
    }[op.phase]


def _advance(op: Operator, seen: Seen, err_m: float, rot_err: float, dt: float) -> str | None:
    """The operator's phase logic on what it sees; returns a gripper command ("close"/"open") or None."""
    op.phase_t += dt
    nxt, cmd = None, None
    holding = np.linalg.norm(seen.box_m - seen.grip_m) < 0.05
    if op.phase == "reach" and err_m < 0.025 and rot_err < 0.35:
        nxt = "descend"
    elif op.phase == "descend" and (err_m < 0.012 or (op.phase_t > 5.0 and err_m < 0.02)):
        nxt, cmd = "grasp", "close"
    elif op.phase == "grasp" and op.phase_t > 0.8:
        nxt = "lift"
    elif op.phase in ("lift", "carry", "lower") and not holding:
        nxt, cmd = "reach", "open"  # dropped it: go back for it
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
) -> TrialResult:
    """One randomised pick-and-place trial; logs joints/poses (10 Hz) and the camera to ``log`` if given."""
    from mimic.robots.render_env import setup_rendering

    setup_rendering()  # before robosuite/mujoco are imported (the scene's objects import them)
    from mimic.robots.baxter import BaxterAdapter
    from mimic.robots.baxter_model import neutral_q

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
        op = Operator(body, dt, rng)
        _, R0 = scene.grip_site(adapter)
        R_goal = Rotation.align_vectors([[0.0, 0.0, -1.0]], [R0[:, 2]])[0].as_matrix() @ R0
        grasp_box = layout.A_m.copy()
        t, success = 0.0, False
        for k in range(int(max_seconds * VIVE_HZ)):
            grip, R_grip = scene.grip_site(adapter)
            seen = op.see(Seen(grip, R_grip, scene.box_position(adapter)))
            goal = _goal(op, seen, layout.B_m, grasp_box)
            err = float(np.linalg.norm(goal - seen.grip_m))
            rot_err = float(np.linalg.norm(Rotation.from_matrix(R_goal @ seen.R_grip.T).as_rotvec()))
            phase_before = op.phase
            cmd = _advance(op, seen, err, rot_err, dt)
            if cmd is not None:
                adapter.set_gripper("right", 1.0 if cmd == "close" else -1.0)
            if op.phase == "grasp" and phase_before != "grasp":
                grasp_box = seen.box_m.copy()
            op.servo(_goal(op, seen, layout.B_m, grasp_box), R_goal, seen)
            q_want = np.clip(policy(op.vive_state(), op), lo[right], hi[right])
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
            name, operator_id, trial, success, t, op.phase, float(np.linalg.norm((box - layout.B_m)[:2]))
        )
    finally:
        adapter.close()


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


# -- Table IV and the plug-in interface of `mimic teleop pick-place` ---------------------------


def table4(results: list[TrialResult]) -> str:
    """Success rate and mean completion time (successful trials) per policy, thesis beside."""
    from mimic.eval.report import markdown_table

    thesis = {"linear": (60, 56), "svr-rbf": (70, 50), "mlp": (80, 41)}
    rows = []
    for name in dict.fromkeys(r.policy for r in results):
        rs = [r for r in results if r.policy == name]
        ok = [r.time_s for r in rs if r.success]
        th = thesis.get(name)
        rows.append(
            [
                name,
                f"{100.0 * len(ok) / len(rs):.0f} ({len(ok)}/{len(rs)})",
                f"{np.mean(ok):.1f}" if ok else "n/a",
                f"{th[0]}" if th else "",
                f"{th[1]}" if th else "",
            ]
        )
    return markdown_table(["Policy", "Success rate (%)", "Mean time (s)", "thesis (%)", "thesis (s)"], rows)


def operator_bodies(n: int, seed: int) -> list[Any]:
    """``n`` teleoperators drawn from the same population as the demonstrators (ids 100, 101, ...)."""
    from mimic.sources.vive_body import sample_body

    return [sample_body(100 + i, np.random.default_rng([seed, 100 + i])) for i in range(n)]


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--policy", type=Path, nargs="*", default=[], help="correspondence checkpoint folder(s)"
    )
    parser.add_argument(
        "--true-ik", action="store_true", help="also run the oracle (the generator's map + IK)"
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


def run(args: argparse.Namespace) -> int:
    from mimic.robots.render_env import setup_rendering

    setup_rendering()
    from tqdm import tqdm

    from mimic.errors import ConfigError
    from mimic.policies.correspondence.policy import CorrespondencePolicy
    from mimic.runlog import RunLog

    if not args.policy and not args.true_ik:
        raise ConfigError("give --policy DIR... and/or --true-ik")
    if args.operators < 1 or args.trials < 1 or args.max_seconds <= 0:
        raise ConfigError("--operators and --trials must be >= 1 and --max-seconds > 0")
    policies: list[tuple[str, Any]] = [("true-ik", None)] if args.true_ik else []
    for p in args.policy:
        loaded = CorrespondencePolicy.from_pretrained(p)  # mimic's or lerobot-train's layout
        if loaded.arm != "right":
            raise ConfigError(
                f"{p}: the pick-and-place task uses the right arm; this model is for the {loaded.arm} arm"
            )
        policies.append((loaded.model.name, loaded.model))
    bodies = operator_bodies(args.operators, args.seed)
    results: list[TrialResult] = []
    cfg = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if not k.startswith("_")}
    with RunLog(
        "teleop-pick-place", config=cfg | {"policy": [str(p) for p in args.policy]}, seed=args.seed
    ) as log:
        bar = tqdm(total=len(policies) * len(bodies) * args.trials, unit="trial", desc="pick-place")
        for name, model in policies:
            for o, body in enumerate(bodies):
                for t in range(args.trials):
                    pol = true_ik_policy() if model is None else model_policy(model)
                    log.text("teleop", f"trial: {name}, operator {o}, trial {t}")
                    r = run_trial(
                        pol,
                        body,
                        seed=1000 * args.seed + 10 * o + t,
                        max_seconds=args.max_seconds,
                        log=log,
                        camera_hz=args.camera_hz,
                        name=name,
                        operator_id=o,
                        trial=t,
                    )
                    results.append(r)
                    log.text("teleop", f"result: {asdict(r)}")
                    bar.update(1)
                    bar.set_postfix_str(f"{name}: {sum(x.success for x in results if x.policy == name)} ok")
        bar.close()
        table = table4(results)
        md = log.dir / "table4.md"
        md.write_text(table + "\n")
        (log.dir / "trials.json").write_text(json.dumps([asdict(r) for r in results], indent=2))
        log.add_output(md, "Table IV")
        rates = {n: float(np.mean([r.success for r in results if r.policy == n])) for n, _ in policies}
        log.summary(**{f"{n}_success": v for n, v in rates.items()})
    print(table)
    print(
        "teleop pick-place: "
        + ", ".join(f"{n} {100 * v:.0f}% success" for n, v in rates.items())
        + f"; run log {log.dir}"
    )
    return 0
