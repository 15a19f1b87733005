"""Where the task sits in the demonstrators' range (the true map inverted) and the recipe's population."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mimic.config import to_dict
from mimic.data.spec import MIMIC_META, DatasetSpec
from mimic.errors import ConfigError
from mimic.robots import baxter_pick_place as scene
from mimic.sources.vive_body import Population, sample_body
from mimic.sources.vive_trainer import WorkspaceMap
from mimic.teleop.pick_place_range import hand_u, percentile_of, range_rows, recipe_population, task_points


def test_hand_u_inverts_the_true_workspace_map_for_any_body():
    for seed, u in ((0, np.array([0.55, -0.1, -0.35])), (1, np.array([0.3, 0.2, -0.6]))):
        body = sample_body(seed, np.random.default_rng(seed))
        hand_base = WorkspaceMap(body, "right").position(body.shoulder_b("right") + body.reach_m * u)[0]
        grip_w = hand_base + np.asarray(scene.BASE_IN_WORLD_M) - [0.0, 0.0, scene.GRIP_BELOW_HAND_M]
        assert hand_u(grip_w) == pytest.approx(u, abs=1e-9)


def test_percentiles_and_range_rows_place_the_task_among_the_demonstrators():
    demo = np.stack([np.linspace(0, 1, 101)] * 3, axis=1)
    assert percentile_of(np.array([0.5, -1.0, 2.0]), demo) == pytest.approx([100 * 51 / 101, 0.0, 100.0])
    lay = scene.sample_layout(np.random.default_rng(0))
    pts = task_points(lay)
    assert pts["above A"] - pts["A"] == pytest.approx([0.0, 0.0, 0.10])
    rows = range_rows([lay], demo)
    assert [r["point"] for r in rows] == ["above A", "A", "above B", "B"]
    assert rows[1]["u_mean"] == pytest.approx(hand_u(lay.A_m).tolist())
    lo, hi = rows[1]["reach_fraction"]
    assert lo == hi == pytest.approx(float(np.linalg.norm(hand_u(lay.A_m))))


def _dataset(root, population: Population | None) -> None:
    meta = {} if population is None else {"config": {"population": to_dict(population)}}
    (root / "meta").mkdir(parents=True)
    (root / MIMIC_META).write_text(json.dumps(DatasetSpec("vive-baxter", 40, {}, "baxter", meta).to_json()))


def test_the_operators_population_is_the_recipes_and_datasets_must_agree(tmp_path):
    tall = Population(stature_mean_m=1.75, stature_sd_m=0.12)
    _dataset(tmp_path / "a", tall)
    _dataset(tmp_path / "b", tall)
    _dataset(tmp_path / "c", None)
    pop, source = recipe_population([tmp_path / "a", tmp_path / "b"])
    assert pop == tall and source == f"population of {tmp_path / 'a'}, {tmp_path / 'b'}"
    assert recipe_population([tmp_path / "c"])[0] == Population()
    with pytest.raises(ConfigError, match="record different demonstrator populations"):
        recipe_population([tmp_path / "a", tmp_path / "c"])


@pytest.mark.slow
def test_the_scene_constants_match_the_compiled_scene():
    import mujoco

    from mimic.robots.baxter import BaxterAdapter
    from mimic.robots.render_env import setup_rendering

    setup_rendering()
    a = BaxterAdapter(scene=scene.pick_place_scene(scene.sample_layout(np.random.default_rng(0))))
    try:
        a.reset(0)
        base, quat = a.link_poses()["base"]
        assert base == pytest.approx(scene.BASE_IN_WORLD_M, abs=1e-9) and quat == pytest.approx([0, 0, 0, 1])
        grip, _ = scene.grip_site(a)
        b = mujoco.mj_name2id(a.model, mujoco.mjtObj.mjOBJ_BODY, "robot0_right_hand")
        local = a.data.xmat[b].reshape(3, 3).T @ (grip - a.data.xpos[b])
        assert local == pytest.approx([0.0, 0.0, scene.GRIP_BELOW_HAND_M], abs=1e-9)
    finally:
        a.close()
