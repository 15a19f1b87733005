"""``mop_reward``: the chapter's reward from robot frames + pad height, as eqs. 4.2 + 4.3 by hand."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import ConfigError
from mimic.policies.pilqr.config import MopCostConfig
from mimic.policies.pilqr.reward import mop_reward
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.embed import embed_frames
from mimic.policies.tcn.model import TCN


def test_reward_is_minus_eqs_4_2_and_4_3_of_the_embedded_frames():
    import torch

    torch.manual_seed(0)
    tcn = TCN(TcnConfig(image_size=32)).eval()
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (4, 32, 32, 3), dtype=np.uint8)
    v = rng.normal(size=(4, 32)) * 0.1
    z = np.array([0.0, 0.02, -0.01, 0.05])
    c = MopCostConfig(alpha=1.0, beta=0.5, gamma=1e-3, a1=100.0, a2=1000.0)
    r = mop_reward(tcn, frames, z, v, c)
    d2 = np.sum((embed_frames(tcn, frames) - v) ** 2, axis=1)
    h = np.where(z >= 0, 100.0 * z**2, 1000.0 * z**2)
    np.testing.assert_allclose(r, -(d2 + 0.5 * np.sqrt(1e-3 + d2) + h), rtol=1e-6)
    with pytest.raises(ConfigError, match="need frames"):
        mop_reward(tcn, frames, z[:3], v, c)
