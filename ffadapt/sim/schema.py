"""The run file's schema: every key once, with its shape, unit, meaning and who fills it.

A run is one row per recorded sample, time on axis 0 (``N`` rows, ``n`` arm joints, ``p``
parameters). The keys are filled by three parties:

* ``"loop"`` — the closed loop records them at each row (the Python recorder,
  :class:`ffadapt.sim.recording.Recorder`, and the compiled core's recorder both allocate
  exactly :func:`row_shapes`);
* ``"derived"`` — computed from the recorded rows after the loop, whichever backend made
  them (the clearance of :mod:`ffadapt.robot.collision`, the excitation of
  :mod:`ffadapt.analysis.excitation`);
* ``"run"`` — per-run constants (the true parameters, their names, the metadata).

:mod:`ffadapt.analysis.runfile` validates files against this schema and
``docs/runfiles.md`` shows :func:`schema_table` (a test holds the two equal).
"""

from __future__ import annotations

from dataclasses import dataclass

#: number of parameters in a run file: 10 for the base and 10 for the target
NUM_PARAMS = 20


@dataclass(frozen=True)
class Key:
    """One run-file key.

    Attributes:
        name: the key.
        shape: trailing shape after the ``N`` rows (none for a constant): ints, or ``"n"``
            (arm joints) and ``"p"`` (:data:`NUM_PARAMS`).
        unit: the unit(s), as the table shows them.
        meaning: what it holds.
        source: ``"loop"``, ``"derived"`` or ``"run"`` (module docstring).
        group: the optional group it belongs to (all of a group's keys are present or
            none), None for a key every run file has.
        may_be_nan: NaN marks "not defined" (never ±inf).
    """

    name: str
    shape: tuple[int | str, ...]
    unit: str
    meaning: str
    source: str = "loop"
    group: str | None = None
    may_be_nan: bool = False

    @property
    def per_row(self) -> bool:
        """Whether the key has one entry per row (every key but the run's constants)."""
        return self.source != "run"


#: every key, in the order of a run file
SCHEMA: tuple[Key, ...] = (
    Key("t", (), "s", "time, strictly increasing"),
    Key("base_pose", (7,), "m, -", "base frame in the world: x y z, qx qy qz qw"),
    Key(
        "base_twist",
        (6,),
        "m/s, rad/s",
        "world-aligned linear velocity of the base frame origin, then world angular velocity",
    ),
    Key("phi", ("n",), "rad", "joint positions, URDF order and sign"),
    Key("dphi", ("n",), "rad/s", "joint rates, URDF order and sign"),
    Key("tau", ("n",), "N m", "joint torque applied from t[k] to t[k+1]"),
    Key("ee_pose", (7,), "m, -", "end-effector link frame, as base_pose"),
    Key("ee_twist", (6,), "m/s, rad/s", "end-effector twist, as base_twist"),
    Key("ee_pose_des", (7,), "m, -", "desired end-effector pose"),
    Key("ee_twist_des", (6,), "m/s, rad/s", "desired end-effector twist"),
    Key(
        "a_hat",
        ("p",),
        "kg, kg m, kg m^2",
        "estimated parameters (base, then target; linear form); NaN for a controller that "
        "estimates none",
        may_be_nan=True,
    ),
    Key(
        "lyapunov",
        (),
        "J",
        "the Lyapunov function the exact reading certifies, V = 1/2 s_full^T H s_full + "
        "1/2 ã^T Γ ã (s_full = v_r - v, H the true inertia); NaN where not defined",
        may_be_nan=True,
    ),
    Key(
        "lyapunov_paper",
        (),
        "J",
        "the paper's eq. (15), 1/2 s_q^T H* s_q + 1/2 ã^T Γ ã (H* the reduced inertia of "
        "eq. 6); NaN where not defined",
        may_be_nan=True,
    ),
    Key(
        "clearance",
        (),
        "m",
        "smallest signed distance between the collision shapes of bodies that are not "
        "neighbours in the chain (negative: penetration depth); NaN where the robot has no "
        "collision shapes",
        source="derived",
        may_be_nan=True,
    ),
    Key(
        "excitation",
        (),
        "-",
        "normalised smallest eigenvalue of the regressor's Gram matrix over a trailing "
        "window (ffadapt.analysis.excitation), in [0, 1]; NaN before a full window",
        source="derived",
        may_be_nan=True,
    ),
    Key(
        "momentum",
        (6,),
        "kg m/s, kg m^2/s",
        "world linear momentum, then angular momentum about the world origin",
    ),
    Key(
        "ee_pose_measured",
        (7,),
        "m, -",
        "the end-effector pose the controller measured (sensor model: noise, quantisation, "
        "latency)",
        group="sensors",
    ),
    Key(
        "ee_twist_measured",
        (6,),
        "m/s, rad/s",
        "the end-effector twist the controller measured, world-aligned as ee_twist",
        group="sensors",
    ),
    Key("phi_measured", ("n",), "rad", "the joint angles the controller measured", group="sensors"),
    Key(
        "dphi_measured", ("n",), "rad/s", "the joint rates the controller measured", group="sensors"
    ),
    Key(
        "tau_commanded",
        ("n",),
        "N m",
        "the controller's command; tau is then what the joints apply at t[k] (saturated, "
        "noisy, lagging)",
        group="actuators",
    ),
    Key(
        "a_identified",
        ("p",),
        "kg, kg m, kg m^2",
        "an identifier's own estimate where the torque uses another (e.g. gated and made "
        "consistent); NaN for a controller that identifies only the momentum",
        group="estimator",
        may_be_nan=True,
    ),
    Key(
        "momentum_estimate",
        (6,),
        "kg m/s, kg m^2/s",
        "the estimated world momentum, as momentum; NaN for a controller that does not estimate it",
        group="estimator",
        may_be_nan=True,
    ),
    Key("a_true", ("p",), "kg, kg m, kg m^2", "true parameters", source="run"),
    Key("param_names", ("p",), "-", "names of the parameters (unicode)", source="run"),
    Key("metadata", (), "-", "JSON object (unicode): settings, versions, outcome", source="run"),
)

