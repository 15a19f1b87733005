"""PILQR never keeps a worse controller, and the controller it returns stays within its KL bound."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from mimic.policies.pilqr.algorithm import Pilqr
from mimic.policies.pilqr.config import AlgorithmConfig
from mimic.policies.pilqr.cost import StateActionQuadratic
from mimic.policies.pilqr.linear import random_lq_problem
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.safeguard import KL_TOLERANCE, improvement_multiplier, kl_to, mix, project

T = 15


@pytest.mark.parametrize(
    ("predicted", "actual", "factor"),
    [
        (1.0, 0.5, 1.0),
        (1.0, 1.0, 5.0),
        (1.0, -1.0, 0.25),
        (1.0, -100.0, 0.1),
        (0.0, -1.0, 0.5),
        (0.0, 1.0, 1.0),
    ],
)
def test_gps_step_factor_from_predicted_and_measured_improvement(predicted, actual, factor):
    """``pred / (2 max(1e-4, pred − actual))`` in [0.1, 5]; a cost that rose always shrinks the step."""
    assert improvement_multiplier(predicted, actual) == pytest.approx(factor)


def _pilqr(seed: int = 0, **kw) -> tuple[Pilqr, object, np.random.Generator]:
    sys, Q, R = random_lq_problem(seed)
    cfg = AlgorithmConfig(**kw)
    pol = LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), cfg.init_variance)
    return Pilqr(cfg, StateActionQuadratic(Q, R), pol), sys, np.random.default_rng(1000 + seed)


def test_the_returned_controller_is_within_the_kl_bound_under_the_fitted_model():
    """After PI² the controller is projected back onto the segment towards LQR-FLM's; its KL against
    the sampling controller under the fitted dynamics is then at most 1.02 ε_t at every step."""
    pilqr, sys, rng = _pilqr()
    unbounded = 0
    for _ in range(6):
        st = pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))
        if st.rejected:
            continue
        step = pilqr.last_step
        kl = kl_to(step.new, step.old, step.dynamics)
        lqr_ratio = float(np.max(kl_to(step.lqr, step.old, step.dynamics) / step.epsilon))
        assert np.max(kl / step.epsilon) <= max(KL_TOLERANCE, lqr_ratio) + 1e-9
        assert st.kl_returned == pytest.approx(kl.sum())
        unbounded += st.pi2_share < 1.0
    assert unbounded >= 1  # the bound was needed at least once (PI² alone overshoots it)


def test_projection_keeps_a_pi2_step_that_is_within_the_bound_and_mixes_otherwise():
    pilqr, sys, rng = _pilqr(bound_pi2=False)
    pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))
    step = pilqr.last_step
    same = project(step.lqr, step.lqr, step.old, step.dynamics, step.epsilon, True)
    assert same.lam == 1.0 and same.controller is step.lqr
    proj = project(step.lqr, step.new, step.old, step.dynamics, step.epsilon, True)
    assert proj.lam < 1.0  # the unbounded PI² step overshoots: shortened from LQR-FLM's controller
    np.testing.assert_allclose(proj.controller.k, mix(step.lqr, step.new, proj.lam).k)


@dataclasses.dataclass
class _Inflated:
    """The LQ cost, plus ``extra`` per step on the batches whose numbers are in ``inflate`` (0-based)."""

    base: StateActionQuadratic
    inflate: set[int]
    extra: float = 100.0
    calls: int = 0

    def __call__(self, X: np.ndarray, U: np.ndarray):
        d = self.base(X, U)
        batch, self.calls = self.calls, self.calls + 1
        return dataclasses.replace(d, l=d.l + self.extra) if batch in self.inflate else d


def test_a_step_that_raises_the_cost_is_undone_and_shrinks_the_step():
    pilqr, sys, rng = _pilqr(step_rule="constant")
    pilqr.cost = _Inflated(pilqr.cost, inflate={2})  # type: ignore[assignment]
    s1 = pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))  # batch 0: the start's samples
    s2 = pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))  # batch 1: the first update's
    assert not s1.rejected and not s2.rejected and s2.actual_improvement > 0
    best, mult = pilqr.controller, pilqr.step_mult.copy()
    best_before = pilqr.best_controller
    s3 = pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))  # batch 2: inflated, worse
    assert s3.rejected and s3.actual_improvement < 0 and np.isfinite(s3.predicted_improvement)
    assert pilqr.controller is best_before and pilqr.best_controller is best_before
    assert best is not best_before
    np.testing.assert_array_less(pilqr.step_mult, mult)  # shrunk by GPS's factor
    s4 = pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))  # samples of the best again: update
    assert not s4.rejected and pilqr.controller is not best_before


def test_without_keep_best_the_worse_controller_is_kept_and_the_step_unchanged():
    pilqr, sys, rng = _pilqr(step_rule="constant", keep_best=False)
    pilqr.cost = _Inflated(pilqr.cost, inflate={2})  # type: ignore[assignment]
    for _ in range(2):
        pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))
    mult, current = pilqr.step_mult.copy(), pilqr.controller
    s3 = pilqr.iteration(sys.rollouts(current, 10, rng))
    assert not s3.rejected and pilqr.controller is not current and pilqr.best_controller is not current
    np.testing.assert_array_equal(pilqr.step_mult, mult)  # the published algorithm


def test_the_best_controller_is_never_worse_than_the_start_on_a_noisy_run():
    """Best-so-far by the measured mean cost: never above the start's first measurement."""
    pilqr, sys, rng = _pilqr(seed=3)
    first = None
    for _ in range(12):
        st = pilqr.iteration(sys.rollouts(pilqr.controller, 10, rng))
        first = st.cost_mean if first is None else first
    assert pilqr.best_cost <= first


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [("a1", -1.0, "cost.a1 must be >= 0 (a weight), got -1.0"), ("alpha", float("nan"), "[cost]: key 'alpha' must be a finite number, got nan"),
     ("beta", float("inf"), "[cost]: key 'beta' must be a finite number, got inf"), ("gamma", 0.0, "cost.gamma must be > 0, got 0.0"),
     ("action_weight", -0.5, "cost.action_weight must be >= 0 (a weight), got -0.5")],
)  # fmt: skip
def test_negative_or_non_finite_cost_weights_are_named(key, value, expected):
    from mimic.config import from_dict
    from mimic.errors import ConfigError
    from mimic.policies.pilqr.config import PilqrConfig

    with pytest.raises(ConfigError, match=re.escape(expected)):
        from_dict(PilqrConfig, {"cost": {key: value}}, source="pilqr.toml")


def test_a_nan_weight_in_a_toml_fails_the_cli_naming_file_key_and_value(tmp_path, capsys):
    from mimic.cli import main

    toml = tmp_path / "bad.toml"
    toml.write_text("[cost]\na2 = nan\n")
    argv = ["train", "pilqr", "--dataset", str(tmp_path), "--tcn", str(tmp_path), "--motion", "scrub",
            "--out", str(tmp_path / "o"), "--config", str(toml)]  # fmt: skip
    assert main(argv) != 0
    err = capsys.readouterr().err
    assert str(toml) in err and "[cost]: key 'a2' must be a finite number, got nan" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()
