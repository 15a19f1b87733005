"""The simulated VR operator inside ``mimic/BaxterPickPlace-v0``: a driver, and a teleoperation env.

:class:`OperatorDriver` is one trial's operator of ``mimic teleop pick-place`` (:class:`Operator`:
200 ms visual delay, visual servo, task phases, the VR trigger) sitting in a
:class:`~mimic.envs.pick_place.PickPlaceEnv`: each :meth:`~OperatorDriver.update` lets it see the
scene, pick its phase and gripper command, and move its hands; it returns what the Vive reports
(``observation.state`` of a correspondence model, (14,)). ``mimic record pick-place`` puts the
true-IK oracle after it; :class:`TeleopPickPlaceEnv` puts the *policy* after it.

``mimic/BaxterPickPlaceTeleop-v0`` (LeRobot: ``--env.type=mimic_pick_place --env.operator=true``)
is the task as a correspondence model meets it in ``mimic teleop pick-place``: the observation is
the operator's Vive state (``agent_pos`` (14,): both controllers relative to the headset), the
action the right arm's 7 joint targets (rad) that the model maps it to; the operator works the
gripper. Joint targets move at most at Baxter's joint speed limits, as in ``mimic teleop
pick-place``; success is the env's (the box at rest within 4 cm of B, released).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from scipy.spatial.transform import Rotation

from mimic.envs import PICK_PLACE_TELEOP_ID
from mimic.envs.pick_place import PickPlaceEnv
from mimic.errors import ConfigError
from mimic.robots import baxter_pick_place as scene
from mimic.sources.vive_body import OperatorBody
from mimic.teleop import pick_place as teleop
from mimic.teleop.operator import Operator, Seen

TELEOP_ID = PICK_PLACE_TELEOP_ID
N_VIVE, N_JOINTS = 14, 7
BODY_SEED = 0  # operator bodies of the teleop env: operator_bodies(n, BODY_SEED), episode seed picks one


class OperatorDriver:
    """One trial's simulated operator in ``env`` (reset it first): :meth:`update` → Vive state (14,)."""

    def __init__(self, env: PickPlaceEnv, body: OperatorBody, seed: int) -> None:
        self.env, self.dt = env, 1.0 / env.fps
        self.op = Operator(body, self.dt, np.random.default_rng([seed, 1]))
        _, R0 = scene.grip_site(env.adapter)
        self.R_goal = Rotation.align_vectors([[0.0, 0.0, -1.0]], [R0[:, 2]])[0].as_matrix() @ R0
        self.grasp_box, self.gripper = env.layout.A_m.copy(), -1.0

    def update(self) -> np.ndarray:
        """See the scene (delayed), advance the phase (maybe pull/release the trigger), move the hands."""
        env, op = self.env, self.op
        grip, R_grip = scene.grip_site(env.adapter)
        seen = op.see(Seen(grip, R_grip, scene.box_position(env.adapter)))
        goal = teleop._goal(op, seen, env.layout.B_m, self.grasp_box)
        err = float(np.linalg.norm(goal - seen.grip_m))
        rot_err = float(np.linalg.norm(Rotation.from_matrix(self.R_goal @ seen.R_grip.T).as_rotvec()))
        before = op.phase
        cmd = teleop._advance(op, seen, err, rot_err, self.dt)
        if cmd is not None:
            self.gripper = 1.0 if cmd == "close" else -1.0
        if op.phase == "grasp" and before != "grasp":
            self.grasp_box = seen.box_m.copy()
        op.servo(teleop._goal(op, seen, env.layout.B_m, self.grasp_box), self.R_goal, seen)
        return op.vive_state()


def rate_limited(q_cmd: np.ndarray, q_want: np.ndarray, dt: float) -> np.ndarray:
    """``q_cmd`` moved toward ``q_want`` at most at Baxter's joint speed limits for ``dt`` s."""
    step = teleop.JOINT_SPEED_RAD_S * dt
    return q_cmd + np.clip(q_want - q_cmd, -step, step)


