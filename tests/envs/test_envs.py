"""The gymnasium environments: spaces, LeRobot keys, success, Table VII distance, rewards handed in."""

from __future__ import annotations

import json

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from lerobot.envs.factory import make_env, make_env_config
from lerobot.envs.utils import env_to_policy_features, preprocess_observation

import mimic.envs
import mimic.envs.lerobot_env  # noqa: F401  (the env types, as --env.discover_packages_path imports them)
from mimic.envs.base import to_features
from mimic.envs.mop import MopEnv, world_to_box_uv
from mimic.envs.pick_place import ACTION_NAMES, PickPlaceEnv
from mimic.errors import ConfigError
from mimic.robots import baxter_pick_place as scene


@pytest.fixture(scope="module")
def pick_place():
    env = PickPlaceEnv(image_size=32)
    yield env
    env.close()


@pytest.fixture(scope="module")
def mop():
    env = MopEnv(image_size=32, motion="scrub")
    yield env
    env.close()


def test_pick_place_layout_follows_the_teleop_trial_seed(pick_place):
    obs, info = pick_place.reset(seed=7)
    expected = scene.sample_layout(np.random.default_rng(7))
    np.testing.assert_allclose(pick_place.layout.B_m, expected.B_m)
    np.testing.assert_allclose(scene.box_position(pick_place.adapter), expected.A_m, atol=1e-9)
    assert pick_place.observation_space.contains(obs)
    np.testing.assert_allclose(obs["agent_pos"][-2:], expected.B_m[:2], atol=1e-6)
    assert info == {
        "is_success": False,
        "box_error_m": pytest.approx(np.linalg.norm((expected.A_m - expected.B_m)[:2])),
    }
    frame = to_features(obs)
    assert set(frame) == set(pick_place.features()) - {"action"}
    assert frame["observation.images.teleop_view"].shape == (32, 32, 3)


def test_pick_place_success_needs_the_box_at_B_and_released(pick_place):
    pick_place.reset(seed=3)
    d, m = pick_place.adapter.data, pick_place.adapter.model
    adr = m.jnt_qposadr[m.joint(scene.BOX_JOINT).id]

    def info_with_box_at(xy: np.ndarray, lift_m: float = 0.0) -> dict:
        d.qpos[adr : adr + 3] = [*xy, scene.TABLE_TOP_Z_M + scene.BOX_HALF_M + lift_m]
        mujoco.mj_forward(m, d)
        return pick_place._info()

    B = pick_place.layout.B_m[:2]
    assert info_with_box_at(B + np.array([0.03, 0.0]))["is_success"]  # 3 cm off, gripper far away
    assert not info_with_box_at(B + np.array([0.05, 0.0]))["is_success"]  # 5 cm: outside the 4 cm tolerance
    assert not info_with_box_at(B, lift_m=0.05)["is_success"]  # above B, not resting on the table
    grip, _ = scene.grip_site(pick_place.adapter)
    held = info_with_box_at(grip[:2], lift_m=grip[2] - scene.TABLE_TOP_Z_M - scene.BOX_HALF_M)
    assert not held["is_success"]  # in the gripper (and not at B)


def test_pick_place_step_tracks_the_joint_targets_and_hands_in_the_reward(pick_place):
    obs, _ = pick_place.reset(seed=1)
    pick_place.reward_fn = lambda o, i: -i["box_error_m"]
    q = obs["agent_pos"][pick_place.right_index].astype(float)
    target = q.copy()
    target[0] += 0.05  # pan the shoulder (clear of the table)
    for _ in range(20):
        obs, r, term, trunc, info = pick_place.step(np.append(target, -1.0))
    assert r == -info["box_error_m"] and not term and not trunc
    np.testing.assert_allclose(obs["agent_pos"][pick_place.right_index], target, atol=0.002)
    with pytest.raises(ConfigError, match=r"action must be 8 finite values \['right_s0'"):
        pick_place.step(np.zeros(7))
    assert len(ACTION_NAMES) == 8


