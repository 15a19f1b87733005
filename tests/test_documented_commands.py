"""Every ``mimic`` and ``lerobot-*`` command line that README.md and docs/*.md show is a test.

The commands are parsed from the docs' fenced code blocks (a line that starts with ``mimic `` or
``lerobot-``; ``\\`` continuations joined, ``$ `` prompts and ``# comments`` dropped), so a doc edit
is tested without touching this file.

* **Default tier** (subprocesses, one per distinct subcommand): the subcommand exists and every
  ``--option`` a documented line names is one its ``--help`` lists.
* **Slow tier**: the concrete command lines of the docs in :data:`RUN` run for real, in order, in
  one folder per doc (a doc's commands form a chain: record → train → evaluate), with the sizes
  made small by :data:`SMALL` (each rewrite named by the option it shrinks). To cover another
  doc, add it to :data:`RUN` (and a rewrite to :data:`SMALL` where its sizes are large).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
COMMAND = re.compile(r"^(mimic|lerobot-[a-z-]+)(\s|$)")
# a synopsis, not a command line: [--option], [DIR], a|b, ..., DIR / KIND placeholders, /path/
PLACEHOLDER = re.compile(r"\[(?=[-A-Z])|\||\.\.\.|\b[A-Z][A-Z_]+\b|/path/")


@dataclass(frozen=True)
class DocCommand:
    doc: str  # the doc's path, relative to the repository
    line: int  # line of the command's first line in the doc
    text: str  # the command line, continuations joined, comment dropped

    @property
    def argv(self) -> list[str]:
        return shlex.split(self.text)

    @property
    def concrete(self) -> bool:
        """A line to run as written (no placeholders such as ``[--x]``, ``DIR``, ``a|b``, ``...``)."""
        return not PLACEHOLDER.search(self.text)

    def subcommand(self) -> list[str]:
        """The program and its subcommands (the words before the first option or path)."""
        words = [self.argv[0]]
        for w in self.argv[1 : 3 if self.argv[0] == "mimic" else 1]:
            if w.startswith("-") or "/" in w or not re.fullmatch(r"[a-z][a-z0-9-]*", w):
                break
            words.append(w)
        return words

    def options(self) -> list[str]:
        return sorted({w.split("=", 1)[0] for w in self.argv if w.startswith("--")})


def documented_commands() -> list[DocCommand]:
    out = []
    for doc in DOCS:
        lines = doc.read_text().splitlines()
        fenced, i = False, 0
        while i < len(lines):
            raw = lines[i].strip()
            if raw.startswith("```"):
                fenced = not fenced
                i += 1
                continue
            start, text = i, raw
            while fenced and text.endswith("\\") and i + 1 < len(lines):
                i += 1
                text = text[:-1].rstrip() + " " + lines[i].strip()
            text = re.sub(r"^\$\s+", "", text)
            text = re.sub(r"\s+#.*$", "", text).strip()
            if fenced and COMMAND.match(text):
                out.append(DocCommand(str(doc.relative_to(REPO)), start + 1, text))
            i += 1
    return out


COMMANDS = documented_commands()


def clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("PYTEST")}
    return env | {"HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "1"}


# One interpreter prints every mimic subcommand's --help (a subprocess, as a user's shell runs it;
# one start instead of one per subcommand keeps the default tier fast).
_MIMIC_HELPS = """
import contextlib, io, json, sys
from mimic.cli import main
out = {}
for words in json.loads(sys.argv[1]):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        try:
            code = main([*words, "--help"])
        except SystemExit as e:
            code = e.code
    out[" ".join(words)] = [code, buf.getvalue()]