class TeleopPickPlaceEnv(gym.Env[dict[str, Any], np.ndarray]):
    """Pick-and-place through a correspondence model, with the simulated operator in the loop."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012
    action_space: gym.spaces.Box

    def __init__(
        self,
        fps: int = 20,
        cameras: tuple[str, ...] = (),
        image_size: int = 96,
        operators: int = 4,
        render_mode: str | None = "rgb_array",
    ) -> None:
        if operators < 1:
            raise ConfigError(f"{TELEOP_ID}: operators must be >= 1, got {operators}")
        self.inner = PickPlaceEnv(fps=fps, cameras=cameras, image_size=image_size, render_mode=render_mode)
        self.render_mode, self.metadata = render_mode, {**self.metadata, "render_fps": int(fps)}
        self.bodies = teleop.operator_bodies(operators, BODY_SEED)
        lo, hi = self.inner.action_space.low[:N_JOINTS], self.inner.action_space.high[:N_JOINTS]
        self.action_space = gym.spaces.Box(lo, hi)
        spaces = dict(self.inner.observation_space.spaces)
        spaces["agent_pos"] = gym.spaces.Box(-np.inf, np.inf, (N_VIVE,), np.float32)
        spaces["observation.state"] = spaces["agent_pos"]
        self.observation_space = gym.spaces.Dict(spaces)
        self.task = self.task_description = self.inner.task
        self._driver: OperatorDriver | None = None
        self._q_cmd = np.zeros(N_JOINTS)

    def _observe(self, obs: dict[str, Any], vive: np.ndarray) -> dict[str, Any]:
        state = np.asarray(vive, np.float32)
        return {**obs, "agent_pos": state, "observation.state": state}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        obs, info = self.inner.reset(seed=seed)
        self._driver = OperatorDriver(self.inner, self.bodies[seed % len(self.bodies)], seed)
        self._q_cmd = self.inner.adapter.joint_positions()[self.inner.right_index]
        return self._observe(obs, self._driver.update()), info

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._driver is None:
            raise ConfigError(f"{TELEOP_ID}: call reset() before step()")
        given = np.asarray(action, dtype=float).reshape(-1)
        if given.shape != (N_JOINTS,) or not np.all(np.isfinite(given)):
            raise ConfigError(
                f"{TELEOP_ID} action must be {N_JOINTS} finite right-arm joint targets (rad), got {given}"
            )
        lo, hi = self.action_space.low.astype(float), self.action_space.high.astype(float)
        self._q_cmd = rate_limited(self._q_cmd, np.clip(given, lo, hi), self._driver.dt)
        obs, reward, done, trunc, info = self.inner.step(np.append(self._q_cmd, self._driver.gripper))
        return self._observe(obs, self._driver.update()), reward, done, trunc, info

    def render(self) -> np.ndarray:
        return self.inner.render()

    def close(self) -> None:
        self.inner.close()


def oracle_trial(env: PickPlaceEnv, body: OperatorBody, seed: int, max_steps: int) -> tuple[bool, int]:
    """The oracle operator (true IK, no model error) on layout ``seed``: (success, steps taken)."""
    env.reset(seed=seed)
    driver, oracle = OperatorDriver(env, body, seed), teleop.true_ik_policy()
    q_cmd = env.adapter.joint_positions()[env.right_index]
    lo, hi = env.action_space.low[:N_JOINTS].astype(float), env.action_space.high[:N_JOINTS].astype(float)
    for k in range(max_steps):
        vive = driver.update()
        q_cmd = rate_limited(q_cmd, np.clip(oracle(vive, driver.op), lo, hi), driver.dt)
        _, _, done, _, _ = env.step(np.append(q_cmd, driver.gripper))
        if done:
            return True, k + 1
    return False, max_steps


def main(argv: list[str] | None = None) -> int:
    """``python -m mimic.teleop.pick_place_env``: the oracle operator on the benchmark's fixed seeds."""
    import argparse

    from tqdm import tqdm

    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--seed", type=int, default=100_000, help="first layout seed (lerobot-eval --seed)")
    p.add_argument("--episodes", type=int, default=50, help="episodes: seeds seed .. seed+episodes-1")
    p.add_argument("--episode-length", type=int, default=300, help="steps before an episode fails (20 Hz)")
    p.add_argument("--operators", type=int, default=4, help="operator bodies, picked by seed % operators")
    a = p.parse_args(argv)
    env, bodies = PickPlaceEnv(cameras=()), teleop.operator_bodies(a.operators, BODY_SEED)
    wins = 0
    for s in tqdm(range(a.seed, a.seed + a.episodes), unit="episode", desc="oracle"):
        ok, _ = oracle_trial(env, bodies[s % len(bodies)], s, a.episode_length)
        wins += ok
    env.close()
    print(f"oracle pick-place: {wins}/{a.episodes} successes on seeds {a.seed}..{a.seed + a.episodes - 1}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
