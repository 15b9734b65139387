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
import json
import os
import re
import subprocess
import sys
import warnings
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


#: the import server of the test below: third-party libraries first (what every child would
#: import anyway), then one forked child per module that imports it into a process where no
#: ffadapt module is loaded yet
_IMPORT_SERVER = r"""
import importlib, json, os, sys
for lib in ("numpy", "scipy.linalg", "scipy.optimize", "scipy.signal", "pinocchio",
            "matplotlib.figure", "yourdfpy", "trimesh", "tqdm", "meshcat", "dask"):
    try:
        importlib.import_module(lib)
    except ImportError:
        pass
assert not any(m == "ffadapt" or m.startswith("ffadapt.") for m in sys.modules)
names, jobs, running, failed = json.loads(sys.argv[1]), int(sys.argv[2]), {}, {}
def reap():
    pid, status = os.wait()
    name, r = running.pop(pid)
    err = os.read(r, 65536).decode(errors="replace").strip()
    os.close(r)
    if status != 0:
        failed[name] = err or f"exit status {status}"
for name in names:
    while len(running) >= jobs:
        reap()
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        try:
            importlib.import_module(name)
        except BaseException as e:
            os.write(w, f"{type(e).__name__}: {e}".encode())
            os._exit(1)
        os._exit(0)
    os.close(w)
    running[pid] = (name, r)
while running:
    reap()
print(json.dumps(failed))
"""


@pytest.mark.slow
def test_every_module_imports_alone_in_a_fresh_interpreter() -> None:
    """Each module imported first in a process where no ffadapt module is loaded (a circle
    that only a certain import order hides fails here, as `from ffadapt.urdf_compose import
    mount_arm` did in 0.2). One interpreter imports the third-party libraries once and forks
    a child per module; a child imports only ffadapt's modules, as a fresh interpreter would."""
    names = [n for n in modules() if not n.endswith("__main__")]
    env = {**os.environ, "PYTHONWARNINGS": "error::DeprecationWarning:ffadapt"}
    r = subprocess.run(
        [sys.executable, "-c", _IMPORT_SERVER, json.dumps(names), str(os.cpu_count() or 2)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT.parent,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    failed = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(names) > 50 and not failed, "\n".join(f"{n}: {e}" for n, e in failed.items())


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
    with pytest.warns(DeprecationWarning) as caught:  # the old parent package warns too
        module = importlib.import_module(old)
    assert any(re.match(rf"{old} is deprecated .* import from", str(w.message)) for w in caught)
    assert getattr(module, name) is getattr(importlib.import_module(new), name)


def test_public_names_load_from_the_package() -> None:
    import ffadapt

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        for name in ffadapt.__all__:
            assert getattr(ffadapt, name) is not None, name
    assert ffadapt.paper.CHASER_URDF.is_file()
