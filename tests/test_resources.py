"""Shipped robot descriptions and recipes: found without the working directory, packed into the wheel."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mimic.errors import ConfigError
from mimic.resources import origin, resource_path

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted(
    [
        *(REPO / "datasets").glob("*.toml"),
        *(REPO / "policies").glob("*.toml"),
        *(REPO / "robots").glob("*/*.xml"),
    ]
)


def test_every_shipped_file_is_force_included_in_the_wheel() -> None:
    table = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["hatch"]["build"]["targets"]["wheel"]
    included = table["force-include"]
    want = {str(p.relative_to(REPO)): f"mimic/_resources/{p.relative_to(REPO)}" for p in SHIPPED}
    assert included == want


def test_lookup_does_not_depend_on_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "policies").mkdir()
    (tmp_path / "policies" / "tcn.toml").write_text("steps = 1\n")  # a stray file in the cwd is not used
    path = resource_path("policies/tcn.toml")
    assert path == REPO / "policies" / "tcn.toml"
    assert origin(path) == "mimic default"


def test_an_explicit_user_file_overrides(tmp_path: Path) -> None:
    mine = tmp_path / "tcn.toml"
    mine.write_text("steps = 1\n")
    assert resource_path("policies/tcn.toml", mine) == mine
    assert origin(mine) == "user file"


def test_bad_names_are_refused_with_what_exists(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"no such file \(given in place of mimic's policies/tcn.toml\)"):
        resource_path("policies/tcn.toml", tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match=r"shipped: .*policies/pilqr.toml"):
        resource_path("policies/nope.toml")
    with pytest.raises(ConfigError, match="not a shipped resource"):
        resource_path("../pyproject.toml")


def test_tcn_config_from_another_directory_is_the_shipped_recipe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """D10: ``train tcn`` read ``policies/tcn.toml`` from the cwd and fell back to built-in defaults."""
    from mimic.config import load_toml
    from mimic.policies.tcn.config import TcnConfig
    from mimic.policies.tcn.train import _config

    monkeypatch.chdir(tmp_path)
    args = argparse.Namespace(config=None, steps=None, seed=None, backbone_weights=None)
    assert _config(args) == load_toml(TcnConfig, REPO / "policies" / "tcn.toml")


def test_bench_recipe_row_uses_the_shipped_mlp_recipe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """D10: outside the repository root the bench trained the MLP with built-in defaults (batch 32)."""
    from mimic.eval.correspondence import model_config

    monkeypatch.chdir(tmp_path)
    cfg = model_config("mlp", "right", 0, None)
    recipe = tomllib.loads((REPO / "policies" / "correspondence-mlp.toml").read_text())
    assert (cfg.mlp.batch_size, cfg.mlp.patience) == (recipe["mlp"]["batch_size"], recipe["mlp"]["patience"])
    assert cfg.mlp.batch_size != 32


def test_run_log_records_the_inputs(tmp_path: Path) -> None:
    from mimic.runlog import RunLog

    with RunLog("t", root=tmp_path) as log:
        log.add_input(resource_path("policies/tcn.toml"), "TCN hyper-parameters (mimic default)")
    manifest = json.loads((log.dir / "run.json").read_text())
    (entry,) = manifest["inputs"]
    assert entry["path"] == str(REPO / "policies" / "tcn.toml")
    assert len(entry["sha256"]) == 64


def _uv() -> str | None:
    found = shutil.which("uv")
    beside = Path(sys.base_prefix) / "bin" / "uv"
    return found or (str(beside) if beside.is_file() else None)


WHEEL_CHECK = """
import json, sys
from pathlib import Path
import mimic.resources as r
from mimic.robots.baxter import BaxterAdapter
from mimic.robots.ur10e_mop import UR10eMopAdapter
b, u = BaxterAdapter(), UR10eMopAdapter()
print(json.dumps({"root": str(r.resources_root()), "baxter_nq": int(b.model.nq), "ur10e_nq": int(u.model.nq)}))
"""


@pytest.mark.slow
def test_wheel_installs_and_works_from_another_directory(tmp_path: Path) -> None:
    """Build the wheel, install it into a fresh venv offline, build both robots and read a recipe elsewhere."""
    uv = _uv()
    if uv is None:
        pytest.skip("uv is not installed")
    env = {**os.environ, "UV_PYTHON_DOWNLOADS": "never", "UV_PROJECT_ENVIRONMENT": str(tmp_path / "venv")}
    env.pop("PYTHONPATH", None)
    env.pop("VIRTUAL_ENV", None)
    run = lambda *a, **kw: subprocess.run(a, check=True, capture_output=True, text=True, env=env, **kw)  # noqa: E731
    run(uv, "build", "--wheel", "--offline", "-o", str(tmp_path / "dist"), str(REPO))
    (wheel,) = (tmp_path / "dist").glob("mimic-*.whl")
    # the locked dependencies from the cache (no network), then the wheel itself
    py = sys.base_prefix + "/bin/python3.12"
    run(uv, "sync", "--frozen", "--offline", "--no-dev", "--no-install-project", "--python", py, cwd=REPO)
    venv_py = tmp_path / "venv" / "bin" / "python"
    run(uv, "pip", "install", "--offline", "--no-deps", "--python", str(venv_py), str(wheel))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = json.loads(run(str(venv_py), "-c", WHEEL_CHECK, cwd=elsewhere).stdout.strip().splitlines()[-1])
    site = tmp_path / "venv" / "lib"
    assert Path(out["root"]).is_relative_to(site) and out["root"].endswith("mimic/_resources")
    assert out["baxter_nq"] == 14 and out["ur10e_nq"] >= 6  # 14 arm joints; 6 arm + the mop
    # a command that reads a recipe: the bench's "recipe" MLP row uses policies/correspondence-mlp.toml
    env["MIMIC_RECORDINGS"] = str(tmp_path / "rec")
    res = run(
        str(tmp_path / "venv" / "bin" / "mimic"),
        "bench",
        "--suite",
        "correspondence",
        "--quick",
        cwd=elsewhere,
    )
    assert "batch 256" in res.stdout  # the recipe's batch size; the built-in default is 32
