"""The shape of mimic's import graph, computed from the AST of the source tree (nothing is imported).

Every ``import`` / ``from ... import`` statement of a ``mimic`` module is resolved to the mimic
module it loads (relative imports resolved against the importing package; ``from mimic.a import b``
points at ``mimic.a.b`` when that is a module, else at ``mimic.a``). An import is *local* when it
sits inside a function body and *type-only* when it sits under ``if TYPE_CHECKING:`` (it never runs,
so it is no edge of the runtime graph and no local import, but it still counts for the layering).

Checks:

- every record kind's source (the class its ``make_source`` returns) has the methods of
  :class:`mimic.sources.base.DemonstrationSource` with the protocol's parameters and types (and,
  slow tier, mypy agrees);

- no import cycles among mimic's modules, counting module-level and function-local imports (a
  cycle hidden by moving an import into a function is still a cycle);
- no function-local imports of mimic's own modules (those belong at the top of the module;
  function-local imports are for optional heavy third-party dependencies at entry points);
- the layering of the design: ``data`` imports no ``policies``/``sources``; ``robots`` no
  ``data``/``policies``; ``runlog`` and ``config`` nothing else of mimic but the exception
  hierarchy ``mimic.errors``; nothing imports ``mimic.cli``;
- no module of ``mimic/policies/`` or ``mimic/envs/`` imports ``mimic.sources`` (they read their
  datasets through ``mimic/data/kinds/<kind>.py``);
- no function of ``mimic/`` is longer than ``MAX_FUNCTION_LINES`` lines.

The last two have allow-lists of today's offenders, each with its reason; an allow-listed entry
that no longer offends fails the check too, so that the list only ever shrinks.
"""

from __future__ import annotations

import ast
import inspect
import os
import subprocess
import sys
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mimic import plugins
from mimic.sources.base import DemonstrationSource, SizedDemonstrationSource

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "mimic"

# layer -> layers it must not import (a layer is the first component below ``mimic``)
FORBIDDEN: dict[str, set[str]] = {
    "data": {"policies", "sources"},
    "robots": {"data", "policies"},
}
# layers that import nothing of mimic except themselves and these
SELF_CONTAINED: dict[str, set[str]] = {"runlog": {"errors"}, "config": {"errors"}}
NOBODY_IMPORTS = "cli"

# (importing module, imported module) pairs allowed to break the layering, each with its reason (none)
KNOWN_LAYER_EXCEPTIONS: dict[tuple[str, str], str] = {}

# layers that read datasets and must not import the simulators that write them
READERS, WRITERS = ("policies", "envs"), "sources"
# (importing module, imported module) pairs of a reader importing mimic.sources, with the reason
KNOWN_SOURCE_IMPORTS: dict[tuple[str, str], str] = {}
MAX_FUNCTION_LINES = 60  # from the ``def`` line to the last line of the body
# "file::qualified name" of functions allowed to be longer, with the reason
KNOWN_LONG_FUNCTIONS: dict[str, str] = {}


@dataclass(frozen=True)
class Import:
    """One resolved import of a mimic module by a mimic module."""

    source: str  # importing module, e.g. "mimic.data.recorder"
    target: str  # imported module, e.g. "mimic.runlog"
    file: str  # file of the importing module, relative to the repository root
    line: int
    local: bool  # inside a function body
    type_only: bool  # under ``if TYPE_CHECKING:``

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.source} -> {self.target}"


def discover(package_dir: Path = PACKAGE_DIR) -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    modules = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = path.relative_to(package_dir.parent).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _existing(name: str, modules: dict[str, Path]) -> str | None:
    """``name`` or its longest prefix that is a mimic module (``import mimic.a.b`` loads ``mimic.a.b``)."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def _targets(
    node: ast.Import | ast.ImportFrom, module: str, is_package: bool, modules: dict[str, Path]
) -> list[str]:
    """The mimic modules that the import statement ``node`` in ``module`` loads."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
        return [t for t in (_existing(n, modules) for n in names) if t]
    if node.level:  # relative: resolved against the importing package
        package = module.split(".") if is_package else module.split(".")[:-1]
        base_parts = package[: len(package) - (node.level - 1)]
        base = ".".join([*base_parts, *([node.module] if node.module else [])])
    else:
        base = node.module or ""
    out: list[str] = []
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        target = sub if sub in modules else _existing(base, modules)
        if target:
            out.append(target)
    return out


