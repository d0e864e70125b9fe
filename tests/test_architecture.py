"""The import rules of docs/architecture.md: what each package may import, no import cycles
between the project's modules, and the numpy-only stages free of MuJoCo even transitively."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("assets", "benchmark", "completion", "grasping")
FORBIDDEN = {
    "grasping": {"mujoco", "benchmark", "assets", "completion", "mink", "dm_control"},
    "completion": {"mujoco", "benchmark", "assets", "grasping", "mink", "dm_control"},
    "assets": {"benchmark", "grasping", "completion"},
}
NUMPY_ONLY = ("benchmark.perception.sensor", "benchmark.perception.segmentation")


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _imports(path: Path, name: str) -> set[str]:
    """Every module `path` imports, at any depth (function-level imports count too)."""
    found: set[str] = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


MODULES = _modules()
GRAPH = {
    name: {m for m in _imports(path, name) if m in MODULES and m != name}
    for name, path in MODULES.items()
}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_packages_import_only_what_they_may(package: str) -> None:
    bad = []
    for name, path in MODULES.items():
        if name.split(".")[0] == package:
            roots = {m.split(".")[0] for m in _imports(path, name)}
            bad += [f"{name} imports {r}" for r in sorted(roots & FORBIDDEN[package])]
    assert not bad, bad


def test_no_import_cycles() -> None:
    state: dict[str, int] = {}  # 1 = on the stack, 2 = done
    cycles = []

    def visit(name: str, stack: list[str]) -> None:
        state[name] = 1
        for dep in sorted(GRAPH[name]):
            if state.get(dep) == 1:
                cycles.append(" -> ".join([*stack[stack.index(dep) :], dep]))
            elif dep not in state:
                visit(dep, [*stack, dep])
        state[name] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name, [name])
    assert not cycles, cycles


def test_numpy_only_modules_do_not_load_mujoco() -> None:
    modules = [m for m in MODULES if m.split(".")[0] in ("grasping", "completion")]
    code = (
        "import importlib, sys\n"
        f"for m in {[*modules, *NUMPY_ONLY]!r}: importlib.import_module(m)\n"
        "print(sorted(k for k in ('mujoco', 'mink') if k in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"
