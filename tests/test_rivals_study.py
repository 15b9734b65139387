"""The rivals study's bookkeeping, without simulating: its runs, its scores, its tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ffadapt.exceptions import ConfigError
from ffadapt.scenarios.scenario import RUN_LABELS
from ffadapt.studies import rivals


def _row(label, scale, seed, rms, *, planned="paper", complete=True, whole=None, we=0.3):
    return {
        "label": label, "scale": scale, "planned": planned, "seed": seed, "complete": complete,
        "final_second_rms_position_error": rms, "rms_position_error": whole or rms,
        "final_weighted_parameter_error": we, "identified_weighted_parameter_error": we,
        "saturated_samples": 3,
    }  # fmt: skip


def test_the_study_plans_every_controller_noise_model_and_seed_once():
    specs = rivals.study_specs(options={"acceleration_based": {1.0: {"cutoff": 0.5}}})
    levels = len(rivals.DEFAULT_SCALES) - 1  # "exact" runs one seed
    expected = len(RUN_LABELS) * len(rivals.PLANNED) * (1 + levels * len(rivals.DEFAULT_SEEDS))
    assert len(specs) == expected == 260
    assert len({s.key for s in specs}) == len(specs)  # one identity per run
    assert {s.seed for s in specs if s.scale == "exact"} == {0}
    tuned = [s for s in specs if s.label == "acceleration_based" and s.scale == 1.0]
    assert tuned and all(s.options == {"cutoff": 0.5} for s in tuned)
    assert all(s.options == {} for s in specs if s.label != "acceleration_based")
    # the key depends on the options, so a retuned rival is a new run, never a stale row
    a, b = tuned[0], rivals.RunSpec(**{**tuned[0].__dict__, "options": {"cutoff": 1.0}})
    assert a.key != b.key and a.key == rivals.RunSpec(**tuned[0].__dict__).key
    with pytest.raises(ConfigError, match="labels"):
        rivals.study_specs(labels=["kalman"])


def test_an_effort_scale_is_a_new_run_and_the_default_keeps_the_old_keys():
    """A run's key is its identity in rows.jsonl: at the URDF's limits (scale 1) it is the
    key the study had before the setting existed (this one from the run at commit c8ef26a),
    so a study resumes; any other scale is another run, and its scenario's actuators carry it."""
    spec = rivals.RunSpec("adaptive", "exact", "paper", 0)
    assert spec.key == "4fa0217dc95a167f"
    doubled = rivals.RunSpec("adaptive", "exact", "paper", 0, effort_scale=2.0)
    assert doubled.key != spec.key
    assert rivals._scenario(doubled).actuators.effort_scale == 2.0
    assert {s.effort_scale for s in rivals.study_specs(effort_scale=0.5)} == {0.5}


def test_a_stopped_run_counts_as_infinitely_bad_never_dropped():
    rows = [_row("adaptive", 1.0, s, 0.009) for s in range(4)]
    rows.append(_row("adaptive", 1.0, 4, 0.001, complete=False))
    table = rivals.summarise(rows, "final_second_rms_position_error")
    med, worst = table[("adaptive", "paper", 1.0)]
    assert med == pytest.approx(0.009) and math.isinf(worst)
    # the tuning's score: a setting whose runs stop loses to one whose runs finish worse
    assert rivals._score([_row("x", 1.0, 0, 0.05)]) < rivals._score(
        [_row("x", 1.0, 0, 0.001, complete=False)]
    )
    assert rivals._score([_row("x", 1.0, 0, 0.01, we=0.2)]) < rivals._score(
        [_row("x", 1.0, 0, 0.01, we=0.3)]
    )


def test_the_tables_give_median_and_worst_per_planned_model():
    rows = [_row("adaptive", 1.0, s, 0.009 + 0.001 * s, whole=0.008) for s in range(3)]
    rows += [_row("composite", 1.0, s, 0.002, complete=s > 0) for s in range(3)]
    rows += [_row("adaptive", 2.0, 0, 0.004, planned="above")]
    text = rivals.markdown_tables(rows)
    assert "Planned model `paper`" in text and "Planned model `above`" in text
    assert "| adaptive | 1.0 | 10.00 / 11.00 | 8.00 / 8.00 |" in text
    assert "| composite | 1.0 | 2.00 / stop |" in text and "1 of 3" in text
    assert np.isfinite(rivals.summarise(rows, "saturated_samples")[("composite", "paper", 1.0)][1])