def test_mop_distance_is_the_mean_over_frames_of_the_box_frame_distance(mop):
    ref = np.stack([np.linspace(0.2, 0.4, 6), np.zeros(6)], axis=1)
    obs, info = mop.reset(seed=0, options={"reference_uv_m": ref})
    assert mop.observation_space.contains(obs)
    q_hold = obs["agent_pos"][:6].astype(float)
    heads, dists = [], [info["frame_distance_m"]]
    heads.append(world_to_box_uv(mop.adapter.observe()["mop_head_pos"][:2]))
    done = False
    while not done:
        obs, r, done, _, info = mop.step(q_hold)
        heads.append(world_to_box_uv(mop.adapter.observe()["mop_head_pos"][:2]))
        dists.append(info["frame_distance_m"])
        assert r == -info["frame_distance_m"]  # the default hand-in
    expected = np.linalg.norm(np.array(heads) - ref, axis=1)
    np.testing.assert_allclose(dists, expected, rtol=1e-9)
    assert info["distance_m"] == pytest.approx(expected.mean())
    assert info["is_success"] == (expected.mean() <= mop.success_distance_m)
    assert len(dists) == len(ref)


def test_mop_reference_is_drawn_from_the_seed_and_checked(mop):
    mop.reset(seed=5)
    a = mop.reference_uv_m.copy()
    mop.reset(seed=5)
    np.testing.assert_array_equal(a, mop.reference_uv_m)
    assert a.shape[1] == 2 and np.all((a[:, 0] > 0) & (a[:, 0] < 0.9144))  # inside the box depth
    with pytest.raises(ConfigError, match="reference_uv_m must be a finite"):
        mop.reset(seed=0, options={"reference_uv_m": np.zeros((5, 3))})


def test_gymnasium_makes_both_by_id():
    env = gym.make("mimic/UR10eMop-v0", cameras=(), motion="sawtooth")
    assert env.spec is not None and env.spec.max_episode_steps == 1800
    obs, _ = env.reset(seed=1)
    assert "pixels" not in obs and obs["agent_pos"].shape == (12,)
    env.close()
    with pytest.raises(ConfigError, match="unknown mop motion 'wax'"):
        MopEnv(motion="wax")


@pytest.mark.parametrize(
    ("env_type", "options"),
    [("mimic_mop", {}), ("mimic_pick_place", {}), ("mimic_pick_place", {"operator": True, "cameras": ()}),
     ("mimic_pick_place", {"box_state": True, "cameras": ()})],
)  # fmt: skip
def test_lerobot_builds_the_env_type_and_its_observation_has_the_declared_features(env_type, options):
    """What lerobot-eval does: make_env from the registered type, preprocess_observation, features
    (a policy's inputs from preprocess_observation; what --eval.recording stores from the raw keys)."""
    cfg = make_env_config(env_type, image_size=24, **options)
    vec = make_env(cfg, n_envs=1)[env_type][0]
    try:
        obs, _ = vec.reset(seed=[0])
        batch = preprocess_observation(obs)
        declared = env_to_policy_features(cfg)
        for key, ft in declared.items():
            if key != "action":
                value = batch[key] if key in batch else obs[key]
                assert tuple(value.shape[1:]) == tuple(ft.shape), key
        recorded = [k for k in cfg.features if k != "action" and not k.startswith("observation.images.")]
        assert all(k in obs for k in recorded), recorded  # under the dataset keys, for --eval.recording
        if env_type == "mimic_mop":
            assert "observation.eef.mop_joint" in recorded
        else:
            assert declared["observation.state"].shape == ((14,) if options.get("operator") else (17,))
        assert declared["action"].shape == vec.single_action_space.shape
        assert vec.call("_max_episode_steps")[0] == cfg.episode_length
    finally:
        vec.close()


