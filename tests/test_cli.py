"""The `mimic` command frame: help, unknown names listing the known ones, exit codes."""

from __future__ import annotations

import pytest

from mimic.cli import COMMANDS, main
from mimic.plugins import EVALUATORS, IMPORTERS, TRAINERS


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS.names():
        assert name in out


def test_no_arguments_prints_help_and_fails(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_unknown_command_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["frobnicate"])
    assert exc.value.code == 2
    assert "invalid choice: 'frobnicate'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("command", "registry"), [("train", TRAINERS), ("eval", EVALUATORS), ("import", IMPORTERS)]
)
def test_unknown_plugin_lists_known_names(command, registry, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "no-such-thing"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'no-such-thing'" in err
    for name in registry.names():
        assert name in err


def test_plugin_help_does_not_import_other_plugins():
    """`mimic train --help` imports no policy module (checked in a fresh interpreter)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from mimic.cli import main\n"
        "try:\n    main(['train', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith(('mimic.policies.', 'torch', 'robosuite'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_an_error_after_an_open_progress_bar_starts_its_own_line(capsys):
    from tqdm import tqdm

    from mimic import cli

    bar = tqdm(total=10, desc="import")  # a failure inside a loop leaves its bar open
    bar.update(3)
    cli._say_error("cannot read x.parquet")
    err = capsys.readouterr().err
    assert "\nmimic: error: cannot read x.parquet\n" in err
    assert not list(getattr(tqdm, "_instances", ()))  # the bar was closed