#: the key of each name
BY_NAME: dict[str, Key] = {k.name: k for k in SCHEMA}
#: the optional groups and their keys
GROUPS: dict[str, tuple[str, ...]] = {}
for _k in SCHEMA:
    if _k.group is not None:
        GROUPS[_k.group] = (*GROUPS.get(_k.group, ()), _k.name)


def resolve(shape: tuple[int | str, ...], n: int, p: int = NUM_PARAMS) -> tuple[int, ...]:
    """A key's trailing shape with ``"n"`` and ``"p"`` replaced by their values."""
    return tuple(n if d == "n" else p if d == "p" else int(d) for d in shape)


def row_shapes(
    n: int, groups: tuple[str, ...] = (), p: int = NUM_PARAMS
) -> dict[str, tuple[int, ...]]:
    """The keys the closed loop records, and each one's shape per row, for a run.

    Args:
        n: number of arm joints.
        groups: the optional groups this run has (``"sensors"``, ``"actuators"``).
        p: number of parameters per row of ``a_hat``.

    Returns:
        ``{key: trailing shape}`` in schema order: every ``"loop"`` key without a group, then
        those of the given groups.
    """
    unknown = set(groups) - set(GROUPS)
    if unknown:
        raise ValueError(f"unknown run-file group(s) {sorted(unknown)}; known: {sorted(GROUPS)}")
    return {
        k.name: resolve(k.shape, n, p)
        for k in SCHEMA
        if k.source == "loop" and (k.group is None or k.group in groups)
    }


def schema_table() -> str:
    """The schema as the Markdown table of ``docs/runfiles.md``."""
    lines = [
        "| key | shape | unit | filled by | meaning |",
        "| --- | --- | --- | --- | --- |",
    ]
    for k in SCHEMA:
        shape = "(" + ", ".join(["N"] * k.per_row + [str(d) for d in k.shape]) + ",)"
        shape = shape.replace(",)", ")") if len(k.shape) + k.per_row > 1 else shape
        if not k.per_row and not k.shape:
            shape = "()"
        where = k.source + (f", group `{k.group}`" if k.group else "")
        lines.append(f"| `{k.name}` | {shape} | {k.unit} | {where} | {k.meaning} |")
    return "\n".join(lines)
