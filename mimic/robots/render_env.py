"""CPU offscreen rendering setup, in one place.

MuJoCo picks its GL backend when it is first imported, so ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` must
be set before that; :func:`setup_rendering` does it (only where the user has not chosen already).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from mimic.errors import UnknownNameError

if TYPE_CHECKING:
    import mujoco  # imported at run time only after setup_rendering has chosen the GL backend


def setup_rendering() -> None:
    """Use Mesa's osmesa (CPU) unless the user chose a backend; call before importing mujoco."""
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


RENDER_QUALITIES = ("fast", "pretty")


def configure_model_for_rendering(model: mujoco.MjModel, quality: str) -> None:
    """Set the offscreen-quality knobs of an ``MjModel`` before a renderer is made from it.

    ``fast`` (the dataset default): no shadows (``shadowsize=0``), no multisampling
    (``offsamples=0``) — on Mesa llvmpipe these dominate the cost — and coarser tessellation of
    primitives (12 slices x 8 stacks instead of 28 x 16: invisible at 128x128, ~4x fewer
    triangles for Baxter's capsule-shaped collision links). ``pretty`` keeps MuJoCo's
    defaults (shadow map, 4x multisampling).
    """

    if quality not in RENDER_QUALITIES:
        raise UnknownNameError("render quality", quality, RENDER_QUALITIES)
    if quality == "fast":
        q = model.vis.quality
        q.shadowsize = 0  # no shadow map
        q.offsamples = 0  # no multisampling
        q.numslices, q.numstacks = 12, 8  # capsule/cylinder/sphere tessellation (default 28 x 16)
        q.numquads = 1  # one quad per box face / plane cell (default 4, for per-vertex lighting)


class OffscreenRenderer:
    """RGB images ``(H, W, 3)`` uint8 from named cameras, top row first (OpenCV convention).

    ``fast`` draws only geom groups 0 (collision geometry, ~9k faces for Baxter) and 2 (sites,
    markers), with shadows, reflections and the skybox switched off: ~140 fps at 128x128 on one
    llvmpipe core. ``pretty`` draws robosuite's visual meshes (group 1, ~460k faces) and group 2
    with MuJoCo's default lighting effects. ``mujoco.Renderer`` already flips OpenGL's bottom-up
    rows, which is what ``robosuite.macros.IMAGE_CONVENTION = "opencv"`` means.
    """

    def __init__(self, model: mujoco.MjModel, quality: str = "fast") -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = model
        self.quality = quality
        self.option = mujoco.MjvOption()
        groups = (0, 2) if quality == "fast" else (1, 2)
        self.option.geomgroup[:] = [1 if g in groups else 0 for g in range(len(self.option.geomgroup))]
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (width, height)
        if key not in self._renderers:
            r = self._mujoco.Renderer(self.model, height=height, width=width)
            if self.quality == "fast":
                flags = r.scene.flags
                for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX"):
                    flags[getattr(self._mujoco.mjtRndFlag, flag)] = 0
            self._renderers[key] = r
        return self._renderers[key]

    def render(
        self, data: mujoco.MjData, camera: str | int, width: int = 128, height: int = 128
    ) -> np.ndarray:
        r = self._renderer(width, height)
        r.update_scene(data, camera=camera, scene_option=self.option)
        return r.render()

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


CULL_MARGIN_M = (
    0.01  # added to every bounding radius: the test may keep a geom it could drop, never the reverse
)


def outside_view(model: mujoco.MjModel, data: mujoco.MjData, camera_id: int, aspect: float) -> np.ndarray:
    """(ngeom,) bool: geoms whose bounding sphere lies wholly outside the camera's view frustum.

    Such a geom produces no fragment, so leaving it out of the scene changes no pixel (there are no
    shadows or reflections in the scenes that use this; a plane, ``geom_rbound`` 0, is never
    outside). Camera frame: MuJoCo looks along −z with y up; the frustum is the perspective one of
    ``cam_fovy`` (vertical) and ``aspect`` = width / height. For an orthographic camera or one with
    intrinsics (``cam_sensorsize`` set) nothing is reported outside.
    """
    culled = np.zeros(model.ngeom, bool)
    if model.cam_orthographic[camera_id] or np.any(model.cam_sensorsize[camera_id]):
        return culled
    R = data.cam_xmat[camera_id].reshape(3, 3)
    p = (data.geom_xpos - data.cam_xpos[camera_id]) @ R  # geom centres in the camera frame
    x, y, depth = p[:, 0], p[:, 1], -p[:, 2]
    r = model.geom_rbound + CULL_MARGIN_M
    b = np.tan(np.deg2rad(model.cam_fovy[camera_id]) / 2)  # half-height of the frustum at depth 1
    a = b * aspect
    outside = (np.abs(x) - a * depth) / np.sqrt(1 + a * a) > r  # left / right planes through the eye
    outside |= (np.abs(y) - b * depth) / np.sqrt(1 + b * b) > r  # bottom / top
    outside |= depth < -r  # wholly behind the eye
    culled[:] = outside & (model.geom_rbound > 0)
    return culled
