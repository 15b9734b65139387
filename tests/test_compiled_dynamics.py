"""The compiled dynamics and regressor (:mod:`ffadapt.dynamics.compiled`) against the Python
reference: identical to round-off, 1e-12 of each quantity's scale (products and one 6x6
solve of entries up to ~1e3), at random states of the paper's chaser and the Panda chaser.
Skips, with the reason, where the core is not built.
"""

from __future__ import annotations

import numpy as np
import pytest

from ffadapt.dynamics import CompiledDynamics, CompiledRegressor, Regressor, compute_dynamics
from ffadapt.exceptions import ModelError, StateError
from ffadapt.sim import compiled

pytestmark = pytest.mark.skipif(
    not compiled.is_available(), reason=compiled.unavailable_reason() or "core not built"
)

RTOL = 1e-12  # of the largest entry of each quantity (or 1)
FIELDS = ("H", "H_e", "H_em", "H_m", "C", "c_e", "c_em", "c_me", "c_m", "J_star_e", "L_e",
          "H_star", "c_star", "J_b", "J_star_b")  # fmt: skip


def _close(a, b, what, scale=None) -> None:
    scale = max(1.0, np.abs(b).max()) if scale is None else scale
    np.testing.assert_allclose(a, b, rtol=0, atol=RTOL * scale, err_msg=what)


def _states(robot, rng, count=5):
    for _ in range(count):
        yield robot.to_inverted(*robot.random_state(rng, velocity_scale=0.5))


@pytest.mark.parametrize("name", ["paper", "panda"])
def test_compiled_dynamics_are_compute_dynamics(name, paper_chaser, panda_chaser, rng) -> None:
    robot = paper_chaser if name == "paper" else panda_chaser
    dyn = CompiledDynamics(robot)
    for q, v in _states(robot, rng):
        ref = compute_dynamics(robot, q, v)
        got = dyn(q, v)
        for field in FIELDS:
            _close(getattr(got, field), getattr(ref, field), field)
        # c* is a difference of terms larger than itself: its scale is theirs
        terms = np.abs(ref.c_m @ v[6:]).max() + np.abs(ref.c_me @ v[:6]).max()
        _close(got.c_star, ref.c_star, "c_star", max(1.0, terms))


def test_compiled_dynamics_of_another_model(paper_chaser, rng) -> None:
    """``model``: the same structure with other inertias (an estimated model)."""
    reg = Regressor(paper_chaser)
    model = reg.model_with(0.7 * reg.parameters_from_urdf())
    dyn = CompiledDynamics(paper_chaser, model)
    q, v = next(_states(paper_chaser, rng))
    ref = compute_dynamics(paper_chaser, q, v, model=model)
    _close(dyn(q, v).H, ref.H, "H")
    other = paper_chaser.inverted_model_without((paper_chaser.base_link,))
    other.names[2] = "renamed"
    with pytest.raises(ModelError, match="does not have the kinematics"):
        CompiledDynamics(paper_chaser, other)


def test_one_dynamics_refreshed_read_only(paper_chaser, rng) -> None:
    """Each call returns the evaluator's one Dynamics, its arrays read-only views."""
    dyn = CompiledDynamics(paper_chaser)
    (q1, v1), (q2, v2) = list(_states(paper_chaser, rng, 2))
    first = dyn(q1, v1)
    H1 = first.H.copy()
    assert dyn(q2, v2) is first and not np.array_equal(first.H, H1)
    assert np.shares_memory(first.H_em, first.H)
    with pytest.raises(ValueError, match="read-only"):
        first.H_em[0, 0] = 1.0


@pytest.mark.parametrize(
    ("q_size", "bad", "message"),
    [(3, None, r"^q: shape \(3,\) but expected \(14,\)$"), (14, "nan", "^q: non-finite entry$")],
)
def test_bad_states_are_the_python_state_errors(paper_chaser, q_size, bad, message) -> None:
    dyn = CompiledDynamics(paper_chaser)
    q = np.zeros(q_size)
    if bad:
        q[0] = np.nan
    with pytest.raises(StateError, match=message):
        dyn(q, np.zeros(13))


@pytest.mark.parametrize("name", ["paper", "panda"])
def test_compiled_regressor_is_the_regressor(name, paper_chaser, panda_chaser, rng) -> None:
    """Every evaluation of the Python Regressor, in the controller's order."""
    robot = paper_chaser if name == "paper" else panda_chaser
    py = Regressor(robot)
    cr = CompiledRegressor(py)
    assert (cr.n_params, cr.nv, cr.links) == (py.n_params, py.nv, py.links)
    for q, v in _states(robot, rng):
        v_r, a_r, a, u = (rng.normal(size=k) for k in (py.nv, py.nv, py.n_params, py.nv))
        for reg in (py, cr):
            reg.update(q, v)
        _close(cr.H_known, py.H_known, "H_known")
        _close(cr.C_known, py.C_known, "C_known")
        W, Y = py.regressor(v_r, a_r)
        Wc, Yc = cr.regressor(v_r, a_r)
        _close(Wc, W, "W")
        _close(Yc, Y, "Yfull")
        for reg in (py, cr):
            reg.set_reference_velocity(v_r)
            reg.set_reference_acceleration(a_r)
        _close(cr.effort(a), py.effort(a), "effort")
        _close(cr.regressor_transpose(u), py.regressor_transpose(u), "regressor_transpose")
        _close(cr.inertia(a), py.inertia(a), "inertia")
    np.testing.assert_array_equal(cr.parameters_from_urdf(), py.parameters_from_urdf())
