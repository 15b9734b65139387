"""Module paths of ffadapt 0.2, kept importable for one release with a DeprecationWarning.

ffadapt 0.3 groups its modules into subpackages by stage (robot, dynamics, control, sim,
analysis, scenarios, studies, replay, cli). An import of a 0.2 path (``ffadapt.simulation``,
``ffadapt.controllers``, ...) is answered by a finder on :data:`sys.meta_path`: a path that
moved whole gives the new module itself; a path whose names now live in several modules
gives a module that hands each name on from the first of them that has it.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings
from collections.abc import Sequence
from typing import Any

#: 0.2 module -> the 0.3 modules that hold its names (the first is the one to use)
MOVED: dict[str, tuple[str, ...]] = {
    "ffadapt.urdf": ("ffadapt.robot.urdf", "ffadapt.robot.reroot", "ffadapt.robot.compose"),
    "ffadapt.urdf_compose": ("ffadapt.robot.compose",),
    "ffadapt.model": ("ffadapt.robot.model",),
    "ffadapt.collision": ("ffadapt.robot.collision",),
    "ffadapt.paper": ("ffadapt.scenarios.paper",),
    "ffadapt.parameters": ("ffadapt.dynamics.parameters",),
    "ffadapt.regressor": ("ffadapt.dynamics.regressor",),
    "ffadapt.orientation": ("ffadapt.dynamics.orientation",),
    "ffadapt.gains": ("ffadapt.control.gains",),
    "ffadapt.controllers": ("ffadapt.control",),
    "ffadapt.controllers.base": ("ffadapt.control.controller", "ffadapt.control.signals"),
    "ffadapt.controllers.adaptive": ("ffadapt.control.adaptive",),
    "ffadapt.controllers.acceleration_based": ("ffadapt.control.acceleration_based",),
    "ffadapt.trajectory": ("ffadapt.sim.trajectory",),
    "ffadapt.sensors": ("ffadapt.sim.sensors",),
    "ffadapt.actuators": ("ffadapt.sim.actuators",),
    "ffadapt.settings": ("ffadapt.sim.settings",),
    "ffadapt.simulator": ("ffadapt.sim.loop", "ffadapt.sim.recording"),
    "ffadapt.recording": ("ffadapt.sim.recording",),
    "ffadapt.compiled": ("ffadapt.sim.compiled",),
    "ffadapt.simulation": (
        "ffadapt.scenarios.run",
        "ffadapt.sim.loop",
        "ffadapt.sim.recording",
        "ffadapt.sim.settings",
    ),
    "ffadapt.runfile": ("ffadapt.analysis.runfile",),
    "ffadapt.metrics": ("ffadapt.analysis.metrics",),
    "ffadapt.excitation": ("ffadapt.analysis.excitation",),
    "ffadapt.plots": ("ffadapt.analysis.plots",),
    "ffadapt.comparison": ("ffadapt.studies.comparison",),
    "ffadapt.bench": ("ffadapt.studies.bench",),
    "ffadapt.bench_cases": ("ffadapt.studies.bench_cases",),
}
#: 0.2 packages whose modules moved with them: old prefix -> new prefix
MOVED_PACKAGES: dict[str, str] = {
    "ffadapt.sweep": "ffadapt.studies.sweep",
    "ffadapt.commands": "ffadapt.cli",
}


def targets(name: str) -> tuple[str, ...] | None:
    """The 0.3 modules of a 0.2 module path (None if the path did not move)."""
    if name in MOVED:
        return MOVED[name]
    for old, new in MOVED_PACKAGES.items():
        if name == old or name.startswith(old + "."):
            return (new + name[len(old) :],)
    return None


def _caller_stacklevel() -> int:
    """The stack level of the first frame outside the import machinery and this module."""
    frame = sys._getframe(1)
    level = 1
    while frame is not None and (
        frame.f_code.co_filename.startswith("<frozen importlib")
        or frame.f_code.co_filename == __file__
    ):
        frame = frame.f_back  # type: ignore[assignment]
        level += 1
    return level


class _Forwarding(types.ModuleType):
    """A 0.2 module whose names live in several 0.3 modules: each is taken from the first."""

    def __init__(self, name: str, modules: Sequence[types.ModuleType]) -> None:
        super().__init__(name, f"{name} (deprecated): see {modules[0].__name__}")
        self._modules = tuple(modules)

    def __getattr__(self, attr: str) -> Any:
        for module in self._modules:
            if hasattr(module, attr):
                return getattr(module, attr)
        raise AttributeError(f"module {self.__name__!r} has no attribute {attr!r}")

    def __dir__(self) -> list[str]:
        return sorted({n for m in self._modules for n in dir(m)})


class _Loader(importlib.abc.Loader):
    def __init__(self, targets: tuple[str, ...]) -> None:
        self.targets = targets

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        warnings.warn(
            f"{spec.name} is deprecated since ffadapt 0.3 and will be removed in 0.4; "
            f"import from {self.targets[0]}",
            DeprecationWarning,
            stacklevel=_caller_stacklevel(),
        )
        modules = [importlib.import_module(t) for t in self.targets]
        if len(modules) == 1:
            return modules[0]
        return _Forwarding(spec.name, modules)

    def exec_module(self, module: types.ModuleType) -> None:
        """Nothing to run: the module is the new one (or hands its names on)."""


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds 0.2 module paths (:data:`MOVED`, :data:`MOVED_PACKAGES`)."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: types.ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        """A spec for a 0.2 path, None for any other name."""
        new = targets(fullname)
        if new is None:
            return None
        is_package = fullname in MOVED_PACKAGES or fullname == "ffadapt.controllers"
        return importlib.machinery.ModuleSpec(fullname, _Loader(new), is_package=is_package)


def install() -> None:
    """Put the finder first on :data:`sys.meta_path` (once).

    First, so that a submodule of a moved package (``ffadapt.sweep.config``) is answered here
    as the new module itself, never found again by the path finder in the new package's
    folder and loaded a second time under the old name.
    """
    if not any(type(f).__name__ == "MovedFinder" for f in sys.meta_path):
        sys.meta_path.insert(0, MovedFinder())
