"""Rerun blueprints that open each kind of run on a sensible view.

- :func:`replay_blueprint`: the robot in 3-D (``world``) next to its cameras, joint plots below.
- :func:`training_blueprint`: loss and metric curves, with an optional 3-D view (e.g. goals).
- :func:`default_blueprint`: built from what a run logged (:attr:`RunLog.logged_paths`), used
  when a command sends none: a 3-D view per 3-D root, an image view per camera, a time-series view
  per scalar or joint group, a text-log view.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import rerun.blueprint as rrb

from mimic.errors import ConfigError


def _grid_or_none(views: Sequence[rrb.Container | rrb.View], name: str) -> rrb.Container | rrb.View | None:
    if not views:
        return None
    return views[0] if len(views) == 1 else rrb.Grid(*views, name=name)


def _column(*parts: rrb.Container | rrb.View | None, shares: Sequence[float] | None = None) -> rrb.Container:
    kept = [p for p in parts if p is not None]
    if len(kept) == 1 and isinstance(kept[0], rrb.Container):
        return kept[0]
    return rrb.Vertical(*kept, row_shares=list(shares)[: len(kept)] if shares else None)


def _blueprint(root: rrb.Container | rrb.View, timeline: str) -> rrb.Blueprint:
    return rrb.Blueprint(root, rrb.TimePanel(state="expanded", timeline=timeline), collapse_panels=False)


def replay_blueprint(
    cameras: Sequence[str] = (),
    joint_groups: Sequence[str] = (),
    world: str = "world",
    timeline: str = "frame",
) -> rrb.Blueprint:
    """3-D view of ``world`` beside the camera images (paths); one time-series panel per joint group below.

    ``timeline`` is the one the time panel opens on (``frame``, ``sim_time`` or ``wall_time``).
    """
    top: list[rrb.View] = [rrb.Spatial3DView(origin=world, name="robot")]
    top += [rrb.Spatial2DView(origin=c, name=c.rsplit("/", 1)[-1]) for c in cameras]
    upper = top[0] if len(top) == 1 else rrb.Horizontal(*top, column_shares=[2] + [1] * len(cameras))
    plots = [rrb.TimeSeriesView(origin=g, name=g.rsplit("/", 1)[-1]) for g in joint_groups]
    lower = None if not plots else (plots[0] if len(plots) == 1 else rrb.Horizontal(*plots))
    return _blueprint(_column(upper, lower, shares=(3, 2)), timeline)


def training_blueprint(
    curves: Sequence[str] = ("train",),
    world: str | None = None,
    images: Sequence[str] = (),
    timeline: str = "frame",
) -> rrb.Blueprint:
    """Time-series panels for the ``curves`` paths (e.g. ``train/loss``), plus an optional 3-D view and images."""
    plots = _grid_or_none([rrb.TimeSeriesView(origin=c, name=c) for c in curves], "curves")
    extra: list[rrb.View] = [rrb.Spatial3DView(origin=world, name=world)] if world else []
    extra += [rrb.Spatial2DView(origin=i, name=i) for i in images]
    side = _grid_or_none(extra, "views")
    root: rrb.Container | rrb.View
    if plots is not None and side is not None:
        root = rrb.Horizontal(plots, side)
    elif plots is not None:
        root = plots
    elif side is not None:
        root = side
    else:
        raise ConfigError("training_blueprint: no curves, 3-D view or images to show")
    return _blueprint(root, timeline)


def default_blueprint(kinds: Mapping[str, str] | None = None, timeline: str = "frame") -> rrb.Blueprint:
    """A blueprint from ``{path: kind}`` (kind ``3d``, ``image``, ``scalar``, ``joints``, ``text``).

    With nothing logged it is a single 3-D view of ``world`` (rerun's heuristics fill in the rest).
    """
    kinds = dict(kinds or {})
    spatial = [rrb.Spatial3DView(origin=p, name=p) for p, k in kinds.items() if k == "3d"]
    images = [
        rrb.Spatial2DView(origin=p, name=p.rsplit("/", 1)[-1]) for p, k in kinds.items() if k == "image"
    ]
    series = [rrb.TimeSeriesView(origin=p, name=p) for p, k in kinds.items() if k in ("scalar", "joints")]
    texts = [rrb.TextLogView(origin=p, name=p) for p, k in kinds.items() if k == "text"]
    if not (spatial or images or series or texts):
        spatial = [rrb.Spatial3DView(origin="world", name="world")]
    upper_views = spatial + images
    upper = _grid_or_none(upper_views, "scene")
    lower = _grid_or_none(series, "plots")
    log = texts[0] if len(texts) == 1 else _grid_or_none(texts, "logs")
    return _blueprint(_column(upper, lower, log, shares=(3, 2, 1)), timeline)
