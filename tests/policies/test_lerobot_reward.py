"""``reward_model.type=mimic_tcn``: the chapter-4 TCN reward through LeRobot's reward registry equals
the reward PILQR computes on its own simulator (mimic.policies.pilqr), to 1e-5."""

from __future__ import annotations

import lerobot_policy_mimic  # noqa: F401  (the plug-in distribution registers mimic_tcn)
import numpy as np
import pytest
import torch

from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.mop import MopSim
from mimic.policies.pilqr.rollout import make_cost
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.embed import save_tcn
from mimic.policies.tcn.model import TCN
from mimic.robots.ur10e_scene import HOME_Q_RAD

torch.set_num_threads(1)
VIEW = "observation.images.first_person"


@pytest.fixture(scope="module")
def tcn_dir(tmp_path_factory: pytest.TempPathFactory):
    torch.manual_seed(0)
    return save_tcn(tmp_path_factory.mktemp("tcn") / "tcn", TCN(TcnConfig()), {})


def _reward_model(tcn_dir, **kw):
    from lerobot.rewards.factory import make_reward_model, make_reward_model_config

    cfg = make_reward_model_config("mimic_tcn", tcn_path=str(tcn_dir), device="cpu", **kw)
    return make_reward_model(cfg)


def test_mimic_tcn_equals_pilqrs_own_reward(tcn_dir):
    cfg = PilqrConfig()
    sim = MopSim(tcn_dir, cfg.control_hz, cfg.image_size)
    try:
        X, frames = [sim.reset()], [sim.robot.render("first_person", cfg.image_size, cfg.image_size)]
        for k in range(3):  # a few steps away from home, so the frames (and embeddings) differ
            X.append(sim.step(HOME_Q_RAD + 0.15 * (k + 1) * np.array([1.0, -0.5, 0.5, 0.0, 0.3, 0.0])))
            frames.append(sim.robot.render("first_person", cfg.image_size, cfg.image_size))
    finally:
        sim.close()
    X = np.stack(X)  # (T, 45): PILQR's states, w = mimic's embedding of the robot's first-person frame
    v = np.random.default_rng(0).normal(size=(cfg.horizon, 32))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    own = -make_cost(cfg, v).terms(X[None])["tcn"][0]  # PILQR's eq. 4.2 term per step, as a reward
    model = _reward_model(tcn_dir, horizon=cfg.horizon)
    model.reference.copy_(torch.as_tensor(v, dtype=torch.float32))
    images = (
        torch.as_tensor(np.stack(frames)).permute(0, 3, 1, 2).float() / 255.0
    )  # as lerobot-eval gives them
    batch = {VIEW: images, "frame_index": torch.arange(len(frames))}
    got = model.compute_reward(batch).numpy()
    assert got.shape == (len(frames),) and len(set(np.round(got, 4))) > 1
    np.testing.assert_allclose(got, own, atol=1e-5)


def test_mimic_tcn_names_the_view_it_needs(tcn_dir):
    from lerobot.configs.types import FeatureType, PolicyFeature

    model = _reward_model(tcn_dir)
    with pytest.raises(KeyError, match=r"embeds the camera feature 'observation\.images\.first_person'"):
        model.compute_reward({"observation.images.third_person": torch.zeros(1, 3, 64, 64)})
    feats = {"observation.images.third_person": PolicyFeature(FeatureType.VISUAL, (3, 64, 64))}
    with pytest.raises(
        ValueError, match=r"which this input does not have; it has: observation\.images\.third_person"
    ):
        _reward_model(tcn_dir, input_features=feats)
    with pytest.raises(ValueError, match="not trained by lerobot-train"):
        model.forward({})
