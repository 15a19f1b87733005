"""The four mopping motions of thesis Figure 14 (kept here for the sources that record them).

The definitions live with the ``mop-video`` kind, :mod:`mimic.data.kinds.mop`, so that envs and
policies read them without importing a source.
"""

from __future__ import annotations

from mimic.data.kinds.mop import (
    BOX_DEPTH_M,
    BOX_WIDTH_M,
    MOTIONS,
    MopPath,
    Style,
    make_path,
    min_jerk,
    via_points,
)

__all__ = ["BOX_DEPTH_M", "BOX_WIDTH_M", "MOTIONS", "MopPath", "Style", "make_path", "min_jerk", "via_points"]
