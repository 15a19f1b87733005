"""Candidates rendered once and embedded per TCN equal PILQR's own MopSim runs of them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mimic.errors import CheckpointError
from mimic.eval.tcn_study import FrameSim, load_take, save_take, take_runs
from mimic.policies.pilqr.mop import LAYOUT, MopSim
from mimic.policies.pilqr.perturb import Candidate, candidate_targets, run_open_loop
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.embed import load_tcn, save_tcn
from mimic.policies.tcn.model import TCN

T = 6


@pytest.fixture(scope="module")
def tcn_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    out = {}
    for seed, size in ((0, 32), (1, 32), (2, 24)):
        torch.manual_seed(seed)
        out[(seed, size)] = save_tcn(root / f"tcn{seed}", TCN(TcnConfig(image_size=size)), {})
    return out


def test_stored_frames_embedded_per_tcn_equal_mopsim_runs(tcn_dirs, tmp_path):
    """One FrameSim run at two sizes serves two TCNs: states, pads and embeddings as MopSim's."""
    uv = np.stack([np.linspace(0.3, 0.5, T + 1), np.linspace(-0.1, 0.1, T + 1)], axis=1)
    q = candidate_targets(Candidate("imitation", uv))
    fsim = FrameSim(10.0, (32, 24))
    X0, U0, heads0 = run_open_loop(fsim, q, T)
    frames = {s: np.stack(fsim.frames[s][:T]) for s in (32, 24)}
    fsim.close()
    assert frames[32].shape == (T, 32, 32, 3) and frames[24].shape == (T, 24, 24, 3)
    assert np.all(X0[:, LAYOUT.w] == 0.0)
    arrays = {"imitation/X": X0, "imitation/U": U0, "imitation/heads": heads0,
              "imitation/frames_32": frames[32], "imitation/frames_24": frames[24]}  # fmt: skip
    save_take(tmp_path / "take.safetensors", arrays, {"episode": 3})
    loaded, meta = load_take(tmp_path / "take.safetensors")
    assert meta == {"episode": 3}
    embeddings = []
    for key, d in tcn_dirs.items():
        sim = MopSim(d, 10.0, key[1])
        X, U, heads = run_open_loop(sim, q, T)
        sim.close()
        Xs, Us, hs = take_runs(load_tcn(d), loaded, "take")["imitation"]
        rest = np.ones(LAYOUT.dim, bool)
        rest[LAYOUT.w] = False
        np.testing.assert_array_equal(Xs[:, rest], X[:, rest])  # the physics does not depend on the TCN
        np.testing.assert_array_equal(Us, U)
        np.testing.assert_array_equal(hs, heads)
        np.testing.assert_allclose(Xs[:, LAYOUT.w], X[:, LAYOUT.w], atol=5e-6)
        embeddings.append(Xs[:, LAYOUT.w])
    assert not np.allclose(embeddings[0], embeddings[1])  # two TCNs, two embeddings of the same frames


def test_a_tcn_of_a_size_not_stored_is_refused(tcn_dirs):
    arrays = {"imitation/X": np.zeros((T, LAYOUT.dim)), "imitation/U": np.zeros((T, 6)),
              "imitation/heads": np.zeros((T, 3)), "imitation/frames_48": np.zeros((T, 48, 48, 3), np.uint8)}  # fmt: skip
    with pytest.raises(CheckpointError, match=r"episode 5: no frames at 32 px .*stored: 48 px"):
        take_runs(load_tcn(tcn_dirs[(0, 32)]), arrays, "episode 5")


def test_frames_of_another_camera_are_that_cameras_with_the_same_physics():
    """FrameSim(camera="third_person") keeps the third-person frames of the same run: states and pads
    equal the first-person run's, and each frame is what the adapter renders from that camera."""
    uv = np.stack([np.linspace(0.3, 0.4, T + 1), np.zeros(T + 1)], axis=1)
    q = candidate_targets(Candidate("imitation", uv))
    runs = {}
    for cam in ("first_person", "third_person"):
        sim = FrameSim(10.0, (24,), camera=cam)
        X, _, heads = run_open_loop(sim, q, T)
        last = sim.robot.render(cam, 24, 24)
        runs[cam] = (X, heads, np.stack(sim.frames[24]), last)
        sim.close()
    (X1, h1, f1, _), (X3, h3, f3, last3) = runs["first_person"], runs["third_person"]
    np.testing.assert_array_equal(X1, X3)
    np.testing.assert_array_equal(h1, h3)
    np.testing.assert_array_equal(f3[-1], last3)  # the last state's frame, from the third-person camera
    assert not np.array_equal(f1, f3)
