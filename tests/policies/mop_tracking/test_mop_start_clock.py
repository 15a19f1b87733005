"""One start and one clock for every mop run (docs/mop.md, "One start, one clock").

Start: method 1's execution, PILQR's rollouts (10 Hz), the TCN's robot views and ``mimic eval mop``
all begin at the state after the same 2 s lead-in from home to the take's first pose. Clock: the
state ``t`` steps after the lead-in pairs with the human frame of the same instant, and the target
of a step is the pose wanted at its end. Checked on a take whose first pose is far from home
(the box's near-left corner region, 0.5 m from home's pad) with an oracle "embedding": the pad's
floor position, so that the TCN term is the squared distance to the human's path.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.policies.mop_tracking.pipeline import execute, waypoints_world
from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopSim
from mimic.policies.pilqr.rollout import MopPolicy, rollout
from mimic.policies.pilqr.train import step_end_frames
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_scene import HOME_MOP_JOINT_POS_M, HOME_Q_RAD
from mimic.robots.ur10e_start import LEAD_IN_S, lead_in, start_state

FPS, HZ, T = 30, 10.0, 12  # 1.2 s of PILQR control, 36 video frames (+3 for the last step's end)


def _far_take() -> tuple[np.ndarray, np.ndarray]:
    """A human path (box frame u, v, m) at 30 fps starting far from home, and method 1's IK of it."""
    t = np.arange(40) / FPS
    uv = np.stack([0.15 + 0.25 * t, 0.45 - 0.3 * np.sin(2.0 * t)], axis=1)
    return uv, solve_waypoints(waypoints_world(uv), HOME_Q_RAD).q_rad


class _OracleSim(MopSim):
    """MopSim whose "embedding" is the pad's floor position (m) in the first two of 32 entries."""

    def __init__(self, start_q: np.ndarray) -> None:
        self.robot = UR10eMopAdapter(control_freq_hz=HZ)
        self.start_q, self._start = start_q, start_state(start_q)
        self.timing, self.steps, self.image_size = {"physics": 0.0, "render": 0.0}, 0, 32

    def _state(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        w = np.zeros(LAYOUT.embed_dim)
        w[:2] = obs["mop_head_pos"][:2]
        return np.concatenate([obs["q_rad"], obs["qd_rad_s"], w, obs["mop_height_m"]])


@pytest.fixture(scope="module")
def far_take():
    return _far_take()


def test_every_run_starts_from_the_same_state_after_the_lead_in(far_take):
    uv, q = far_take
    world_xy = waypoints_world(uv)[0]
    assert np.linalg.norm(world_xy - HOME_MOP_JOINT_POS_M[:2]) > 0.45  # far from home
    s = start_state(q[0])
    a10, a30 = UR10eMopAdapter(control_freq_hz=10.0), UR10eMopAdapter(control_freq_hz=30.0)
    o10, o30 = lead_in(a10, q[0]), lead_in(a30, q[0])
    np.testing.assert_array_equal(a10.get_state(), s)  # bit-identical whatever the control rate
    np.testing.assert_array_equal(o10["mop_head_pos"], o30["mop_head_pos"])
    assert s[0] == pytest.approx(LEAD_IN_S)
    assert np.linalg.norm(o10["mop_head_pos"][:2] - world_xy) < 0.03  # the lead-in reached the take's start
    run = execute(q[:3], size=32)  # method 1 (and the TCN's robot views, which execute it)
    np.testing.assert_array_equal(run.mop_head_world_m[0], o10["mop_head_pos"])
    sim = _OracleSim(q[0])  # PILQR's rollouts
    x0 = sim.reset()
    np.testing.assert_array_equal(x0[LAYOUT.q], o10["q_rad"])
    for a in (a10, a30, sim.robot):
        a.close()


def _tcn_terms(q: np.ndarray, uv: np.ndarray, targets: np.ndarray, shifts: range) -> dict[int, float]:
    """The oracle TCN term of the open-loop controller ``k_t = q[targets[t]]`` against the human path
    shifted by ``shift`` control steps (the robot then runs that much earlier/later than the human)."""
    idx = np.round(np.arange(T) * FPS / HZ).astype(int)
    pol = LinearGaussianController(
        np.zeros((T, 6, LAYOUT.dim)), q[targets], np.tile(1e-4 * np.eye(6), (T, 1, 1))
    )
    human_xy = waypoints_world(uv)  # world floor position of the human's mop at every video frame
    cfg = PilqrConfig()
    cfg = dataclasses.replace(cfg, horizon=T, control_hz=HZ, cost=dataclasses.replace(cfg.cost, a1=0.0, a2=0.0,
                              action_weight=0.0, alpha=1.0, beta=0.0))  # fmt: skip
    terms = {}
    for shift in shifts:
        v = np.zeros((T, LAYOUT.embed_dim))
        v[:, :2] = human_xy[np.clip(idx + shift * 3, 0, len(uv) - 1)]
        policy = MopPolicy(pol, cfg, v, "oracle", 0, idx, {}, q[0])
        out = rollout(policy, sim=_OracleSim(q[0]), cameras=())
        terms[shift] = float(out["cost_terms"]["tcn"].sum())
    return terms


def test_the_imitations_tcn_term_is_lowest_at_zero_time_shift(far_take):
    """PILQR's cost pairs state x_t with human frame idx[t]; the imitation (method 1's targets for the
    end of each step, ``step_end_frames``) then has its lowest TCN term at zero shift. Commanding the
    target of the step's *start* instead (the pairing before one clock) puts the minimum one step early."""
    uv, q = far_take
    idx = np.round(np.arange(T) * FPS / HZ).astype(int)
    terms = _tcn_terms(q, uv, step_end_frames(idx), range(-2, 3))
    assert min(terms, key=lambda k: terms[k]) == 0, terms
    assert terms[0] < 0.5 * terms[1] and terms[0] < 0.5 * terms[-2], terms
    late = _tcn_terms(q, uv, idx, range(-1, 1))
    assert late[-1] < late[0], late
