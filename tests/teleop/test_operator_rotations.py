"""The operator's plain-numpy rotation algebra agrees with scipy's ``Rotation`` to rounding."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mimic.sources.vive_body import neutral_controller_rotation
from mimic.teleop import operator as opmod
from mimic.teleop.operator import HandRange, Operator, Seen, rotation_log
from mimic.teleop.pick_place import operator_bodies

TOL = 1e-9


def _random_rotations(rng: np.random.Generator, n: int) -> Rotation:
    return Rotation.random(n, random_state=rng)


def test_rotation_log_matches_scipy_on_random_near_identity_and_near_half_turn_matrices():
    rng = np.random.default_rng(0)
    mats = list(_random_rotations(rng, 300).as_matrix())
    mats += list(Rotation.from_rotvec(rng.normal(size=(100, 3)) * 1e-5).as_matrix())  # Taylor branch
    axes = rng.normal(size=(100, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    mats += list(Rotation.from_rotvec(axes * (np.pi - 1e-7)).as_matrix())  # near the half turn
    mats += [M + rng.normal(0.0, 1e-7, (3, 3)) for M in mats[:100]]  # not orthogonal: scipy's SVD path
    mats += [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    for M in mats:
        np.testing.assert_allclose(rotation_log(M), Rotation.from_matrix(M).as_rotvec(), atol=TOL, rtol=0)


def test_rotation_log_rejects_a_reflection_like_scipy():
    with pytest.raises(ValueError, match="determinant"):
        rotation_log(-np.eye(3))
    with pytest.raises(ValueError):
        Rotation.from_matrix(-np.eye(3))


def test_quaternion_products_exp_log_and_rotation_match_scipy_on_random_inputs():
    rng = np.random.default_rng(1)
    P, Q = _random_rotations(rng, 500), _random_rotations(rng, 500)
    angles = 10.0 ** rng.uniform(-8.0, np.log10(np.pi), 500)  # both sides of the 1e-3 Taylor switch
    axes = rng.normal(size=(500, 3))
    V = axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]
    for p, q, v in zip(P.as_quat(), Q.as_quat(), V, strict=True):
        np.testing.assert_allclose(
            opmod._qcompose(p, q), (Rotation.from_quat(p) * Rotation.from_quat(q)).as_quat(), atol=TOL, rtol=0
        )
        np.testing.assert_allclose(opmod._qexp(v), Rotation.from_rotvec(v).as_quat(), atol=TOL, rtol=0)
        np.testing.assert_allclose(opmod._qlog(q), Rotation.from_quat(q).as_rotvec(), atol=TOL, rtol=0)
        np.testing.assert_allclose(opmod._qlog(-q), Rotation.from_quat(-q).as_rotvec(), atol=TOL, rtol=0)
        np.testing.assert_allclose(opmod._qrot(q, v), Rotation.from_quat(q).apply(v), atol=TOL, rtol=0)
        np.testing.assert_allclose(opmod._qconj(q), Rotation.from_quat(q).inv().as_quat(), atol=TOL, rtol=0)


def _scipy_servo_reference(op: Operator, R_hand: Rotation, goal: np.ndarray, R_goal: np.ndarray, seen: Seen):
    """The servo's rotation step and wrist clip written with scipy (as the operator computed them before)."""
    w = opmod.K_R * Rotation.from_matrix(R_goal @ seen.R_grip.T).as_rotvec()
    wn = np.linalg.norm(w)
    if wn > opmod.W_MAX_RAD_S:
        w *= opmod.W_MAX_RAD_S / wn
    R = Rotation.from_rotvec(w * op.dt_s) * R_hand
    if op.hand_range is None:
        return R
    neutral = neutral_controller_rotation("right")
    rv = (neutral.inv() * R).as_rotvec()
    a = float(np.linalg.norm(rv))
    if a <= op.hand_range.wrist_max_rad:
        return R
    return neutral * Rotation.from_rotvec(rv * op.hand_range.wrist_max_rad / a)


@pytest.mark.parametrize("hand_range", [None, HandRange(np.full(3, -2.0), np.full(3, 2.0), 0.5)])
def test_operator_servo_rotation_follows_the_scipy_reference_step_by_step(hand_range):
    rng = np.random.default_rng(2)
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0), hand_range=hand_range)
    R_goal = Rotation.from_rotvec([0.3, -2.9, 0.4]).as_matrix()  # far: the speed limit and the wrist clip act
    clipped = 0
    for _ in range(400):
        seen = Seen(np.zeros(3), Rotation.from_rotvec(rng.normal(0.0, 0.2, 3)).as_matrix(), np.zeros(3))
        want = _scipy_servo_reference(op, op.R_hand, np.zeros(3), R_goal, seen)
        op.servo(np.zeros(3), R_goal, seen)
        np.testing.assert_allclose(op.q_hand, want.as_quat(), atol=TOL, rtol=0)
        np.testing.assert_allclose(op.truth()[1], want.as_rotvec(), atol=TOL, rtol=0)
        if hand_range is not None:
            turned = (neutral_controller_rotation("right").inv() * op.R_hand).magnitude()
            clipped += bool(abs(turned - 0.5) < 1e-6)
    if hand_range is not None:
        assert clipped > 50  # the wrist limit was exercised
