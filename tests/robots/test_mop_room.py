"""The robot scene and the human footage share one room (robots/scene/mop_room.xml)."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_room import room_parts
from mimic.robots.ur10e_scene import BOX_NEAR_X_M

setup_rendering()
mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def scenes():
    from mimic.robots.ur10e_mop import UR10eMopAdapter
    from mimic.sources.mop_human import HumanPoser, scene_xml, sheet_position
    from mimic.sources.mop_video import sample_demonstrators

    person = sample_demonstrators(1, np.random.default_rng(0))[0]
    human = mujoco.MjModel.from_xml_string(scene_xml(person))
    data = mujoco.MjData(human)
    HumanPoser(human, data, person, np.random.default_rng(1)).pose(
        np.array([0.45, 0.0]), sheet_position(100.0, 0.0, 0.6), 1 / 30
    )
    mujoco.mj_forward(human, data)
    robot = UR10eMopAdapter()
    robot.reset()
    yield human, data, robot
    robot.close()


def test_room_elements_are_placed_at_the_origin_given() -> None:
    a, b = room_parts(0.0), room_parts(BOX_NEAR_X_M)
    names = [e.get("name") for e in a.bodies]
    assert {"floor", "tape_near", "wall", "third_person"} <= set(names)
    for ea, eb in zip(a.bodies, b.bodies, strict=True):
        pa = np.array(ea.get("pos").split(), float)
        pb = np.array(eb.get("pos").split(), float)
        np.testing.assert_allclose(pb - pa, [BOX_NEAR_X_M, 0, 0], atol=1e-9)


def test_both_scenes_have_the_same_room_relative_to_the_box(scenes) -> None:
    human, _, robot = scenes
    shift = np.array([BOX_NEAR_X_M, 0.0, 0.0])
    r = robot.model
    for name in ("tape_near", "tape_far", "tape_left", "tape_right", "wall"):
        np.testing.assert_allclose(r.geom(name).pos - shift, human.geom(name).pos, atol=1e-6)
        np.testing.assert_allclose(r.geom(name).size, human.geom(name).size, atol=1e-9)
        np.testing.assert_allclose(r.geom_rgba[r.geom(name).id], human.geom_rgba[human.geom(name).id])
    np.testing.assert_allclose(
        r.camera("third_person").pos - shift, human.camera("third_person").pos, atol=1e-6
    )
    np.testing.assert_allclose(r.camera("third_person").quat, human.camera("third_person").quat, atol=1e-9)
    np.testing.assert_allclose(
        r.cam_fovy[r.camera("third_person").id], human.cam_fovy[human.camera("third_person").id]
    )
    np.testing.assert_allclose(r.light_diffuse, human.light_diffuse)
    np.testing.assert_allclose(r.light_dir, human.light_dir)
    np.testing.assert_allclose(r.vis.headlight.ambient, human.vis.headlight.ambient)
    np.testing.assert_allclose(r.vis.headlight.diffuse, human.vis.headlight.diffuse)
    tex = lambda m: m.tex_data[m.tex_adr[m.texture("floor_tex").id] :][: 64 * 64 * 3]  # noqa: E731
    np.testing.assert_array_equal(tex(r), tex(human))


def test_third_person_images_show_the_same_box_and_floor(scenes) -> None:
    human, data, robot = scenes
    renderer = mujoco.Renderer(human, 128, 128)
    renderer.update_scene(data, camera="third_person")
    h = renderer.render().astype(float)
    renderer.close()
    rb = robot.render("third_person", 128, 128).astype(float)
    yellow = lambda im: (im[..., 0] > 150) & (im[..., 1] > 130) & (im[..., 2] < 90)  # noqa: E731
    yh, yr = yellow(h), yellow(rb)
    iou = (yh & yr).sum() / (yh | yr).sum()
    assert yh.sum() > 200 and iou > 0.8, f"tape pixels {yh.sum()}, IoU {iou:.2f}"
    # the floor's bottom-right corner (no person, no robot there): the same pixels up to rendering
    np.testing.assert_allclose(h[100:, 100:].mean((0, 1)), rb[100:, 100:].mean((0, 1)), atol=3.0)