def _walk(
    node: ast.AST, local: bool, type_only: bool
) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool, bool]]:
    """Every import statement below ``node`` with (local, type_only)."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.Import | ast.ImportFrom):
            yield child, local, type_only
        elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            yield from _walk(child, True, type_only)
        elif isinstance(child, ast.If) and _is_type_checking(child.test):
            for stmt in child.body:
                yield from _walk_stmt(stmt, local, True)
            for stmt in child.orelse:
                yield from _walk_stmt(stmt, local, type_only)
        else:
            yield from _walk(child, local, type_only)


def _walk_stmt(
    stmt: ast.stmt, local: bool, type_only: bool
) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool, bool]]:
    wrapper = ast.Module(body=[stmt], type_ignores=[])
    yield from _walk(wrapper, local, type_only)


def imports(modules: dict[str, Path], root: Path = PACKAGE_DIR.parent) -> list[Import]:
    """Every import of a mimic module by a mimic module (a module importing itself is left out)."""
    out: list[Import] = []
    for module, path in modules.items():
        file = path.relative_to(root).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        for node, local, type_only in _walk(tree, False, False):
            for target in _targets(node, module, is_package, modules):
                if target != module:
                    out.append(Import(module, target, file, node.lineno, local, type_only))
    return out


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (the import cycles)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def runtime_graph(found: list[Import]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for imp in found:
        if not imp.type_only:
            graph.setdefault(imp.source, set()).add(imp.target)
    return graph


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def layer_violations(found: list[Import]) -> list[Import]:
    """Imports that break the layering (type-only imports included: they are knowledge too)."""
    bad = []
    for imp in found:
        src, dst = layer(imp.source), layer(imp.target)
        if src == dst:
            continue
        if (
            dst == NOBODY_IMPORTS
            or dst in FORBIDDEN.get(src, set())
            or (src in SELF_CONTAINED and dst not in SELF_CONTAINED[src])
        ):
            bad.append(imp)
    return bad


@pytest.fixture(scope="module")
def tree_imports() -> list[Import]:
    return imports(discover())


# -- the checker itself, on small trees written here -----------------------------------------------


def _write(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return discover(root / "mimic")


def test_resolver_counts_relative_local_and_type_only_imports(tmp_path: Path) -> None:
    modules = _write(
        tmp_path,
        {
            "mimic/__init__.py": "",
            "mimic/data/__init__.py": "from .spec import DatasetSpec\n",
            "mimic/data/spec.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from mimic.sources import a\n",
            "mimic/sources/__init__.py": "",
            "mimic/sources/a.py": (
                "from ..data import spec\n"
                "import mimic.data\n"
                "def f():\n    from mimic.sources import b\n"
                "class C:\n    from mimic import data\n"
            ),
            "mimic/sources/b.py": "from . import a\nimport os\n",
        },
    )
    found = imports(modules, tmp_path)
    got = {(i.source, i.target, i.line, i.local, i.type_only) for i in found}
    assert got == {
        ("mimic.data", "mimic.data.spec", 1, False, False),
        ("mimic.data.spec", "mimic.sources.a", 3, False, True),
        ("mimic.sources.a", "mimic.data.spec", 1, False, False),
        ("mimic.sources.a", "mimic.data", 2, False, False),
        ("mimic.sources.a", "mimic.sources.b", 4, True, False),
        ("mimic.sources.a", "mimic.data", 6, False, False),
        ("mimic.sources.b", "mimic.sources.a", 1, False, False),
    }
    # a <-> b through the function-local import is a cycle; data.spec -> a is type-only, so not one
    assert strongly_connected(runtime_graph(found)) == [["mimic.sources.a", "mimic.sources.b"]]
    assert [str(v) for v in layer_violations(found)] == [
        "mimic/data/spec.py:3: mimic.data.spec -> mimic.sources.a"
    ]


def test_strongly_connected_finds_each_cycle_once() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"e"}, "e": {"d"}, "f": {"a"}}
    assert strongly_connected(graph) == [["a", "b", "c"], ["d", "e"]]
    assert strongly_connected({"a": {"b"}, "b": set()}) == []


# -- mimic's own tree --------------------------------------------------------------------------------


def test_no_import_cycles(tree_imports: list[Import]) -> None:
    cycles = strongly_connected(runtime_graph(tree_imports))
    lines = []
    for members in cycles:
        inside = set(members)
        edges = [i for i in tree_imports if i.source in inside and i.target in inside and not i.type_only]
        lines.append(f"cycle of {len(members)} modules: {', '.join(members)}")
        lines += [f"    {e}{' (function-local)' if e.local else ''}" for e in edges]
    assert not cycles, f"{len(cycles)} import cycle(s):\n" + "\n".join(lines)


def test_no_function_local_imports_of_mimic(tree_imports: list[Import]) -> None:
    local = [i for i in tree_imports if i.local and not i.type_only]
    statements = sorted({(i.file, i.line) for i in local})
    assert not statements, (
        f"{len(statements)} function-local import statement(s) of mimic modules "
        f"in {len({f for f, _ in statements})} files:\n" + "\n".join(map(str, local))
    )


def test_layering(tree_imports: list[Import]) -> None:
    bad = [v for v in layer_violations(tree_imports) if (v.source, v.target) not in KNOWN_LAYER_EXCEPTIONS]
    assert not bad, "imports against the layering of the design:\n" + "\n".join(map(str, bad))


def source_imports(found: list[Import]) -> dict[tuple[str, str], list[Import]]:
    """Imports of ``mimic.sources`` by a module of the reading layers, by (importer, imported)."""
    out: dict[tuple[str, str], list[Import]] = {}
    for imp in found:
        if layer(imp.source) in READERS and layer(imp.target) == WRITERS:
            out.setdefault((imp.source, imp.target), []).append(imp)
    return out


def long_functions(package_dir: Path = PACKAGE_DIR, limit: int = MAX_FUNCTION_LINES) -> dict[str, int]:
    """``{"file::Class.function": lines}`` of every function longer than ``limit`` lines (nested
    functions and methods included, each counted on its own)."""
    out: dict[str, int] = {}

    def visit(node: ast.AST, file: str, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (child.end_lineno or child.lineno) - child.lineno + 1
                if n > limit:
                    out[f"{file}::{prefix}{child.name}"] = n
                visit(child, file, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, file, f"{prefix}{child.name}.")
            else:
                visit(child, file, prefix)

    for path in sorted(package_dir.rglob("*.py")):
        file = path.relative_to(package_dir.parent).as_posix()
        visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)), file, "")
    return out


def allow_list_problems(found: dict[Any, Any], allowed: dict[Any, str], what: str) -> list[str]:
    """Offenders not on the allow-list, and allow-listed entries that no longer offend (stale)."""
    new = [f"{what}: {key}: {found[key]}" for key in sorted(found, key=str) if key not in allowed]
    stale = [
        f"{key} is allow-listed ({allowed[key]}) but no longer offends: remove it from the list"
        for key in sorted(allowed, key=str)
        if key not in found
    ]
    return new + stale


def test_allow_list_problems_report_new_and_stale_entries() -> None:
    MOVING = "being moved"
    found = {"a.py::f": 70, "b.py::g": 61}
    allowed = {"a.py::f": MOVING, "c.py::h": MOVING}
    assert allow_list_problems(found, allowed, "too long") == [
        "too long: b.py::g: 61",
        f"c.py::h is allow-listed ({MOVING}) but no longer offends: remove it from the list",
    ]
    assert allow_list_problems({"a.py::f": 70}, {"a.py::f": MOVING}, "too long") == []


def test_long_functions_counts_methods_and_nested_functions(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(60))
    _write(
        tmp_path,
        {
            "mimic/__init__.py": "",
            "mimic/m.py": (
                f"def short():\n    return 1\n\n\ndef long():\n{body}\n\n\n"
                f"class C:\n    def method(self):\n    {body.replace(chr(10), chr(10) + '    ')}\n"
            ),
        },
    )
    assert long_functions(tmp_path / "mimic") == {"mimic/m.py::long": 61, "mimic/m.py::C.method": 61}


def test_readers_do_not_import_the_sources(tree_imports: list[Import]) -> None:
    found = {
        key: ", ".join(f"line {i.line}" for i in imps) for key, imps in source_imports(tree_imports).items()
    }
    problems = allow_list_problems(
        found, KNOWN_SOURCE_IMPORTS, "imports mimic.sources (use mimic/data/kinds/)"
    )
    assert not problems, "\n".join(problems)


def test_no_function_is_longer_than_the_limit() -> None:
    problems = allow_list_problems(
        {k: f"{n} lines (limit {MAX_FUNCTION_LINES})" for k, n in long_functions().items()},
        KNOWN_LONG_FUNCTIONS,
        "too long",
    )
    assert not problems, "\n".join(problems)


# -- the DemonstrationSource protocol -----------------------------------------------------------------

SOURCE_METHODS = ("spec", "episode", "episode_meta", "close")


def protocol_mismatches(cls: type) -> list[str]:
    """How ``cls`` differs from :class:`DemonstrationSource` (method names, parameters, annotations)."""
    problems = []
    for name in SOURCE_METHODS:
        impl = getattr(cls, name, None)
        if not callable(impl):
            problems.append(f"{cls.__qualname__} has no method {name}()")
            continue
        want = getattr(DemonstrationSource, name)
        got_params, want_params = (
            list(inspect.signature(impl).parameters),
            list(inspect.signature(want).parameters),
        )
        if got_params != want_params:
            problems.append(
                f"{cls.__qualname__}.{name}{tuple(got_params)}: the protocol has {tuple(want_params)}"
            )
        got_hints, want_hints = typing.get_type_hints(impl), typing.get_type_hints(want)
        if got_hints != want_hints:
            problems.append(f"{cls.__qualname__}.{name} is typed {got_hints}: the protocol says {want_hints}")
    return problems


def source_classes() -> dict[str, type]:
    """Record kind -> the class its ``make_source`` returns (kinds that write no dataset are left out)."""
    out = {}
    for kind in plugins.RECORD_KINDS.names():
        module = plugins.RECORD_KINDS.load(kind)
        if hasattr(module, "make_source"):
            out[kind] = typing.get_type_hints(module.make_source)["return"]
        else:
            assert callable(getattr(module, "run", None)), (
                f"record kind {kind} has neither make_source nor run"
            )
    return out


def test_every_record_kind_source_follows_the_protocol() -> None:
    classes = source_classes()
    assert {"baxter-motion", "vive-baxter", "pointing"} <= set(classes)  # mop-video writes raw footage
    problems = [p for cls in classes.values() for p in protocol_mismatches(cls)]
    assert not problems, "\n".join(problems)


def test_protocol_check_catches_a_wrong_source() -> None:
    class Wrong:
        def spec(self) -> int:
            return 0

        def episode(self, index: int) -> Iterator[dict[str, Any]]:
            yield {}

    problems = protocol_mismatches(Wrong)
    assert any("spec is typed" in p for p in problems)
    assert any("episode('self', 'index')" in p for p in problems)
    assert sum("has no method" in p for p in problems) == 2  # episode_meta, close
    assert not isinstance(Wrong(), DemonstrationSource)


def test_runtime_protocols_tell_sized_sources_apart() -> None:
    class Source:
        def spec(self) -> Any: ...
        def episode(self, index: int, rng: np.random.Generator) -> Iterator[dict[str, Any]]:
            yield {}

        def episode_meta(self) -> dict[str, Any]:
            return {}

        def close(self) -> None: ...

    class Sized(Source):
        def __init__(self) -> None:
            self.default_episodes = 4

    assert isinstance(Source(), DemonstrationSource)
    assert not isinstance(Source(), SizedDemonstrationSource)
    assert isinstance(Sized(), SizedDemonstrationSource)


MYPY_SNIPPET = """\
import argparse

