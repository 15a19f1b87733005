"""``vive-baxter``: simulated Vive demonstrator + Baxter trainer correspondence pairs (thesis ch. 2).

Thesis §2.4.2: a demonstrator wearing the HTC Vive moves one hand slowly in random directions while
a trainer moves the corresponding Baxter arm along; 21 Vive values and the arm's 7 joints are
recorded at 40 Hz, both arms separately, 11 demonstrators. Here the demonstrator is
:mod:`mimic.sources.vive_body` and the trainer :mod:`mimic.sources.vive_trainer` (every parameter
and its reason is documented there). One episode is one demonstrator's session with one arm:
episode ``i`` is demonstrator ``i // 2`` with the ``right`` (even ``i``) or ``left`` arm, and its
``task`` is the arm's name.

Recording is state-only and kinematic: the trainer moves the arm, so the joints come from Baxter's
kinematics (pinocchio IK on robosuite's MJCF), not from a physics rollout, and
``observation.eef`` is the forward kinematics of ``action`` (hand frame, Baxter base frame).

Features (every dimension named, poses ``x y z qx qy qz qw``, metres, unit quaternions w ≥ 0):

* ``observation.vive.headset|left|right`` (7 each): Vive poses in the room frame, as measured (noise
  and glitches included);
* ``observation.state`` (14): ``[left controller, right controller]`` with the headset translation
  subtracted from each position (orientations unchanged) — the model input of the thesis (§2.4.3);
* ``action`` (7): the arm's joint angles ``s0 s1 e0 e1 w0 w1 w2`` (rad);
* ``observation.eef`` (7): FK pose of ``action``;
* ``observation.calibration`` (5): the session's calibration measured from the Vive alone
  (:mod:`mimic.sources.vive_calibration`: shoulder centre relative to the headset, half shoulder
  width, reach, facing), the same on every frame of an episode — the input of ``--calibrated`` models;
* ``demonstrator`` (1, int64): the demonstrator id (also in the episode metadata with the body).

The population and the trainer are recipe tables (``[vive-baxter.population]``,
``[vive-baxter.trainer]``: :class:`~mimic.sources.vive_body.Population`,
:class:`~mimic.sources.vive_trainer.TrainerParams`); the episode metadata records the generator's
truth (mean reaction lag, the follower's group delay, the true body) for reporting estimators'
errors only — nothing that trains or runs a model reads it.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import from_dict, load_toml, require, to_dict
from mimic.data.kinds.vive_baxter import FPS, KIND, STATE_NAMES, check_quaternions, features
from mimic.data.spec import DatasetSpec
from mimic.errors import MimicError
from mimic.robots.baxter_model import baxter_kinematics, hand_frame, joint_names, neutral_q
from mimic.sources import vive_body as vb
from mimic.sources import vive_trainer as vt
from mimic.sources.vive_body import Population, sample_body
from mimic.sources.vive_calibration import (
    CALIBRATION_NAMES,
    measure_calibration,
    simulate_calibration,
    true_calibration,
)
from mimic.sources.vive_lag import session_lags
from mimic.sources.vive_trainer import TrainerParams

__all__ = [
    "FPS",
    "KIND",
    "STATE_NAMES",
    "ViveBaxterConfig",
    "ViveBaxterSource",
    "features",
    "fk_eef",
    "relative_state",
]
ARM_ORDER = ("right", "left")  # episode i uses ARM_ORDER[i % 2]
PAPER_SAMPLES = {"right": 44_941, "left": 36_155}  # thesis §2.4.2 totals over 11 demonstrators
SCALES = ("small", "paper")


@dataclass(frozen=True)
class ViveBaxterConfig:
    """Recipe of a ``vive-baxter`` dataset (``[vive-baxter]`` table of a TOML file)."""

    scale: str = "small"  # "small" (quick) or "paper" (the thesis's 11 demonstrators and sample counts)
    demonstrators: int = 5  # number of demonstrators (scale "small"; "paper" uses 11)
    session_s: float = 40.0  # seconds per arm per demonstrator (scale "small")
    body_seed: int = 0  # seed of the demonstrator population (bodies are shared by both arms)
    population: Population = field(default_factory=Population)  # bodies and the Vive (vive_body.py)
    trainer: TrainerParams = field(default_factory=TrainerParams)  # the trainer's lag, smoothing, error

    def __post_init__(self) -> None:
        require(self.scale in SCALES, f"scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        require(2 <= self.demonstrators <= 100, f"demonstrators must be in 2..100, got {self.demonstrators}")
        require(5.0 <= self.session_s <= 1800.0, f"session_s must be in [5, 1800] s, got {self.session_s}")

    @property
    def n_demonstrators(self) -> int:
        return 11 if self.scale == "paper" else self.demonstrators

    def session_frames(self) -> dict[str, np.ndarray]:
        """Frames per demonstrator for each arm; "paper" splits the thesis totals unevenly."""
        n = self.n_demonstrators
        if self.scale == "small":
            return {arm: np.full(n, round(self.session_s * FPS)) for arm in ARM_ORDER}
        rng = np.random.default_rng([self.body_seed, 7])
        out = {}
        for arm, total in PAPER_SAMPLES.items():
            share = rng.dirichlet(np.full(n, 20.0))  # sessions differ by roughly ±20 %
            counts = np.floor(share * total).astype(int)
            counts[: total - counts.sum()] += 1
            out[arm] = counts
        return out


def relative_state(left_w: np.ndarray, right_w: np.ndarray, headset_w: np.ndarray) -> np.ndarray:
    """``observation.state`` (…, 14) from room-frame poses (…, 7): headset translation subtracted."""
    left, right = np.array(left_w, dtype=float), np.array(right_w, dtype=float)
    left[..., :3] -= headset_w[..., :3]
    right[..., :3] -= headset_w[..., :3]
    return np.concatenate([left, right], axis=-1)


def fk_eef(arm: str, q_arm: np.ndarray) -> np.ndarray:
    """FK hand poses ``(n, 7)`` of arm joint rows ``(n, 7)`` (other arm at neutral; base frame)."""
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names(arm))
    q = neutral_q()
    out = np.empty((len(q_arm), 7))
    for i, qa in enumerate(np.asarray(q_arm, dtype=float)):
        q[idx] = qa
        p, quat = kin.fk(q, hand_frame(arm))
        out[i] = np.concatenate([p, quat if quat[3] >= 0 else -quat])
    return out


@dataclass
class Session:
    """Everything simulated for one episode (arrays over frames)."""

    arm: str
    body: Any  # OperatorBody
    vive: dict[str, np.ndarray]  # "headset"/"left"/"right" → (n, 7) measured room-frame poses
    q_arm: np.ndarray  # (n, 7)
    eef: np.ndarray  # (n, 7)
    lag_s: np.ndarray  # (n,)
    glitches: int
    calibration: np.ndarray  # (5,) measured from the calibration holds (CALIBRATION_NAMES)


def simulate_session(
    body: Any,
    arm: str,
    n: int,
    rng: np.random.Generator,
    population: Population | None = None,
    trainer: TrainerParams | None = None,
) -> Session:
    """One demonstrator × arm session of ``n`` frames at 40 Hz (calibration holds first)."""

    # the calibration draws from a spawned stream (no draw from `rng`): the session is unchanged by it
    cal_rng = rng.spawn(1)[0]
    calibration = measure_calibration(simulate_calibration(body, cal_rng, population, FPS))
    dt = 1.0 / FPS
    other = "left" if arm == "right" else "right"
    hand_p, hand_r = vb.controlling_hand_motion(body, arm, vt.human_start_b(body, arm), n, dt, rng)
    rest_p, rest_r = vb.resting_hand_motion(body, other, n, dt, rng)
    head_p, head_r = vb.headset_motion(body, hand_p, dt, rng)
    true_w = {
        arm: vb.body_to_world(body, hand_p, hand_r),
        other: vb.body_to_world(body, rest_p, rest_r),
        "headset": vb.body_to_world(body, head_p, head_r),
    }
    vive, glitches = {}, 0
    for key in ("headset", "left", "right"):
        vive[key], g = vb.vive_measure(true_w[key], dt, rng, population)
        glitches += g
    targets = vt.trainer_targets(vt.WorkspaceMap(body, arm), hand_p, hand_r, dt, rng, trainer)
    for key in ("headset", "left", "right"):  # a clear error, not a crash deep in scipy or pinocchio
        vive[key][:, 3:] = check_quaternions(vive[key][:, 3:], f"simulated Vive {key} pose")
    targets.target_quat_xyzw = check_quaternions(targets.target_quat_xyzw, "trainer hand target")
    q_arm = vt.solve_arm(arm, targets)
    eef = fk_eef(arm, q_arm.astype(np.float32))
    return Session(arm, body, vive, q_arm, eef, targets.lag_s, glitches, calibration)


class ViveBaxterSource:
    """A :class:`DemonstrationSource` of Vive ↔ Baxter correspondence sessions."""

    def __init__(self, config: ViveBaxterConfig) -> None:
        self.config = config
        self.frames = config.session_frames()
        self.default_episodes = 2 * config.n_demonstrators
        self._meta: dict[str, Any] = {}

    def spec(self) -> DatasetSpec:

        return DatasetSpec(
            KIND,
            FPS,
            features(),
            robot="baxter",
            meta={"config": to_dict(self.config), "recording": "kinematic"},
        )

    def body(self, demonstrator: int) -> Any:

        rng = np.random.default_rng([self.config.body_seed, demonstrator])
        return sample_body(demonstrator, rng, self.config.population)

    def episode(self, index: int, rng: np.random.Generator) -> Iterator[dict[str, Any]]:
        if not 0 <= index < self.default_episodes:
            raise MimicError(
                f"vive-baxter has {self.default_episodes} episodes ({self.config.n_demonstrators} demonstrators × "
                f"2 arms); episode {index} does not exist (use --episodes {self.default_episodes} or fewer)"
            )
        demo, arm = index // 2, ARM_ORDER[index % 2]
        body = self.body(demo)
        seed = int(rng.integers(2**31))
        cfg = self.config
        s = simulate_session(
            body, arm, int(self.frames[arm][demo]), np.random.default_rng(seed), cfg.population, cfg.trainer
        )
        state = relative_state(s.vive["left"], s.vive["right"], s.vive["headset"])
        self._meta = {
            "seed": seed,
            "demonstrator": demo,
            "arm": arm,
            "body": body.to_json(),
            "n_frames": len(state),
            "mean_lag_s": float(s.lag_s.mean()),
            # the generator's truth, for reporting estimators' errors only (never read by training)
            "smoothing_delay_s": cfg.trainer.smoothing_delay_s,
            "calibration": dict(zip(CALIBRATION_NAMES, s.calibration.tolist(), strict=True)),
            "true_calibration": dict(zip(CALIBRATION_NAMES, true_calibration(body).tolist(), strict=True)),
            "glitches": s.glitches,
        }
        f32 = np.float32
        calib = s.calibration.astype(f32)
        for i in range(len(state)):
            yield {
                "observation.vive.headset": s.vive["headset"][i].astype(f32),
                "observation.vive.left": s.vive["left"][i].astype(f32),
                "observation.vive.right": s.vive["right"][i].astype(f32),
                "observation.state": state[i].astype(f32),
                "action": s.q_arm[i].astype(f32),
                "observation.eef": s.eef[i].astype(f32),
                "observation.calibration": calib,
                "demonstrator": np.array([demo], dtype=np.int64),
                "task": arm,
            }

    def episode_meta(self) -> dict[str, Any]:
        return dict(self._meta)

    def close(self) -> None:
        pass


# -- plug-in interface of `mimic record vive-baxter` -------------------------------------------


def info_lines(root: str | Path) -> list[str]:
    """``mimic dataset info`` lines: the trainer lag estimated per session from the data alone."""

    rows = session_lags(root)
    lines = [
        "  trainer lag per session (estimated from the data alone; generator truth beside, for its error):"
    ]
    for r in rows:
        true_s, error_s = r["true_s"], r["error_s"]  # both None exactly where no truth was recorded
        truth = (
            f"generator {true_s:.3f} s (reaction + follower), error {1000 * float(error_s):+.0f} ms"
            if true_s is not None and error_s is not None
            else "no generator truth recorded"
        )
        lines.append(f"    episode {r['episode']:>3} ({r['arm']:<5}) {float(r['estimate_s']):.3f} s; {truth}")
    errs = [float(r["error_s"]) for r in rows if r["error_s"] is not None]
    if errs:
        lines.append(
            f"    estimate error over {len(errs)} sessions: mean {1000 * np.mean(errs):+.0f} ms, "
            f"RMS {1000 * np.sqrt(np.mean(np.square(errs))):.0f} ms"
        )
    return lines


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    """The kind's options; ``--episodes`` defaults to every session of the chosen scale (2 per demonstrator)."""
    parser.add_argument(
        "--scale",
        choices=SCALES,
        default=None,
        help="small (default: 5 demonstrators × 40 s per arm) or paper (11 demonstrators, "
        "44,941 right / 36,155 left samples)",
    )
    parser.add_argument(
        "--demonstrators", type=int, default=None, help="number of demonstrators (scale small)"
    )
    parser.add_argument(
        "--session-seconds", type=float, default=None, help="seconds per arm per demonstrator (scale small)"
    )
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--scale", choices=SCALES, default=None)
    pre.add_argument("--demonstrators", type=int, default=None)
    pre.add_argument("--config", type=Path, default=None)
    known, _ = pre.parse_known_args(list(argv))
    try:
        cfg = _config(known)
    except MimicError:
        return  # reported properly by make_source
    parser.set_defaults(episodes=2 * cfg.n_demonstrators)


def _config(args: argparse.Namespace) -> ViveBaxterConfig:

    cfg_path = getattr(args, "config", None)
    base = load_toml(ViveBaxterConfig, cfg_path, table=KIND) if cfg_path else ViveBaxterConfig()
    overrides: dict[str, Any] = {}
    for key, attr in (
        ("scale", "scale"),
        ("demonstrators", "demonstrators"),
        ("session_s", "session_seconds"),
    ):
        if getattr(args, attr, None) is not None:
            overrides[key] = getattr(args, attr)
    if getattr(args, "seed", None) is not None:
        overrides["body_seed"] = int(args.seed)
    return from_dict(
        ViveBaxterConfig, {**to_dict(base), **overrides}, source=str(cfg_path or "vive-baxter options")
    )


def make_source(args: argparse.Namespace) -> ViveBaxterSource:
    """The source for ``mimic record vive-baxter`` (recipe table ``[vive-baxter]``, options override it)."""
    return ViveBaxterSource(_config(args))
