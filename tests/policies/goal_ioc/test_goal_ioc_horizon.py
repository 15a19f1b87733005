"""The online protocol: length hypotheses, their mixture, its analytic gradient, and bad goal data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimic.errors import DatasetError
from mimic.policies.goal_ioc import lqr, objective, params
from mimic.policies.goal_ioc.data import MIN_STATES, to_trajectories
from mimic.policies.goal_ioc.horizon import HorizonPrior, WhitenedSteps, hypothesis_loglik, marginal_loglik
from mimic.policies.goal_ioc.model import GoalIOCModel

DT = 1 / 30


def _data(n: int = 6, seed: int = 5) -> objective.TrajectorySet:
    rng = np.random.default_rng(seed)
    pol = lqr.solve_goal_lqr(*params.initial_params(DT, action_std=0.03, goal_std=0.03).matrices(), DT, 30)
    goals = rng.uniform(-0.3, 0.3, (4, 3))
    s0 = np.zeros(10)
    s0[lqr.ONE] = 1.0
    states = [lqr.sample_trajectory(pol, s0, goals[i % 4], 22 + i % 8, DT, rng) for i in range(n)]
    return objective.TrajectorySet(states, [goals] * n, np.arange(n) % 4)


def test_a_hypothesis_at_the_true_length_is_the_telescoped_likelihood() -> None:
    data = _data()
    cp = params.initial_params(DT)
    pol = lqr.solve_goal_lqr(*cp.matrices(), DT, 40)
    steps = WhitenedSteps.of(pol)
    for s, g in zip(data.states, data.goals, strict=True):
        ll = hypothesis_loglik(steps, HorizonPrior.known(len(s)).offsets(pol.horizon), s, g)[0]
        np.testing.assert_allclose(ll, lqr.prefix_loglik(pol, cp.matrices()[0], s, g), rtol=1e-10, atol=1e-9)


def test_the_mixture_is_a_plain_sum_over_the_surviving_hypotheses() -> None:
    data = _data()
    s, g = data.states[0], data.goals[0]
    prior = HorizonPrior(np.array([10, 20, 26, 35]), np.log(np.array([0.1, 0.2, 0.3, 0.4])))
    pol = lqr.solve_goal_lqr(*params.initial_params(DT).matrices(), DT, prior.max_len - 1)
    ll_h = hypothesis_loglik(WhitenedSteps.of(pol), prior.offsets(pol.horizon), s, g)
    got = marginal_loglik(ll_h, prior.log_weights(len(s)))
    for t in (3, 12, 21):  # prefixes of 4, 13, 22 states: hypotheses shorter than that are dropped
        keep = prior.lengths >= t + 1
        w = np.exp(prior.log_w[keep]) / np.exp(prior.log_w[keep]).sum()
        want = np.log((w[:, None] * np.exp(ll_h[keep, t])).sum(0))
        np.testing.assert_allclose(got[t], want, rtol=1e-12)


def test_prefix_longer_than_every_hypothesis_keeps_the_longest() -> None:
    prior = HorizonPrior(np.array([5, 8]), np.log(np.array([0.5, 0.5])))
    lw = prior.log_weights(12)
    assert np.isneginf(lw[6, 0]) and lw[6, 1] == 0.0  # 7 states: only the 8-state hypothesis is left
    assert np.isneginf(lw[11, 0]) and lw[11, 1] == 0.0  # 12 states: past both, the longest is kept


def test_the_kept_longest_hypothesis_holds_on_the_last_policy_step() -> None:
    data = _data()
    s, g = data.states[1], data.goals[1]  # 23 states
    cp = params.initial_params(DT)
    M = cp.matrices()[0]
    pol = lqr.solve_goal_lqr(*cp.matrices(), DT, 40)
    steps = WhitenedSteps.of(pol)
    Th = 15
    ll = hypothesis_loglik(steps, HorizonPrior.known(Th).offsets(pol.horizon), s, g)[0]
    reach = lqr.prefix_loglik(pol, M, s[:Th], g)[-1]  # the planned reach, telescoped to its end
    last = pol.horizon - 1
    held = 0.0
    for t in range(Th - 1, len(s) - 1):  # then one step of π_{T−1} per further action
        z = lqr.augment(s[t], g)  # (G, 13)
        mean = z @ pol.K[last].T
        r = s[t + 1, lqr.VEL][None] - mean
        Si = np.linalg.inv(pol.Sigma[last])
        held += -0.5 * np.einsum("gi,ij,gj->g", r, Si, r) - 0.5 * np.log(
            np.linalg.det(2 * np.pi * pol.Sigma[last])
        )
    np.testing.assert_allclose(ll[-1], reach + held, rtol=1e-9)


def test_length_prior_is_a_normalised_density_around_the_training_lengths() -> None:
    prior = HorizonPrior.from_lengths([60, 70, 70, 80, 90], 16)
    w = np.exp(prior.log_w)
    assert w.sum() == pytest.approx(1.0) and prior.lengths[0] < 60 and prior.lengths[-1] > 90
    assert abs(prior.lengths[w.argmax()] - 74) <= 6  # the mode sits near the bulk of the lengths
    back = HorizonPrior.from_json(prior.to_json(), "test")
    np.testing.assert_array_equal(back.lengths, prior.lengths)


@pytest.mark.parametrize("held", [False, True])
def test_online_goal_objective_gradient_matches_finite_differences(held: bool) -> None:
    data = _data()
    # held: every hypothesis shorter than the data, so late prefixes keep the longest, holding
    prior = (
        HorizonPrior(np.array([12, 16]), np.log([0.5, 0.5]))
        if held
        else HorizonPrior.from_lengths([len(s) for s in data.states], 6)
    )
    rng = np.random.default_rng(3)
    p0 = params.initial_params(DT)
    p0 = params.CostParams(p0.theta + rng.normal(0, 0.3, p0.theta.shape), p0.eps)
    ends = objective.draw_prefix_ends(np.array([len(s) for s in data.states]), 3, 0.2, rng)
    kw = {"dt": DT, "beta": 2.0, "l1": 0.0, "ends": ends, "prior": prior}
    v = objective.evaluate(p0, data, "goal", **kw)
    h = 1e-5
    for j in rng.choice(len(p0.theta), 24, replace=False):
        e = np.zeros_like(p0.theta)
        e[j] = h
        Jp = objective.evaluate(params.CostParams(p0.theta + e, p0.eps), data, "goal", **kw).J
        Jm = objective.evaluate(params.CostParams(p0.theta - e, p0.eps), data, "goal", **kw).J
        assert v.grad[j] == pytest.approx((Jp - Jm) / (2 * h), rel=1e-5, abs=1e-8)


def test_known_length_protocol_equals_the_online_mixture_of_one_true_hypothesis() -> None:
    data = _data(n=3)
    for i in range(3):
        one = data.subset([i])
        m = GoalIOCModel(
            params.initial_params(DT), DT, 2.0, "goal", horizon=HorizonPrior.known(len(one.states[0]))
        )
        np.testing.assert_allclose(m.log_posteriors(one, "online")[0], m.log_posteriors(one, "known-length")[0],
                                   rtol=1e-9, atol=1e-10)  # fmt: skip


def _episode(k: int, n: int, goals: np.ndarray) -> dict:
    return {"episode": k, "eef_pos": np.linspace(0, 0.3, n)[:, None] * np.ones(3), "goals": goals, "goal": 0,
            "layout": 0}  # fmt: skip


def test_short_trajectories_and_duplicate_goals_are_named_in_one_error() -> None:
    goals = np.array([[0.3, 0.3, 0.3], [0.0, 0.5, 0.1], [0.0, 0.5, 0.1]])
    eps = [_episode(0, 40, goals[:2]), _episode(4, MIN_STATES - 1, goals[:2]), _episode(7, 30, goals)]
    with pytest.raises(DatasetError) as e:
        to_trajectories(eps, DT)
    msg = str(e.value)
    assert f"episode 4 has {MIN_STATES - 1} frames (at least {MIN_STATES} needed)" in msg
    assert "episode 7: goals 1 and 2 are the same point [0.0, 0.5, 0.1]" in msg
    assert "episode 0" not in msg


def test_non_finite_frames_a_one_goal_layout_and_all_short_trajectories_are_named() -> None:
    goals = np.array([[0.3, 0.3, 0.3], [0.0, 0.5, 0.1]])
    bad = _episode(3, 20, goals)
    bad["skeleton"] = np.zeros((20, 45))
    bad["skeleton"][11, 7] = np.nan
    one = _episode(5, 20, goals[:1])
    nan_eef = _episode(6, 20, goals)
    nan_eef["eef_pos"][4] = np.inf
    with pytest.raises(DatasetError) as e:
        to_trajectories([bad, one, nan_eef], DT)
    msg = str(e.value)
    assert "episode 3 frame 11: observation.skeleton is not finite (NaN/inf; 1 such frames)" in msg
    assert "episode 5: its goal layout has 1 goal(s); goal prediction needs at least 2" in msg
    assert "episode 6 frame 4: observation.eef_pos is not finite" in msg
    with pytest.raises(
        DatasetError, match=f"all 2 trajectories are shorter than the minimum prefix of {MIN_STATES}"
    ):
        to_trajectories([_episode(0, 3, goals), _episode(1, 4, goals)], DT)


def test_a_simulation_recipe_sets_the_layout_and_the_seed_only_the_episodes(tmp_path: Path) -> None:
    from mimic.policies.goal_ioc.data import simulated_trajectories

    recipe = tmp_path / "pop.toml"
    recipe.write_text("[pointing]\noperators = 1\ngoals_used = 2\ntrain_repeats = 1\nlayout_seed = 7\n")
    a, _ = simulated_trajectories("small", 5, 0, recipe)
    b, _ = simulated_trajectories("small", 6, 0, recipe)
    default, _ = simulated_trajectories("small", 5, 0)  # no recipe: seed 5 is also the layout seed
    sa, sb = a.states[0], b.states[0]
    assert len(a) == 2 and (sa.shape != sb.shape or not np.allclose(sa, sb))  # other episode noise
    np.testing.assert_array_equal(a.goals[0], b.goals[0])  # one layout: the recipe's layout_seed
    assert not np.allclose(a.goals[0], default.goals[0])


def test_log_scale_length_prior_spaces_its_nodes_evenly_in_log_length() -> None:
    L = np.array([60, 70, 70, 80, 90, 120, 160])
    prior = HorizonPrior.from_lengths(L, 16, "log")
    u = np.log(L)
    h = 1.06 * u.std() * len(u) ** (-0.2)
    assert prior.lengths[-1] == round(float(np.exp(u.max() + 3 * h)))  # reaches beyond the longest
    assert prior.lengths[-1] > HorizonPrior.from_lengths(L, 16).lengths[-1]  # ... further than in frames
    steps = np.diff(np.log(prior.lengths))
    np.testing.assert_allclose(steps, steps.mean(), rtol=0.15)  # even in log length (up to rounding)
    assert np.exp(prior.log_w).sum() == pytest.approx(1.0)
    assert prior.lengths[np.argmax(prior.log_w)] in range(60, 100)


def test_the_length_prior_reaches_the_recordings_time_limit_with_its_own_tail() -> None:
    L = np.array([60, 70, 70, 80, 90, 120, 130])
    bulk = HorizonPrior.from_lengths(L, 16)
    tailed = HorizonPrior.from_lengths(L, 16, max_length=240)
    n = len(bulk.lengths)
    np.testing.assert_array_equal(tailed.lengths[:n], bulk.lengths)  # the training lengths' nodes unchanged
    assert tailed.lengths[-1] == 240 and len(tailed.lengths) > n
    step = np.diff(bulk.lengths).mean()
    assert np.all(np.abs(np.diff(tailed.lengths[n - 1 : -1]) - step) <= 1)  # the same spacing up to the limit
    # the same kernel density: relative weights of the old nodes kept, the tail's finite and falling
    np.testing.assert_allclose(tailed.log_w[:n] - tailed.log_w[0], bulk.log_w - bulk.log_w[0], atol=1e-9)
    assert np.all(np.isfinite(tailed.log_w)) and np.all(np.diff(tailed.log_w[n - 1 :]) < 0)
    assert np.exp(tailed.log_w).sum() == pytest.approx(1.0)
    # a prefix past every training length keeps every tail hypothesis it has not outlasted, by the tail's
    # weights, instead of holding the longest training-length node
    t = bulk.max_len + 5
    lw = tailed.log_weights(t + 1)[t]
    alive = tailed.lengths >= t + 1
    assert np.all(np.isneginf(lw[~alive])) and np.isfinite(lw[alive]).sum() == alive.sum() > 1
    assert np.exp(lw[alive]).sum() == pytest.approx(1.0)
    # a limit inside the training lengths' range adds nothing; a nonsensical one is refused
    np.testing.assert_array_equal(HorizonPrior.from_lengths(L, 16, max_length=100).lengths, bulk.lengths)
    with pytest.raises(DatasetError, match="max_length"):
        HorizonPrior.from_lengths(L, 16, max_length=1)


def test_training_takes_the_time_limit_from_the_data_and_refuses_a_reach_beyond_it(tmp_path: Path) -> None:
    import dataclasses

    from mimic.policies.goal_ioc.config import GoalIOCConfig
    from mimic.policies.goal_ioc.data import simulated_trajectories
    from mimic.policies.goal_ioc.train import train_model

    recipe = tmp_path / "pop.toml"
    recipe.write_text("[pointing]\noperators = 1\ngoals_used = 2\ntrain_repeats = 1\nmax_s = 6.0\n")
    data, dt = simulated_trajectories("small", 5, 0, recipe)
    assert data.time_limit_s == 6.0 and data.subset([0]).time_limit_s == 6.0
    cfg = GoalIOCConfig(traj_iters=2, goal_iters=0)
    model = train_model(data, dt, "trajectory", cfg)
    assert model.history["time_limit_states"] == 180 and model.horizon_prior().max_len == 180
    short = dataclasses.replace(data, time_limit_s=len(data.states[0]) * dt / 2)
    with pytest.raises(DatasetError, match=r"more than the recording's time limit"):
        train_model(short, dt, "trajectory", cfg)


def test_a_datasets_time_limit_is_read_from_its_spec_and_a_bad_one_is_named(tmp_path: Path) -> None:
    import json

    from mimic.data.spec import MIMIC_META, DatasetSpec
    from mimic.policies.goal_ioc.data import time_limit_s

    def spec(root: Path, config: dict) -> Path:
        (root / "meta").mkdir(parents=True)
        doc = DatasetSpec("pointing", 30, {}, meta={"config": config}).to_json()
        (root / MIMIC_META).write_text(json.dumps(doc))
        return root

    assert time_limit_s(spec(tmp_path / "a", {"max_s": 8.0, "fps": 30})) == 8.0
    assert time_limit_s(spec(tmp_path / "b", {"fps": 30})) is None  # a kind without a limit (CAD-120)
    assert time_limit_s(tmp_path) is None  # no mimic spec at all
    with pytest.raises(DatasetError, match=r"mimic\.json: config\.max_s must be a positive number"):
        time_limit_s(spec(tmp_path / "c", {"max_s": -1}))
