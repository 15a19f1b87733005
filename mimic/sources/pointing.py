"""`mimic record pointing`: simulated Kinect goal-pointing teleoperation of Baxter (thesis §3.4.1).

The stand-in for the dataset of Schultz et al. (ICRA 2017): operators in front of a Kinect
teleoperate Baxter's right arm through a linear-regression correspondence from a neutral posture
to one of 10 balls. Episodes ``0 … n_train−1`` use the *training* layout (assistance off);
the rest use the *test* layout (balls re-hung) with every operator × goal × assistance mode ×
repeat, in a random order per operator. ``scale = "full"``: 18 operators × 10 goals × 3 modes × 2
repeats = 1,080 test trajectories (+ 180 training); ``"small"`` (default): 4 operators, 1 repeat.
See :mod:`mimic.sources.pointing_human`, :mod:`mimic.sources.pointing_robot` and
:mod:`mimic.sources.pointing_sim` for what is modelled and why.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np

from mimic.config import from_dict, load_toml, require, to_dict
from mimic.data.kinds.pointing import EEF_NAMES, GOAL_NAMES, LAYOUTS, MODES, N_GOALS, SKELETON_NAMES
from mimic.data.spec import DatasetSpec, scalar, vector
from mimic.errors import MimicError
from mimic.robots.baxter_model import ARM_JOINTS
from mimic.sources.pointing_human import MotorConfig, sample_operator
from mimic.sources.pointing_robot import fit_correspondence, ik_hand, sample_layout
from mimic.sources.pointing_sim import AssistConfig, simulate_episode

KIND = "pointing"
SCALES = ("small", "full")
JOINT_NAMES = [f"right_{j}" for j in ARM_JOINTS]


@dataclass(frozen=True)
class PointingConfig:
    """Recipe of a pointing dataset (``datasets/pointing.toml``, table ``[pointing]``)."""

    scale: Literal["small", "full"] = "small"  # small: 4 operators, 1 repeat; full: 18 operators, 2 repeats
    operators: int | None = None  # override the number of operators
    repeats: int | None = None  # override the repeats per goal × mode on the test layout
    train_repeats: int = 1  # reaches per operator × goal on the training layout (no assistance)
    goals_used: int = N_GOALS  # reach only balls 0..goals_used−1 (all 10 stay hung and predictable)
    fps: int = 30  # Kinect frame rate (Hz)
    layout_seed: int = 0  # seeds the ball layouts, the operators and the calibration
    reach_tol_m: float = 0.06  # the reach is confirmed within this distance of the ball
    max_s: float = 8.0  # time limit of a reach (s)
    smoothing: float = 0.25  # exponential skeleton smoothing weight of the teleop software
    assist: AssistConfig = field(default_factory=AssistConfig)  # assistance blending
    motor: MotorConfig = field(default_factory=MotorConfig)  # what the stand-in people do (literature)

    def __post_init__(self) -> None:
        require(self.scale in SCALES, f"scale must be one of {SCALES}, got {self.scale!r}")
        require(
            self.operators is None or 1 <= self.operators <= 100,
            f"operators must be 1..100, got {self.operators}",
        )
        require(self.repeats is None or self.repeats >= 1, f"repeats must be >= 1, got {self.repeats}")
        require(self.train_repeats >= 0, f"train_repeats must be >= 0, got {self.train_repeats}")
        require(1 <= self.goals_used <= N_GOALS, f"goals_used must be 1..{N_GOALS}, got {self.goals_used}")
        require(5 <= self.fps <= 120, f"fps must be 5..120, got {self.fps}")
        require(0.01 <= self.reach_tol_m <= 0.2, f"reach_tol_m must be 0.01..0.2, got {self.reach_tol_m}")
        require(0 < self.smoothing <= 1, f"smoothing must be in (0, 1], got {self.smoothing}")

    @property
    def n_operators(self) -> int:
        return self.operators or (18 if self.scale == "full" else 4)

    @property
    def n_repeats(self) -> int:
        return self.repeats or (2 if self.scale == "full" else 1)


def features() -> dict[str, dict[str, Any]]:
    return {
        "observation.skeleton": vector(SKELETON_NAMES),
        "observation.eef_pos": vector(EEF_NAMES),
        "observation.state": vector(JOINT_NAMES),
        "action": vector(JOINT_NAMES),
        "goal_index": scalar("goal_index"),
        "goal_positions": vector(GOAL_NAMES),
        "operator_id": scalar("operator_id"),
        "assist_mode": scalar("assist_mode"),
        "assist_alpha": scalar("assist_alpha", dtype="float32"),
        "layout": scalar("layout"),
    }


class PointingSource:
    """A :class:`DemonstrationSource` of simulated pointing reaches."""

    def __init__(self, config: PointingConfig) -> None:
        self.config = config
        c = config
        self.n_train = c.n_operators * c.goals_used * c.train_repeats
        self.n_test_per_op = c.goals_used * len(MODES) * c.n_repeats
        self.default_episodes = self.n_train + c.n_operators * self.n_test_per_op
        self._meta: dict[str, Any] = {}

    @cached_property
    def layouts(self) -> dict[str, np.ndarray]:
        return {
            name: sample_layout(np.random.default_rng([self.config.layout_seed, i]))
            for i, name in enumerate(LAYOUTS)
        }

    @cached_property
    def goal_joints(self) -> dict[str, np.ndarray]:
        return {name: np.array([ik_hand(g)[0] for g in goals]) for name, goals in self.layouts.items()}

    @cached_property
    def correspondence(self) -> Any:
        rng = np.random.default_rng([self.config.layout_seed, 99])
        return fit_correspondence(sample_operator(-1, rng, self.config.motor), rng)

    def operator(self, i: int) -> Any:
        return sample_operator(
            i, np.random.default_rng([self.config.layout_seed, 100 + i]), self.config.motor
        )

    def describe(self, index: int) -> dict[str, Any]:
        """``layout, operator, goal, mode, repeat`` of episode ``index``."""
        if not 0 <= index < self.default_episodes:
            raise MimicError(
                f"pointing has {self.default_episodes} episodes ({self.n_train} training-layout + "
                f"{self.default_episodes - self.n_train} test-layout); episode {index} does not exist"
            )
        if index < self.n_train:
            op, rem = divmod(index, N_GOALS * self.config.train_repeats)
            return {
                "layout": "train",
                "operator": op,
                "goal": rem % N_GOALS,
                "mode": "none",
                "repeat": rem // N_GOALS,
            }
        op, rem = divmod(index - self.n_train, self.n_test_per_op)
        order = np.random.default_rng([self.config.layout_seed, 200 + op]).permutation(self.n_test_per_op)
        goal, k = divmod(int(order[rem]), len(MODES) * self.config.n_repeats)
        mode, repeat = divmod(k, self.config.n_repeats)
        return {"layout": "test", "operator": op, "goal": goal, "mode": MODES[mode], "repeat": repeat}

    def spec(self) -> DatasetSpec:

        meta = {
            "config": to_dict(self.config),
            "layouts": {k: v.tolist() for k, v in self.layouts.items()},
            "modes": list(MODES),
            "n_train": self.n_train,
            "correspondence_rmse_rad": self.correspondence.rmse_rad,
        }
        return DatasetSpec(KIND, self.config.fps, features(), robot="baxter", meta=meta)

    def episode(self, index: int, rng: np.random.Generator) -> Iterator[dict[str, Any]]:
        d = self.describe(index)
        goals = self.layouts[d["layout"]]
        seed = int(rng.integers(2**31))
        c = self.config
        ep = simulate_episode(
            self.operator(d["operator"]), self.correspondence, goals, d["goal"], self.goal_joints[d["layout"]],
            d["mode"], np.random.default_rng(seed), fps=c.fps, reach_tol_m=c.reach_tol_m, max_s=c.max_s,
            assist=c.assist, smoothing=c.smoothing,
        )  # fmt: skip
        self._meta = {
            **d,
            "seed": seed,
            "n_frames": len(ep.eef_pos),
            "reached": ep.reached,
            "corrections": ep.corrections,
        }
        f32, i64 = np.float32, np.int64
        const = {
            "goal_index": np.array([d["goal"]], i64),
            "goal_positions": goals.reshape(-1).astype(f32),
            "operator_id": np.array([d["operator"]], i64),
            "assist_mode": np.array([MODES.index(d["mode"])], i64),
            "layout": np.array([LAYOUTS.index(d["layout"])], i64),
        }
        for t in range(len(ep.eef_pos)):
            yield {
                "observation.skeleton": ep.skeleton[t].reshape(-1).astype(f32),
                "observation.eef_pos": ep.eef_pos[t].astype(f32),
                "observation.state": ep.q[t].astype(f32),
                "action": ep.q_cmd[t].astype(f32),
                "assist_alpha": np.array([ep.alpha[t]], f32),
                **const,
                "task": f"reach ball {d['goal']}",
            }

    def episode_meta(self) -> dict[str, Any]:
        return dict(self._meta)

    def close(self) -> None:
        pass


# -- plug-in interface of `mimic record pointing` ----------------------------------------------


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--scale", choices=SCALES, default=None,
                        help="small (default: 4 operators, 1 repeat: 40 + 120 episodes) or full "
                        "(18 operators × 10 goals × 3 modes × 2 repeats = 1,080 test + 180 training)")  # fmt: skip
    parser.add_argument("--operators", type=int, default=None, help="number of operators (overrides --scale)")
    parser.add_argument(
        "--repeats", type=int, default=None, help="test repeats per goal × mode (overrides --scale)"
    )
    parser.add_argument(
        "--goals-used", type=int, default=None, help="reach only the first N balls (quick runs)"
    )


def make_source(args: argparse.Namespace) -> PointingSource:

    cfg_path = getattr(args, "config", None)
    base = load_toml(PointingConfig, cfg_path, table=KIND) if cfg_path else PointingConfig()
    overrides = {
        k: getattr(args, k)
        for k in ("scale", "operators", "repeats", "goals_used")
        if getattr(args, k, None) is not None
    }
    if getattr(args, "seed", None) is not None:
        overrides["layout_seed"] = int(args.seed)
    return PointingSource(
        from_dict(PointingConfig, {**to_dict(base), **overrides}, source="pointing options")
    )
