"""Studies across many runs: a scenario's comparison written as a run directory, the noise
study, Monte Carlo sweeps (:mod:`ffadapt.studies.sweep`) and the benchmark.

Imports :mod:`ffadapt.scenarios` and everything below it; never :mod:`ffadapt.replay` or
:mod:`ffadapt.cli`.
"""  # noqa: D205

from .comparison import prepare_output, run_comparison
from .noise import NoiseStudy, noise_study, plot_noise_study

__all__ = ["NoiseStudy", "noise_study", "plot_noise_study", "prepare_output", "run_comparison"]
