"""The layer contracts of pyproject.toml: every module has a layer, and they hold."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import coverage_opt

ROOT = Path(__file__).resolve().parents[1]


def _contracts() -> list[dict]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    assert set(config["root_packages"]) == {"coverage_opt", "solvers", "problems"}
    return config["contracts"]


def _layered_modules() -> list[str]:
    (layers,) = [c for c in _contracts() if c["type"] == "layers"]
    return [m.strip() for layer in layers["layers"] for m in layer.replace(":", "|").split("|")]


def test_every_module_of_coverage_opt_has_a_layer():
    placed = set(_layered_modules())
    assert {"solvers", "problems"} <= placed
    modules = {f"coverage_opt.{m.name}" for m in pkgutil.iter_modules(coverage_opt.__path__)
               if m.name != "__main__"}
    assert modules - placed == set(), "modules without a layer in [tool.importlinter]"
    assert placed - modules - {"solvers", "problems"} == set(), "layers naming no module"


def test_solvers_and_problems_are_declared_independent():
    assert any(c["type"] == "independence" and set(c["modules"]) == {"solvers", "problems"}
               for c in _contracts())


def test_the_contracts_hold():
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.skip("import-linter (the dev extra) is not installed")
    done = subprocess.run([str(exe), "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "0 broken" in done.stdout