from mimic.sources import baxter_motion, pointing, vive
from mimic.sources.base import DemonstrationSource, SizedDemonstrationSource


class NotASource:
    def spec(self) -> int:
        return 0


def check(args: argparse.Namespace) -> None:
    a: DemonstrationSource = baxter_motion.make_source(args)
    b: SizedDemonstrationSource = vive.make_source(args)
    c: SizedDemonstrationSource = pointing.make_source(args)
    d: DemonstrationSource = NotASource()  # the one error expected: line 16
"""


@pytest.mark.slow
def test_mypy_sees_every_source_as_a_demonstration_source(tmp_path: Path) -> None:
    pytest.importorskip("mypy")
    snippet = tmp_path / "sources_check.py"
    snippet.write_text(MYPY_SNIPPET)
    repo = PACKAGE_DIR.parent
    cmd = [
        sys.executable,
        "-m",
        "mypy",
        "--config-file",
        str(repo / "pyproject.toml"),
        "--follow-imports=silent",
    ]
    env = {**os.environ, "MYPYPATH": str(repo)}  # the snippet imports this checkout's mimic
    proc = subprocess.run(
        [*cmd, str(snippet)], cwd=repo, env=env, capture_output=True, text=True, check=False
    )
    errors = [ln for ln in proc.stdout.splitlines() if ": error:" in ln]
    assert [ln.split(":")[1] for ln in errors] == ["16"], proc.stdout + proc.stderr