print(json.dumps(out))
"""


def _helps(subcommands: list[tuple[str, ...]]) -> dict[tuple[str, ...], str]:
    env, out = clean_env(), {}
    mimic = [list(w[1:]) for w in subcommands if w[0] == "mimic"]
    r = subprocess.run(
        [sys.executable, "-c", _MIMIC_HELPS, json.dumps(mimic)], capture_output=True, text=True,
        timeout=600, env=env, cwd=REPO.parent,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    for words, (code, text) in json.loads(r.stdout.splitlines()[-1]).items():
        out[("mimic", *words.split())] = text if code == 0 else f"EXIT {code}: {text}"
    for w in subcommands:
        if w[0] != "mimic":
            p = subprocess.run([str(BIN / w[0]), *w[1:], "--help"], capture_output=True, text=True,
                               timeout=300, env=env)  # fmt: skip
            out[w] = p.stdout + p.stderr if p.returncode == 0 else f"EXIT {p.returncode}: {p.stderr}"
    return out


@pytest.fixture(scope="module")
def helps() -> dict[tuple[str, ...], str]:
    return _helps(sorted(_BY_SUBCOMMAND))


def test_the_docs_show_commands():
    """The parser finds the documented commands (a broken parser would make every other test vacuous)."""
    docs = {c.doc for c in COMMANDS}
    assert {"docs/envs.md", "docs/policies.md", "docs/correspondence.md"} <= docs
    assert any(c.argv[0] == "lerobot-train" for c in COMMANDS)
    assert any(c.argv[0] == "lerobot-eval" for c in COMMANDS)


_BY_SUBCOMMAND: dict[tuple[str, ...], list[DocCommand]] = {}
for _c in COMMANDS:
    _BY_SUBCOMMAND.setdefault(tuple(_c.subcommand()), []).append(_c)


@pytest.mark.parametrize("words", sorted(_BY_SUBCOMMAND), ids=lambda w: " ".join(w))
def test_documented_options_exist(words: tuple[str, ...], helps: dict[tuple[str, ...], str]):
    """Each documented option is in the command's --help (LeRobot's: its dotted config fields)."""
    text = helps[words]
    assert not text.startswith("EXIT"), f"`{' '.join(words)} --help` failed: {text[-1500:]}"
    missing = []
    for cmd in _BY_SUBCOMMAND[words]:
        for opt in cmd.options():
            # LeRobot's --help lists a nested field as --policy.x only for the chosen type: check
            # the first component (--policy, --env, --dataset, ...) for those.
            name = opt.split(".", 1)[0] if words[0].startswith("lerobot-") else opt
            if not re.search(re.escape(name) + r"(?![\w-])", text):
                missing.append(f"{cmd.doc}:{cmd.line}: {opt}")
    assert not missing, "documented options that --help does not list:\n" + "\n".join(missing)


# -- the slow tier: documented command lines, run -------------------------------------------------


# option -> its small value from the documented one: the documented sizes shrink so a chain runs in
# minutes (each rule named by the option it shrinks; add one for a new large option).
def _at_most(n: int) -> Callable[[str], str]:
    return lambda v: str(min(int(v), n))


SMALL: dict[str, Callable[[str], str]] = {
    "--episodes": _at_most(1),
    "--steps": _at_most(2),
    "--batch_size": _at_most(2),
    "--eval.n_episodes": _at_most(2),
    "--eval.batch_size": _at_most(2),
    "--operators": _at_most(1),
    "--trials": _at_most(1),
    "--policy.dim_model": _at_most(32),
    "--policy.dim_feedforward": _at_most(64),
}
EXTRA = {  # appended to a program's lines: what a small run needs that the doc leaves at its default
    "lerobot-eval": ["--env.episode_length=4"],
    "lerobot-train": ["--num_workers=0", "--wandb.enable=false", "--save_freq=2"],
}
RUN = ["docs/envs.md", "docs/policies.md"]  # docs whose concrete command lines run in the slow tier
# concrete lines of a RUN doc that need what another doc's chain makes: (doc, line start) -> reason
ELSEWHERE = {
    ("docs/policies.md", "mimic policy export policies/pilqr"): "a PILQR checkpoint (docs/mop_rl.md)",
}


def small(argv: list[str]) -> list[str]:
    out, i = [], 0
    while i < len(argv):
        w = argv[i]
        key = w.split("=", 1)[0]
        if key in SMALL and "=" in w:
            out.append(f"{key}={SMALL[key](w.split('=', 1)[1])}")
        elif key in SMALL and i + 1 < len(argv):
            out += [key, SMALL[key](argv[i + 1])]
            i += 1
        else:
            out.append(w)
        i += 1
    return out + EXTRA.get(argv[0], [])


@pytest.mark.slow
@pytest.mark.parametrize("doc", RUN)
def test_documented_command_lines_run(doc: str, tmp_path: Path):
    """The doc's concrete lines, in order, in one folder that holds the repository's recipes."""
    for sub in ("datasets", "policies"):
        (tmp_path / sub).mkdir()
        for recipe in (REPO / sub).glob("*.toml"):
            shutil.copy(recipe, tmp_path / sub / recipe.name)
    lines = [
        c
        for c in COMMANDS
        if c.doc == doc and c.concrete and not any(c.text.startswith(t) for d, t in ELSEWHERE if d == doc)
    ]
    assert lines, f"{doc} shows no concrete command line"
    lines = [
        c for i, c in enumerate(lines) if c.text not in {d.text for d in lines[:i]}
    ]  # shown twice: run once
    for cmd in lines:
        argv = small(cmd.argv)
        r = subprocess.run(
            [str(BIN / argv[0]), *argv[1:]], cwd=tmp_path, env=clean_env(), capture_output=True,
            text=True, timeout=1200,
        )  # fmt: skip
        assert r.returncode == 0, f"{cmd.doc}:{cmd.line}: {' '.join(argv)}\n{r.stderr[-3000:]}"
