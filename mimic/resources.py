"""Where mimic's shipped files are: robot descriptions (MJCF) and default recipes.

The top-level folders ``robots/`` (MJCF of the UR10e, the mop and the mopping scene),
``datasets/*.toml`` (dataset recipes) and ``policies/*.toml`` (hyper-parameters) travel inside the
wheel as package data (``mimic/_resources/<folder>/...``, see ``[tool.hatch.build.targets.wheel.force-include]``
in ``pyproject.toml``). In a source checkout they are read from the checkout itself. Either way they
are found from the location of this module, never from the current working directory.

A user's own file overrides a default only when it is named explicitly (``--config FILE``); the run
log records which file was used (:meth:`mimic.runlog.RunLog.add_input`).
"""

from __future__ import annotations

from pathlib import Path

from mimic.errors import ConfigError

FOLDERS = ("robots", "datasets", "policies")  # the shipped top-level folders
_PACKAGED = Path(__file__).resolve().parent / "_resources"  # inside an installed wheel
_CHECKOUT = Path(__file__).resolve().parents[1]  # the repository root of a source checkout


def resources_root() -> Path:
    """The folder that holds ``robots/``, ``datasets/`` and ``policies/`` for this installation."""
    return _PACKAGED if _PACKAGED.is_dir() else _CHECKOUT


def resource_path(name: str, override: str | Path | None = None) -> Path:
    """The file to use for the shipped resource ``name``, e.g. ``"policies/tcn.toml"``.

    ``override`` (a user's own file, e.g. from ``--config``) wins when given and must exist; otherwise
    the copy shipped with mimic is returned (absolute). Either missing file is a :class:`ConfigError`
    naming it; a ``name`` outside the shipped folders is refused.
    """
    if override is not None:
        user = Path(override).expanduser()
        if not user.is_file():
            raise ConfigError(f"{user}: no such file (given in place of mimic's {name})")
        return user.absolute()
    parts = Path(name).parts
    if not parts or parts[0] not in FOLDERS or ".." in parts or Path(name).is_absolute():
        raise ConfigError(
            f"{name!r} is not a shipped resource; expected a path under one of {', '.join(FOLDERS)}"
        )
    path = resources_root() / name
    if not path.is_file():
        pattern = "*/*.xml" if parts[0] == "robots" else "*.toml"
        shipped = sorted(
            str(p.relative_to(resources_root())) for p in (resources_root() / parts[0]).glob(pattern)
        )
        raise ConfigError(
            f"mimic ships no {name!r} (looked in {resources_root()}); shipped: {', '.join(shipped) or '(none)'}"
        )
    return path


def is_shipped(path: str | Path) -> bool:
    """Whether ``path`` is one of mimic's own shipped files (rather than a user's)."""
    try:
        Path(path).resolve().relative_to(resources_root().resolve())
    except ValueError:
        return False
    return Path(path).resolve().parts[len(resources_root().resolve().parts)] in FOLDERS


def origin(path: str | Path) -> str:
    """``"mimic default"`` for a shipped file, ``"user file"`` otherwise (for the run log's ``inputs``)."""
    return "mimic default" if is_shipped(path) else "user file"
