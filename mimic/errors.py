"""One exception hierarchy for mimic.

Every error a user can cause (bad path, bad key, bad value) is a :class:`MimicError`; the CLI
prints its message and exits with :attr:`MimicError.exit_code` instead of a traceback. Messages
name the file, key, episode or value and say what was expected.
"""

from __future__ import annotations

from collections.abc import Iterable


class MimicError(Exception):
    """Base class of every error mimic raises on purpose."""

    exit_code: int = 2


class UnknownNameError(MimicError, KeyError):
    """A name (kind, robot, policy, camera, ...) that is not registered."""

    def __init__(self, what: str, name: str, known: Iterable[str]) -> None:
        self.what, self.name, self.known = what, name, sorted(known)
        super().__init__(f"unknown {what} {name!r}; known: {', '.join(self.known) or '(none)'}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class ConfigError(MimicError, ValueError):
    """A TOML recipe or config value that is unknown, ill-typed or out of range."""


class DatasetError(MimicError):
    """A dataset folder that is missing, malformed or inconsistent."""


class ValidationError(DatasetError):
    """Every problem found in one record/dataset, reported together."""

    def __init__(self, subject: str, problems: list[str]) -> None:
        self.subject, self.problems = subject, list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{subject}: {len(self.problems)} problem(s)\n{lines}")


class EpisodeIndexError(MimicError, IndexError):
    """An episode index outside the dataset."""

    def __init__(self, index: int, n_episodes: int, path: object) -> None:
        valid = f"0..{n_episodes - 1}" if n_episodes else "none (the dataset is empty)"
        super().__init__(f"episode {index} is out of range for {path}: valid episodes are {valid}")


class CheckpointError(MimicError):
    """A policy checkpoint with missing, extra or mis-shaped tensors, or a bad config."""


class ObservationError(MimicError, KeyError):
    """An observation handed to a policy that lacks a feature key or has the wrong shape."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class SimulationError(MimicError):
    """A simulator failure that a caller may recover from (unstable physics, bad state size)."""


class SolverError(MimicError, ArithmeticError):
    """A numerical solver failure (non-PD matrix, diverging dual); the message carries the numbers."""


class LockError(MimicError):
    """Another process holds the lock of a dataset."""
