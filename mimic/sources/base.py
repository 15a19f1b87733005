"""The contract of a demonstration source: what ``mimic record KIND`` turns into a LeRobot dataset.

A record kind's module provides ``make_source(args) -> DemonstrationSource``; the generic record
command (:mod:`mimic.commands.record`) drives it and the recorder (:class:`mimic.data.recorder.Recorder`)
writes what it yields. A source satisfies the protocol structurally; naming it as a base class
(``class MySource(DemonstrationSource)``) makes the type checker verify it where it is defined.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Protocol, runtime_checkable

import numpy as np

from mimic.data.spec import DatasetSpec

Frame = dict[str, Any]  # one frame: a value per feature key of the spec (see DemonstrationSource.episode)


@runtime_checkable
class DemonstrationSource(Protocol):
    """A source of demonstration episodes of one dataset kind.

    Call order: :meth:`spec` (any time, the same spec every time), then for each episode ``i``
    :meth:`episode` ``(i, rng)`` iterated to the end followed by :meth:`episode_meta`, and finally
    :meth:`close` once (no call after it). The recorder calls ``spec()`` once before the first
    episode; an episode abandoned mid-way (Ctrl-C) is discarded by the recorder, and the next
    ``episode()`` call starts afresh.
    """

    def spec(self) -> DatasetSpec:
        """The dataset's spec: fps, LeRobot features (dtype, shape, per-dimension names), robot, meta.

        Units are those the feature names state (``*_rad``, ``*_m``, poses ``x y z qx qy qz qw``
        in metres and a unit quaternion); the simulator metadata needed for replay goes in ``meta``.
        """
        ...

    def episode(self, index: int, rng: np.random.Generator) -> Iterator[Frame]:
        """The frames of episode ``index``, one per ``1 / spec().fps`` seconds.

        Each frame holds a value for every key of ``spec().features`` with that feature's shape and
        dtype (``float32`` vectors ``(n,)``, ``int64`` scalars ``(1,)``, RGB ``uint8`` images
        ``(H, W, 3)``) and ``"task"``: the episode's task string. All randomness is drawn from
        ``rng`` (the record command passes ``np.random.default_rng([seed, index])``), so the same
        ``(index, rng)`` gives the same episode and a resumed recording continues the sequence.
        An ``index`` the source cannot produce (beyond its fixed number of episodes, or negative)
        raises :class:`mimic.errors.MimicError` naming the number of episodes it has.
        """
        ...

    def episode_meta(self) -> dict[str, Any]:
        """Per-episode extras of the episode last iterated (seed, initial simulator state, ...).

        JSON-serialisable; the recorder stores it with the saved episode. Before any episode it
        is ``{}``; called while an episode is still being iterated it describes that episode.
        """
        ...

    def close(self) -> None:
        """Release the simulator, renderer or files the source holds."""
        ...


@runtime_checkable
class SizedDemonstrationSource(DemonstrationSource, Protocol):
    """A source with a natural number of episodes (e.g. every demonstrator × arm).

    ``mimic record KIND`` without ``--episodes`` records this many (less those already in a
    resumed dataset); a source without ``default_episodes`` records one episode by default.
    """

    default_episodes: int  # episodes 0 .. default_episodes - 1 exist
