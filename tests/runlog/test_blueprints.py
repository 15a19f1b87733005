"""Blueprints: the views each kind of run opens on, as stored in the .rrd."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import ConfigError
from mimic.runlog import RunLog
from mimic.runlog.blueprints import default_blueprint, replay_blueprint, training_blueprint
from mimic.runlog.rrd import rrd_blueprint_views


def _views_of(tmp_path, blueprint=None, log_things=True) -> list[tuple[str, str, str]]:
    with RunLog("bp", root=tmp_path) as log:
        if blueprint is not None:
            log.send_blueprint(blueprint)
        if log_things:
            log.set_time(frame=0)
            log.scalars("train/loss", 1.0)
            log.image("camera/wrist", np.zeros((8, 8, 3), np.uint8))
    return rrd_blueprint_views(log.rrd_path)


def test_replay_blueprint(tmp_path):
    bp = replay_blueprint(
        cameras=["camera/front", "camera/wrist"], joint_groups=["robot/right", "robot/left"]
    )
    views = _views_of(tmp_path, bp)
    assert sorted(views) == sorted(
        [
            ("3D", "robot", "world"),
            ("2D", "front", "camera/front"),
            ("2D", "wrist", "camera/wrist"),
            ("TimeSeries", "right", "robot/right"),
            ("TimeSeries", "left", "robot/left"),
        ]
    )


def test_training_blueprint(tmp_path):
    views = _views_of(tmp_path, training_blueprint(curves=["train/loss", "val/loss"], world="world/goals"))
    assert sorted(views) == sorted(
        [
            ("TimeSeries", "train/loss", "train/loss"),
            ("TimeSeries", "val/loss", "val/loss"),
            ("3D", "world/goals", "world/goals"),
        ]
    )


def test_default_blueprint_follows_what_was_logged(tmp_path):
    views = _views_of(tmp_path)  # none sent: the run log builds one at close
    assert sorted(views) == [("2D", "wrist", "camera/wrist"), ("TimeSeries", "train/loss", "train/loss")]


def test_default_blueprint_of_an_empty_run_shows_the_world(tmp_path):
    assert _views_of(tmp_path, log_things=False) == [("3D", "world", "world")]


def test_default_blueprint_builds_for_every_kind():
    kinds = {"world": "3d", "camera/a": "image", "x": "scalar", "robot/joints": "joints", "log": "text"}
    bp = default_blueprint(kinds, timeline="sim_time")
    assert bp.root_container is not None
    assert bp.time_panel is not None and bp.time_panel.timeline == "sim_time"


def test_training_blueprint_with_nothing_to_show_is_refused():
    with pytest.raises(ConfigError, match="no curves"):
        training_blueprint(curves=())
