"""The import rules of docs/architecture.md: what each package and each subpackage of `benchmark`
may import, no import cycles between the project's modules, the numpy-only stages free of MuJoCo
even transitively, the readers of a run folder free of the simulator, and the size limits that
keep `benchmark/` in rooms."""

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
NUMPY_ONLY = ("benchmark.perception",)
# benchmark's subpackages, bottom to top: each may import the ones before it (docs/architecture.md),
# except report/, which reads finished runs and so sees only results/ and the method names.
LAYERS = ("results", "perception", "sim", "execution", "methods", "viz", "run", "data", "cli")
REPORT_MAY_IMPORT = ("benchmark.results", "benchmark.methods.names")
REPORT_USERS = ("run", "data", "cli")
# What reads a run folder (`bench pool`, `bench show`, `bench check`, the reports, the noise curve,
# and `bench` itself up to its parser) loads neither the simulator nor torch.
SIMULATOR_FREE = (
    "benchmark.results",
    "benchmark.report",
    "benchmark.viz.show",
    "benchmark.cli.main",
)
HEAVY = ("mujoco", "torch", "mink")
MAX_FILE_LINES = 550
MAX_SUBPACKAGE_SHARE = 0.25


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


def _benchmark_subpackage(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if parts[0] == "benchmark" and len(parts) > 2 else None


def test_benchmark_subpackages_import_only_lower_layers() -> None:
    bad = []
    for name, deps in GRAPH.items():
        here = _benchmark_subpackage(name)
        if here is None:
            continue
        for dep in sorted(deps):
            there = _benchmark_subpackage(dep)
            if there is None or there == here:
                continue
            if here == "report":
                ok = dep.startswith(REPORT_MAY_IMPORT)
            elif there == "report":
                ok = here in REPORT_USERS
            else:
                ok = LAYERS.index(there) < LAYERS.index(here)
            if not ok:
                bad.append(f"{name} imports {dep}")
    assert not bad, bad


def test_every_module_of_benchmark_lives_in_a_layer() -> None:
    top = sorted(n for n in MODULES if n.startswith("benchmark.") and n.count(".") == 1)
    assert set(top) == {f"benchmark.{p}" for p in (*LAYERS, "report")}, top
    for package in (*LAYERS, "report"):
        doc = ast.get_docstring(
            ast.parse((REPO / "benchmark" / package / "__init__.py").read_text())
        )
        assert doc and "import" in doc.lower(), (
            f"benchmark/{package}/__init__.py must say what it may import"
        )


def test_files_and_subpackages_stay_small() -> None:
    lines = {
        n: len(p.read_text().splitlines()) for n, p in MODULES.items() if n.startswith("benchmark")
    }
    big = {n: c for n, c in lines.items() if c > MAX_FILE_LINES}
    assert not big, big
    total = sum(lines.values())
    for package in (*LAYERS, "report"):
        share = sum(c for n, c in lines.items() if _benchmark_subpackage(n) == package) / total
        assert share <= MAX_SUBPACKAGE_SHARE, f"benchmark/{package} is {share:.0%} of the package"


def test_run_folder_readers_do_not_load_the_simulator() -> None:
    modules = [m for m in MODULES if m.startswith(SIMULATOR_FREE)]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        f"print(sorted(k for k in {HEAVY!r} if k in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]", (modules, done.stdout)


def test_numpy_only_modules_do_not_load_mujoco() -> None:
    modules = [m for m in MODULES if m.split(".")[0] in ("grasping", "completion")]
    modules += [m for m in MODULES if m.startswith(NUMPY_ONLY)]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(sorted(k for k in ('mujoco', 'mink') if k in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"
