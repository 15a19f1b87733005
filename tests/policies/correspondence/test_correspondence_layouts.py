"""Input layouts, the task-space target with IK, the hybrid, the IK baselines and their errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mimic.errors import CheckpointError, ConfigError, DatasetError
from mimic.policies.correspondence.config import CorrespondenceConfig, MLPConfig
from mimic.policies.correspondence.data import CorrespondenceData, require_columns
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.policies.correspondence.train import fit_model
from mimic.robots.baxter_model import REST_RAD, baxter_kinematics, hand_frame, joint_names, rest_q


def hand_data(n: int = 160, seed: int = 0) -> CorrespondenceData:
    """Baxter hand poses near the rest posture; the right controller is an affine image of the hand
    position (same orientation), the left controller random: the true map ignores the left hand."""
    rng = np.random.default_rng(seed)
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    Y = REST_RAD["right"] + rng.normal(0, 0.12, (n, 7))
    eef = np.empty((n, 7))
    q = rest_q("right")
    for i, y in enumerate(Y):
        q[idx] = y
        p, quat = kin.fk(q, hand_frame("right"))
        eef[i] = np.concatenate([p, quat if quat[3] >= 0 else -quat])
    X = np.empty((n, 14))
    X[:, 7:10] = 0.8 * (eef[:, :3] - [0.6, -0.4, 0.1]) + [0.3, -0.2, -0.5]
    X[:, 10:14] = eef[:, 3:7]
    X[:, 0:3] = rng.normal(0, 0.1, (n, 3)) + np.array([0.1, 0.2, -0.7])
    X[:, 3:7] = Rotation.random(n, random_state=seed).as_quat()
    demo = np.arange(n) % 4
    cal = np.tile([0.0, 0.19, -0.25, 0.62, 0.0], (n, 1))
    return CorrespondenceData(X, Y, eef, demo, np.full(n, "right"), demo, Path("toy"), calibration=cal)


@pytest.fixture(scope="module")
def data() -> CorrespondenceData:
    return hand_data()


def test_a_per_arm_model_ignores_the_other_controller(data):
    model = fit_model(data, CorrespondenceConfig(model="linear", target="joint"), progress=False)
    moved = data.X.copy()
    moved[:, 0:7] = hand_data(seed=5).X[:, 0:7]  # a different left controller
    np.testing.assert_array_equal(model.predict(moved), model.predict(data.X))
    both = fit_model(
        data, CorrespondenceConfig(model="linear", inputs="both", target="joint"), progress=False
    )
    assert not np.allclose(both.predict(moved), both.predict(data.X))  # the thesis layout reads it


def test_a_task_space_model_reaches_its_predicted_hand_pose_by_ik(data):
    model = fit_model(data, CorrespondenceConfig(model="linear"), progress=False)
    pos, R = model.hand_targets(data.X[:20])
    np.testing.assert_allclose(pos, data.eef[:20, :3], atol=1e-9)  # the affine map is exact
    q_arm = model.predict(data.X[:20])
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q = rest_q("right")
    for i in range(20):
        q[idx] = q_arm[i]
        T = kin.fk_se3(q, hand_frame("right"))
        assert np.linalg.norm(T.translation - pos[i]) < 1.5e-3
        assert np.linalg.norm(Rotation.from_matrix(T.rotation.T @ R[i]).as_rotvec()) < 1.5e-2


def test_save_load_round_trip_of_every_layout(data, tmp_path):
    cfgs = [
        CorrespondenceConfig(model="linear"),
        CorrespondenceConfig(model="linear", posture="learned"),
        CorrespondenceConfig(model="linear", target="joint"),
        CorrespondenceConfig(model="ik-average"),
        CorrespondenceConfig(model="ik-calibrated", calibrated=True),
    ]
    for k, cfg in enumerate(cfgs):
        model = fit_model(data, cfg, progress=False)
        CorrespondencePolicy(model, cfg, {"arm": "right"}).save_pretrained(tmp_path / str(k))
        loaded = CorrespondencePolicy.from_pretrained(tmp_path / str(k))
        model.reset()
        assert loaded.label == cfg.label and loaded.model.name == cfg.label
        np.testing.assert_allclose(loaded.model.predict(data.X[:5]), model.predict(data.X[:5]), atol=1e-12)
    labels = [c.label for c in cfgs]
    assert labels == ["linear", "linear-hybrid", "linear-joint", "ik-average", "ik-calibrated"]


def test_a_checkpoint_used_with_another_layout_names_both_sides(data, tmp_path):
    cfg = CorrespondenceConfig(model="linear")
    CorrespondencePolicy(fit_model(data, cfg, progress=False), cfg, {"arm": "right"}).save_pretrained(
        tmp_path / "m"
    )
    doc = json.loads((tmp_path / "m" / "config.json").read_text())
    doc["config"]["params"]["map"]["inputs"] = "both"
    doc["config"]["params"]["map"]["target"] = "joint"
    (tmp_path / "m" / "config.json").write_text(json.dumps(doc))
    with pytest.raises(CheckpointError) as e:
        CorrespondencePolicy.from_pretrained(tmp_path / "m")
    msg = str(e.value)
    assert (
        "one controller → a hand pose (6 → 6)" in msg and "inputs = 'both', target = 'joint' (14 → 7)" in msg
    )
    model = fit_model(data, cfg, progress=False)
    with pytest.raises(CheckpointError, match=r"trained as inputs = 'per-arm', target = 'task'.*configured as "
                       r"inputs = 'both', target = 'joint'"):  # fmt: skip
        CorrespondencePolicy(model, CorrespondenceConfig(model="linear", inputs="both", target="joint"))


def test_a_task_space_model_needs_a_posture_rule_and_calibrated_ik_needs_calibration(data):
    with pytest.raises(ConfigError, match="target = 'task' needs an IK posture rule"):
        CorrespondenceConfig(model="linear", posture="none")
    with pytest.raises(ConfigError, match="'ik-calibrated' reads the operator's calibration"):
        CorrespondenceConfig(model="ik-calibrated")
    bare = CorrespondenceData(
        data.X, data.Y, data.eef, data.demonstrator, data.arm, data.episode, Path("nocal")
    )
    with pytest.raises(DatasetError, match=r"nocal: --model ik-average is IK on a body from the Vive "
                       r"calibration, which needs the column observation\.calibration"):  # fmt: skip
        require_columns(bare, CorrespondenceConfig(model="ik-average"), "--model ik-average")


def test_the_lerobot_layout_refuses_a_task_space_model(data):
    from mimic.policies.correspondence.policy import state_dict_of

    model = fit_model(data, CorrespondenceConfig(model="linear"), progress=False)
    with pytest.raises(CheckpointError, match="holds models with inputs = 'both', target = 'joint'"):
        state_dict_of(model)


def test_a_fold_cache_gives_the_hybrid_the_task_and_joint_rows_regressors(data):
    """Within one training set the hybrid is not refit: its hand-pose regressor is the task row's and
    its posture prior the joint row's (the same objects); the predictions equal an uncached fit's."""
    cache: dict = {}
    small = MLPConfig(depth=1, width=16, max_epochs=15, window=5)
    task = fit_model(
        data, CorrespondenceConfig(model="mlp", mlp=small, target="task", seed=3), progress=False, cache=cache
    )
    joint = fit_model(
        data,
        CorrespondenceConfig(model="mlp", mlp=small, target="joint", seed=3),
        progress=False,
        cache=cache,
    )
    cfg = CorrespondenceConfig(model="mlp", mlp=small, posture="learned", seed=3)
    hybrid = fit_model(data, cfg, progress=False, cache=cache)
    assert hybrid.regressor is task.regressor and hybrid.prior is joint.regressor
    assert len(cache) == 2
    fresh = fit_model(data, cfg, progress=False)
    hybrid.reset()
    np.testing.assert_allclose(hybrid.predict(data.X[:20]), fresh.predict(data.X[:20]), atol=1e-9)
    # another training set, another seed or the thesis's inputs: fit anew, never taken from the cache
    other = fit_model(data.select(data.demonstrator != 0), cfg, progress=False, cache=cache)
    assert other.regressor is not task.regressor
    seeded = fit_model(
        data,
        CorrespondenceConfig(model="mlp", mlp=small, target="joint", seed=4),
        progress=False,
        cache=cache,
    )
    both = fit_model(
        data,
        CorrespondenceConfig(model="mlp", mlp=small, inputs="both", target="joint", seed=3),
        progress=False,
        cache=cache,
    )
    assert seeded.regressor is not joint.regressor and both.regressor is not joint.regressor
    assert len(cache) == 6
