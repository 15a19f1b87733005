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
