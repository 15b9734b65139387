"""Scenarios: the paper's numbers and chaser, the :class:`Scenario` of a run, the named
scenarios, and :func:`simulate`, which runs one and makes its run file.

Imports :mod:`ffadapt.analysis`, :mod:`ffadapt.sim`, :mod:`ffadapt.control`,
:mod:`ffadapt.dynamics`, :mod:`ffadapt.robot` and the foundation; nothing above.
"""  # noqa: D205

from . import paper
from .catalog import (
    SCENARIOS,
    get_scenario,
    paper_excited_scenario,
    paper_noisy_scenario,
    paper_scenario,
    practical_fast_adaptation_scenario,
    practical_sampled_scenario,
    practical_scenario,
    random_target_scenario,
)
from .run import RunPlan, plan_run, simulate
from .scenario import RUN_LABELS, Scenario, planned_parameters

__all__ = [
    "RUN_LABELS",
    "SCENARIOS",
    "RunPlan",
    "Scenario",
    "get_scenario",
    "paper",
    "paper_excited_scenario",
    "paper_noisy_scenario",
    "paper_scenario",
    "plan_run",
    "planned_parameters",
    "practical_fast_adaptation_scenario",
    "practical_sampled_scenario",
    "practical_scenario",
    "random_target_scenario",
    "simulate",
]