def test_the_env_type_names_a_policy_input_it_does_not_give(tmp_path):
    """lerobot-eval --policy.path=P: a policy whose inputs the env does not give is refused by feature."""
    from lerobot.envs.configs import EnvConfig

    from mimic.envs.lerobot_env import check_policy

    doc = {"type": "act", "input_features": {
        "observation.state": {"type": "STATE", "shape": [17]},
        "observation.environment_state": {"type": "ENV", "shape": [3]},
        "observation.eef.right": {"type": "STATE", "shape": [7]}}}  # fmt: skip
    (tmp_path / "config.json").write_text(json.dumps(doc))
    plain = EnvConfig.get_choice_class("mimic_pick_place")(cameras=())
    with pytest.raises(ValueError, match=r"observation\.environment_state \[3\] \(the env has none\)"):
        check_policy("mimic_pick_place", str(tmp_path), plain.features)
    boxed = EnvConfig.get_choice_class("mimic_pick_place")(cameras=(), box_state=True)
    check_policy("mimic_pick_place", str(tmp_path), boxed.features)  # the box in the state: accepted
    teleop = EnvConfig.get_choice_class("mimic_pick_place")(cameras=(), operator=True)
    with pytest.raises(ValueError, match=r"observation\.state \[17\] \(the env gives \[14\]\)"):
        check_policy("mimic_pick_place", str(tmp_path), teleop.features)


def test_an_unknown_camera_is_named():
    with pytest.raises(
        ConfigError, match=r"has no camera 'wrist' \(observation\.images\.wrist\); its cameras: "
    ):
        PickPlaceEnv(cameras=("wrist",), image_size=16)


def _recording(root, state: list[float], reward: float) -> None:
    """What lerobot-eval --eval.recording leaves of one rollout: info.json and a first data file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    (root / "data/chunk-000").mkdir(parents=True)
    (root / "meta").mkdir()
    feats = {"observation.state": {"dtype": "float32", "shape": [len(state)], "names": None},
             "next.reward": {"dtype": "float32", "shape": [1], "names": None}}  # fmt: skip
    (root / "meta/info.json").write_text(json.dumps({"fps": 30, "features": feats}))
    table = pa.table({"observation.state": pa.array([state], pa.list_(pa.float32())),
                      "next.reward": pa.array([[reward]], pa.list_(pa.float32()))})  # fmt: skip
    pq.write_table(table, root / "data/chunk-000/file-000.parquet")


def test_rollouts_from_the_same_first_state_are_told_apart_by_their_first_reward(tmp_path):
    """The mop env starts every episode at home: each env's metadata goes to the recording whose
    first next.reward is its first step's (the distance to its own reference path)."""
    from mimic.data.spec import DatasetSpec, read_episode_meta, read_spec
    from mimic.envs.rollouts import NEW_ROLLOUT_OPTION, RolloutMeta

    home = [0.1, -0.2, 0.3]
    _recording(tmp_path / "env_0", home, -0.25)
    _recording(tmp_path / "env_1", home, -0.5)
    (tmp_path / "env_2/data/chunk-000").mkdir(parents=True)  # a rollout cut off mid-write: left alone
    (tmp_path / "env_2/meta").mkdir()
    (tmp_path / "env_2/meta/info.json").write_text("{}")
    (tmp_path / "env_2/data/chunk-000/file-000.parquet").write_bytes(b"PAR1 no footer")
    spec = DatasetSpec("mop-rollout", 30, {"observation.state": {"dtype": "float32", "shape": (3,),
                       "names": ["a.pos", "b.pos", "c.pos"]}}, "ur10e-mop")  # fmt: skip
    written = []
    for seed, reward in ((7, -0.5), (8, -0.25)):  # each env's RolloutMeta holds its own rollout
        meta = RolloutMeta(tmp_path)
        meta.note_reset({NEW_ROLLOUT_OPTION: True}, np.array(home, np.float32), {"seed": seed})
        meta.note_step(reward)
        meta.note_step(-1.0)  # a later step: not the first frame's
        written += meta.write(spec)
    assert sorted(written) == [tmp_path / "env_0", tmp_path / "env_1"]
    assert [m["seed"] for m in read_episode_meta(tmp_path / "env_0")] == [8]
    assert [m["seed"] for m in read_episode_meta(tmp_path / "env_1")] == [7]
    recorded = read_spec(tmp_path / "env_1")
    assert recorded is not None and recorded.features["observation.state"]["names"] == [
        "a.pos",
        "b.pos",
        "c.pos",
    ]
    assert not (tmp_path / "env_2/meta/mimic.json").exists()
