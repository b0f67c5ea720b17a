"""The package's shape: every subpackage installed, no import cycles, no oversized module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "uav_track"
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PKG.rglob("*.py"):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = path
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """uav_track modules ``name`` imports anywhere (function-level imports included)."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            targets = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        for t in targets:
            while t and t not in mods:
                t = t.rpartition(".")[0]
            # a module's own parent packages are initialised before it runs: not an edge
            if t and t != name and not name.startswith(t + "."):
                out.add(t)
    return out


def test_pyproject_installs_every_subpackage():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())
                 ["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in PKG.rglob("__init__.py")}
    assert found - {"uav_track.assets"} <= listed, found - listed


def test_no_import_cycles():
    mods = _modules()
    graph = {m: _imports(m, p, mods) for m, p in mods.items()}
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*stack, m, n]))
            if n not in state:
                visit(n, [*stack, m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def test_no_module_is_oversized():
    sizes = {p.relative_to(ROOT).as_posix(): len(p.read_text().splitlines())
             for p in PKG.rglob("*.py")}
    assert {k: v for k, v in sizes.items() if v > MAX_LINES} == {}


MAX_TOP_LEVEL = 10


def test_few_top_level_modules_each_in_the_readme_tour():
    top = sorted(p.stem for p in PKG.glob("*.py") if p.name != "__init__.py")
    assert len(top) <= MAX_TOP_LEVEL, top
    readme = (ROOT / "README.md").read_text()
    tour = readme.split("## A short tour", 1)[1].split("\n## ", 1)[0]
    rows = {line.split("|")[1].strip().strip("`") for line in tour.splitlines()
            if line.startswith("| `uav_track.")}
    assert {f"uav_track.{m}" for m in top} <= rows, sorted({f"uav_track.{m}" for m in top} - rows)
    subpackages = {f"uav_track.{p.parent.name}" for p in PKG.glob("*/__init__.py")}
    assert subpackages - {"uav_track.assets"} <= rows, sorted(subpackages - rows)


MAX_SCRIPT_LINES = 250


def test_scripts_are_argument_parsing_and_a_call():
    sizes = {p.name: len(p.read_text().splitlines()) for p in (ROOT / "scripts").glob("*.py")}
    assert len(sizes) >= 10
    assert {k: v for k, v in sizes.items() if v > MAX_SCRIPT_LINES} == {}

