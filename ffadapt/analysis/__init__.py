"""Analysis of runs: the run file (read, validated, written), tracking and estimation metrics,
excitation and parameter errors, the paper's Figs. 4-6 (:mod:`ffadapt.analysis.plots`).

Imports only :mod:`ffadapt.sim` (the run-file schema), :mod:`ffadapt.dynamics`,
:mod:`ffadapt.robot` and the foundation.
"""  # noqa: D205

from .excitation import (
    excitation_measure,
    motion_regressors,
    parameter_scales,
    scaled_parameter_errors,
    weighted_parameter_error,
)
from .identifiability import IdentifiabilityReport, identifiability_report
from .identification import MomentumFit, identify_run
from .metrics import orientation_error_angle, position_error, summarize
from .runfile import RUN_FILE_NAME, STOP_REASONS, Run, load_run, save_run

__all__ = [
    "RUN_FILE_NAME",
    "STOP_REASONS",
    "IdentifiabilityReport",
    "MomentumFit",
    "Run",
    "excitation_measure",
    "figure_names",
    "identifiability_report",
    "identify_run",
    "load_run",
    "motion_regressors",
    "orientation_error_angle",
    "parameter_scales",
    "position_error",
    "save_run",
    "scaled_parameter_errors",
    "summarize",
    "weighted_parameter_error",
    "write_figures",
]

#: names of :mod:`ffadapt.analysis.plots`, imported on first use (matplotlib costs ~1 s)
_PLOTS = ("figure_names", "write_figures")


def __getattr__(name: str) -> object:
    """``figure_names`` and ``write_figures`` from :mod:`.plots`, loaded when first asked for."""
    if name in _PLOTS:
        from . import plots

        return getattr(plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
