"""CPU offscreen rendering setup, in one place.

MuJoCo picks its GL backend when it is first imported, so ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` must
be set before that; :func:`setup_rendering` does it (only where the user has not chosen already).
"""

from __future__ import annotations

import os


def setup_rendering() -> None:
    """Use Mesa's osmesa (CPU) unless the user chose a backend; call before importing mujoco."""
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
