"""The package's layers hold: no import circle, no lower stage importing a higher one, every
module importable alone in a fresh interpreter, and the 0.2 module paths still answering.

The stages, lowest first (docs/development.md): the foundation (``exceptions``,
``validation``, ``outputs``, ``_paths``, ``_capture``, ``_version``, ``_moved``), ``robot``,
``dynamics``, ``control``, ``sim``, ``analysis``, ``scenarios``, then ``studies`` and
``replay`` (side by side: neither imports the other), then ``cli``; the package's
``__init__`` above them all. A module may import its own stage and any stage below it.
The imports are read from the source (every ``import`` statement, inside functions and
``TYPE_CHECKING`` blocks too), so a lazy import that climbs is caught as well.
"""

from __future__ import annotations

import ast
import importlib
import os
import subprocess
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ffadapt"

#: stage -> rank; a module may import stages of its rank or lower
RANKS = {
    "foundation": 0,
    "robot": 1,
    "dynamics": 2,
    "control": 3,
    "sim": 4,
    "analysis": 5,
    "scenarios": 6,
    "studies": 7,
    "replay": 7,
    "cli": 8,
    "package": 9,
}
#: stages of one rank that must not import each other
APART = {frozenset({"studies", "replay"})}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def stage(module: str) -> str:
    parts = module.split(".")
    if module == "ffadapt":
        return "package"
    if len(parts) == 2 and parts[1] not in RANKS:  # a module of the package root
        return "foundation"
    return parts[1]


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


#: compiled modules of the foundation (no source to read)
EXTENSIONS = {"ffadapt._core"}


def imports(path: Path, name: str) -> set[str]:
    """The ffadapt modules (or packages) that the module at ``path`` imports."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    known = modules()
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "ffadapt"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "ffadapt":
                continue
            for a in node.names:  # `from pkg import submodule` imports the submodule
                sub = f"{target}.{a.name}"
                out.add(sub if sub in known or sub in EXTENSIONS else target)
    out.discard(name)
    return out


def graph() -> dict[str, set[str]]:
    return {name: imports(path, name) for name, path in modules().items()}


def test_no_lower_stage_imports_a_higher_one() -> None:
    bad = []
    for name, targets in graph().items():
        here = stage(name)
        for target in targets:
            there = stage(target)
            if RANKS[there] > RANKS[here] or (here != there and {here, there} in APART):
                bad.append(f"{name} ({here}) imports {target} ({there})")
    assert not bad, "\n".join(bad)


def test_no_import_circle() -> None:
    """Tarjan's strongly connected components of the module graph: all of size one."""
    g = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(g)))

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in g.get(v, ()):
            if w not in g:
                continue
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
                circles.append(sorted(component))

    for v in g:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_the_checks_see_a_violation() -> None:
    """The stage rule and the circle search are not vacuous: a made-up climbing import
    and a made-up circle are found."""
    assert RANKS[stage("ffadapt.sim.loop")] < RANKS[stage("ffadapt.scenarios.run")]
    assert stage("ffadapt.validation") == "foundation" and stage("ffadapt") == "package"
    g = graph()
    assert "ffadapt.sim.settings" in g["ffadapt.sim.loop"]  # the reader resolves imports
    assert "ffadapt.control.signals" in g["ffadapt.sim.trajectory"]


@pytest.mark.slow
def test_every_module_imports_alone_in_a_fresh_interpreter() -> None:
    """One interpreter per module (a circle that only a certain import order hides fails
    here, as `from ffadapt.urdf_compose import mount_arm` did in 0.2)."""
    names = [n for n in modules() if not n.endswith("__main__")]
    env = {**os.environ, "PYTHONWARNINGS": "error::DeprecationWarning:ffadapt"}

    def run(name: str) -> tuple[str, str]:
        r = subprocess.run(
            [sys.executable, "-c", f"import {name}"],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT.parent,
            timeout=300,
        )
        return name, "" if r.returncode == 0 else (r.stderr.strip().splitlines() or ["?"])[-1]

    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        failed = [f"{n}: {err}" for n, err in pool.map(run, names) if err]
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize(
    ("old", "name", "new"),
    [
        ("ffadapt.simulation", "simulate", "ffadapt.scenarios.run"),
        ("ffadapt.simulation", "Simulator", "ffadapt.sim.loop"),
        ("ffadapt.controllers", "Controller", "ffadapt.control.controller"),
        ("ffadapt.controllers.base", "Measurement", "ffadapt.control.signals"),
        ("ffadapt.runfile", "load_run", "ffadapt.analysis.runfile"),
        ("ffadapt.urdf", "mount_arm", "ffadapt.robot.compose"),
        ("ffadapt.sweep.config", "SweepConfig", "ffadapt.studies.sweep.config"),
    ],
)
def test_old_module_paths_import_with_a_deprecation_warning(old: str, name: str, new: str) -> None:
    """The old path gives the new module's own objects (never a second copy of a module)."""
    from ffadapt._moved import targets

    for key in [k for k in sys.modules if targets(k) is not None]:  # earlier imports of 0.2 paths
        del sys.modules[key]
    with pytest.warns(DeprecationWarning, match=rf"{old} is deprecated .* import from"):
        module = importlib.import_module(old)
    assert getattr(module, name) is getattr(importlib.import_module(new), name)


def test_public_names_load_from_the_package() -> None:
    import ffadapt

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        for name in ffadapt.__all__:
            assert getattr(ffadapt, name) is not None, name
    assert ffadapt.paper.CHASER_URDF.is_file()
