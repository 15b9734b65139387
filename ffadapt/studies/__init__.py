"""Studies across many runs: a scenario's comparison written as a run directory, the paper
among its rivals (:mod:`ffadapt.studies.rivals`), Monte Carlo sweeps
(:mod:`ffadapt.studies.sweep`) and the benchmark.

Imports :mod:`ffadapt.scenarios` and everything below it; never :mod:`ffadapt.replay` or
:mod:`ffadapt.cli`.
"""  # noqa: D205

from .comparison import prepare_output, run_comparison

__all__ = ["prepare_output", "run_comparison"]
