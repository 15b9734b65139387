"""Benchmark of the closed loop against the Pinocchio floor (``ffadapt bench``).

Everything is timed in one process, the figures that are compared with each other
interleaved (every repetition times each of them once, so that a change of machine load
affects all alike), after a warm-up, as the median over repetitions of the mean over a batch
of calls. What is timed:

* **floors**: the bare Pinocchio calls that cannot be avoided. The controller floor is what
  :meth:`ffadapt.regressor.Regressor.update` asks of Pinocchio for one controller evaluation
  on the known-link model: ``crba``, ``computeCoriolisMatrix`` and, for each uncertain body
  that is not the root, ``getJointJacobian`` and ``getJointJacobianTimeVariation`` (LOCAL;
  they read what ``computeCoriolisMatrix`` left in ``data``). The plant floor is one ``aba``
  on the true model.
* **controller**: one :meth:`~ffadapt.controllers.AdaptiveController.compute` (torque and
  state rate, with the input checks).
* **closed-loop steps**: one iteration of the simulator's loop without recording, i.e. the
  controller at ``t`` and the RK4 step to ``t + dt`` from a fixed state with the time
  advancing (so the trajectory is evaluated as in a run): continuous mode (4 controller
  evaluations, 4 ``aba``) and sampled mode at 1 kHz with ``dt`` = 1 ms (1 controller
  evaluation, 4 ``aba``).
* **real-time factor**: simulated seconds per wall-clock second of :func:`~ffadapt.simulate`
  on the paper scenario, both modes, rows recorded every ``record_dt`` of the scenario
  (10 ms); for sampled mode also with ``simulate``'s default there, a row every sample.
* **scaling**: the same floors, controller and continuous step for synthetic serial arms of
  7, 14 and 28 revolute joints (alternating z and y axes) between the paper's base and target,
  with the exponent ``k`` of ``cost ~ n^k`` fitted by least squares in log-log.

Targets (issue "Performance"): controller <= 2 x its floor; continuous RK4 step <= 1.5 x
(4 x (controller floor + plant floor)); paper scenario sampled at 1 kHz >= 10 x real time.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from .controllers.adaptive import AdaptiveController
from .controllers.base import Measurement, Reference
from .gains import Gains
from .model import FreeFloatingRobot
from .regressor import Regressor
from .simulation import Simulator, simulate
from .trajectory import InclinedCircle

#: the issue's targets: (JSON key, comparison, limit)
TARGETS = (
    ("controller_floor_ratio", "<=", 2.0),
    ("rk4_continuous_floor_ratio", "<=", 1.5),
    ("realtime_factor_sampled_1khz", ">=", 10.0),
)
ARM_SIZES = (7, 14, 28)
SCHEMA_VERSION = 1


@dataclass
class Settings:
    """How long to measure.

    Attributes:
        repeat: repetitions (samples) per timed item; the median is reported.
        sample_time: target duration of one sample [s] (the batch size is calibrated to it).
        sim_duration: simulated time of each real-time-factor run [s].
        sim_repeat: real-time-factor runs per mode (median reported).
        arms: joint counts of the synthetic arms.
    """

    repeat: int = 30
    sample_time: float = 2e-3
    sim_duration: float = 2.0
    sim_repeat: int = 3
    arms: tuple[int, ...] = ARM_SIZES

    @classmethod
    def quick(cls, repeat: int | None = None) -> Settings:
        """A short run for smoke tests (seconds, figures only indicative)."""
        return cls(repeat=3 if repeat is None else repeat, sample_time=2e-4, sim_duration=0.02,
                   sim_repeat=1)  # fmt: skip


# --------------------------------------------------------------------------- timing


def _batch(fn: Callable[[], object], sample_time: float) -> int:
    """Calls per sample so that one sample takes about ``sample_time`` (also a warm-up)."""
    t0 = time.perf_counter()
    fn()
    fn()
    one = max((time.perf_counter() - t0) / 2, 1e-7)
    count = max(1, int(sample_time / one))
    for _ in range(min(count, 200)):  # warm caches and branch predictors
        fn()
    return count


def time_interleaved(
    items: dict[str, Callable[[], object]], settings: Settings
) -> dict[str, dict[str, float]]:
    """Median (and quartiles) of the per-call time [µs] of each callable, sampled in turn."""
    batches = {name: _batch(fn, settings.sample_time) for name, fn in items.items()}
    samples: dict[str, list[float]] = {name: [] for name in items}
    for _ in range(max(1, settings.repeat)):
        for name, fn in items.items():
            n = batches[name]
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            samples[name].append((time.perf_counter() - t0) / n * 1e6)
    out = {}
    for name, s in samples.items():
        q1, med, q3 = np.percentile(s, [25, 50, 75])
        out[name] = {"median_us": float(med), "q1_us": float(q1), "q3_us": float(q3),
                     "samples": len(s), "calls_per_sample": batches[name]}  # fmt: skip
    return out


# --------------------------------------------------------------------------- cases


@dataclass
class Case:
    """One robot with its controller and simulators at a fixed state, for timing."""

    name: str
    robot: FreeFloatingRobot
    regressor: Regressor
    controller: AdaptiveController
    plant: pin.Model
    trajectory: Callable[[float], Reference]
    q: np.ndarray
    v: np.ndarray
    t: float = 0.5  # [s] time of the reference used (inside the trajectory's ramp)

    def floor_calls(self) -> tuple[list[str], Callable[[], None]]:
        """The Pinocchio calls of one controller evaluation, described and as a callable."""
        reg = self.regressor
        m, d = reg.known_model, reg.known_model.createData()
        q, v = self.q, self.v
        moving = [b.joint_id for b in reg.bodies if b.joint_id != 1]
        names = [f"crba (nv={m.nv})", "computeCoriolisMatrix"]
        for jid in moving:
            names += [f"getJointJacobian(joint {jid}, LOCAL)",
                      f"getJointJacobianTimeVariation(joint {jid}, LOCAL)"]  # fmt: skip
        crba, coriolis, getJ, getdJ, LOCAL = (
            pin.crba, pin.computeCoriolisMatrix, pin.getJointJacobian,
            pin.getJointJacobianTimeVariation, pin.LOCAL,
        )  # fmt: skip

        def floor() -> None:
            crba(m, d, q)
            coriolis(m, d, q, v)
            for jid in moving:
                getJ(m, d, jid, LOCAL)
                getdJ(m, d, jid, LOCAL)

        return names, floor

    def items(self, with_sampled: bool = True) -> dict[str, Callable[[], object]]:
        """The callables timed for this case (floors, controller, steps)."""
        _, floor = self.floor_calls()
        pd = self.plant.createData()
        q, v, plant = self.q, self.v, self.plant
        tau = np.zeros(plant.nv)
        ctrl, ref = self.controller, self.trajectory(self.t)
        meas = Measurement(self.t, q, v)
        xc = ctrl.initial_state(meas, ref)
        out: dict[str, Callable[[], object]] = {
            "floor_controller": floor,
            "floor_plant": lambda: pin.aba(plant, pd, q, v, tau),
            "controller": lambda: ctrl.compute(meas, ref, xc),
            "rk4_continuous": self._step(xc, "continuous"),
        }
        if with_sampled:
            out["rk4_sampled_1khz"] = self._step(xc, "sampled")
        return out

    def _step(self, xc: np.ndarray, mode: str) -> Callable[[], object]:
        """One loop iteration of :class:`Simulator` (controller at t, RK4 step to t + dt)
        from a fixed state, the time advancing by dt per call."""
        dt = 1e-3  # [s]
        sim = Simulator(self.robot, self.plant, self.controller, self.trajectory, dt=dt,
                        mode=mode, control_rate=1000.0 if mode == "sampled" else None)  # fmt: skip
        q, v = self.q, self.v
        k = [0]

        def step() -> object:
            t = self.t + k[0] * dt
            k[0] += 1
            out, _ = sim._control(t, q, v, xc)
            if mode == "sampled":
                return sim._rk4_step(t, q, v, xc, out, None)
            return sim._rk4_step(t, q, v, xc, None, out, self.t + k[0] * dt)

        return step


def _case_from_scenario(sc: Any) -> Case:
    q, v = sc.initial_state()
    return Case(sc.name, sc.robot, sc.regressor, sc.controller(adapt=True), sc.plant_model(),
                sc.trajectory(), q, v)  # fmt: skip


def synthetic_arm_urdf(n: int, link_length: float = 0.3) -> str:
    """URDF of the paper's base and target joined by a serial arm of ``n`` revolute joints.

    Joints alternate between the z axis (roll) and the y axis (pitch), one every
    ``link_length`` along z; each link is the paper's (3.3 kg, 0.0056 kg m² per axis); the
    end-effector link ``ee`` is massless and holds the target 0.464 m beyond it.
    """
    box = "1.014 0.926 0.828"
    parts = [
        f'<robot name="arm{n}">',
        '<link name="base"><inertial><origin xyz="0.05 0 0.05"/><mass value="168"/>'
        '<inertia ixx="21.6" ixy="0" ixz="0" iyy="24" iyz="0" izz="26.4"/></inertial>'
        f'<visual><geometry><box size="{box}"/></geometry></visual></link>',
    ]
    parent = "base"
    for j in range(1, n + 1):
        xyz = "0.3 0 0.464" if j == 1 else f"0 0 {link_length}"
        axis = "0 0 1" if j % 2 else "0 1 0"
        parts.append(
            f'<joint name="joint{j}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{j}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit lower="-6.283" upper="6.283" velocity="1.5" effort="50"/></joint>'
            f'<link name="link{j}"><inertial><origin xyz="0 0 {link_length / 2}"/>'
            '<mass value="3.3"/><inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" '
            'izz="0.0056"/></inertial></link>'
        )
        parent = f"link{j}"
    parts += [
        f'<joint name="flange" type="fixed"><parent link="{parent}"/><child link="ee"/>'
        f'<origin xyz="0 0 {link_length}"/></joint><link name="ee"/>',
        '<joint name="grasp" type="fixed"><parent link="ee"/><child link="target"/>'
        '<origin xyz="0 0 0.464"/></joint>',
        '<link name="target"><inertial><origin xyz="0.05 0 -0.05"/><mass value="140"/>'
        '<inertia ixx="18" ixy="0" ixz="0" iyy="20" iyz="0" izz="22"/></inertial>'
        f'<visual><geometry><box size="{box}"/></geometry></visual></link>',
        "</robot>",
    ]
    return "\n".join(parts)


def arm_case(n: int) -> Case:
    """A :class:`Case` for the synthetic arm of ``n`` joints (paper gains, planned model)."""
    from .scenarios import planned_parameters

    robot = FreeFloatingRobot.from_string(synthetic_arm_urdf(n), "ee", target_link="target")
    reg = Regressor(robot)
    a_true = reg.parameters_from_urdf()
    ctrl = AdaptiveController(robot, Gains.practical(n), planned_parameters(a_true), regressor=reg)
    phi = 0.5 * np.sin(1.0 + np.arange(n))  # [rad] away from the straight, singular arm
    q_b = robot.base_configuration(np.array([0.0, 0, 0, 0, 0, 0, 1]), phi)
    q, _ = robot.to_inverted(q_b)
    traj = InclinedCircle(start=q[:3].copy(), quat=q[3:7].copy())
    return Case(
        f"arm{n}",
        robot,
        reg,
        ctrl,
        reg.model_with(a_true),
        traj,
        q,
        np.zeros(robot.inverted_model.nv),
    )


# --------------------------------------------------------------------------- the benchmark


def _realtime_factor(sc: Any, settings: Settings, **options: Any) -> float:
    rtfs = []
    for _ in range(max(1, settings.sim_repeat)):
        r = simulate(sc, duration=settings.sim_duration, **options)
        simulated = r.steps * float(r.metadata["dt"])
        rtfs.append(simulated / r.wall_time if r.wall_time > 0 else math.inf)
    return float(np.median(rtfs))


def machine_info() -> dict[str, object]:
    """CPU model, core count and versions, for the record."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
    }


def _fit_exponent(ns: Sequence[int], costs: Sequence[float]) -> float:
    if len(ns) < 2:
        return math.nan
    return float(np.polyfit(np.log(ns), np.log(costs), 1)[0])


def run_benchmark(
    settings: Settings | None = None, log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Run everything (module docstring) and return the figures as a JSON-ready dict.

    BLAS is limited to one thread throughout, as :meth:`Simulator.run` does (its threads
    only cost time on arrays this small)."""
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_benchmark(Settings() if settings is None else settings, log)


def _run_benchmark(settings: Settings, log: Callable[[str], None] | None) -> dict[str, Any]:
    from . import __version__
    from .scenarios import practical_scenario

    say = log or (lambda msg: None)
    sc = practical_scenario()
    case = _case_from_scenario(sc)
    floor_names, _ = case.floor_calls()
    say("timing the paper scenario's floors, controller and steps ...")
    t = time_interleaved(case.items(), settings)
    fc, fp = t["floor_controller"]["median_us"], t["floor_plant"]["median_us"]
    ctrl, cont = t["controller"]["median_us"], t["rk4_continuous"]["median_us"]
    samp = t["rk4_sampled_1khz"]["median_us"]
    cont_floor = 4.0 * (fc + fp)
    say("real-time factors ...")
    rtf_cont = _realtime_factor(sc, settings, mode="continuous")
    rtf_samp = _realtime_factor(sc, settings, mode="sampled", control_rate=1000.0,
                                record_dt=sc.record_dt)  # fmt: skip
    rtf_samp_every = _realtime_factor(
        sc, Settings(**{**settings.__dict__, "sim_repeat": 1}), mode="sampled", control_rate=1000.0
    )
    arms = []
    for n in settings.arms:
        say(f"timing the synthetic arm of {n} joints ...")
        ta = time_interleaved(arm_case(n).items(with_sampled=False), settings)
        arms.append({"n": n, **{f"{k}_us": v["median_us"] for k, v in ta.items()}})
    ns = [a["n"] for a in arms]
    exponents = {
        key: _fit_exponent(ns, [a[f"{key}_us"] for a in arms])
        for key in ("floor_controller", "floor_plant", "controller", "rk4_continuous")
    }
    results: dict[str, Any] = {
        "schema": SCHEMA_VERSION,
        "controller_floor_ratio": ctrl / fc,
        "rk4_continuous_floor_ratio": cont / cont_floor,
        "realtime_factor_sampled_1khz": rtf_samp,
        "realtime_factor_continuous": rtf_cont,
        "scaling_exponent": exponents["rk4_continuous"],
        "floor_controller_us": fc,
        "floor_controller_calls": floor_names,
        "floor_plant_us": fp,
        "floor_plant_calls": [f"aba (nv={case.plant.nv})"],
        "controller_us": ctrl,
        "rk4_continuous_us": cont,
        "rk4_continuous_floor_us": cont_floor,
        "rk4_sampled_1khz_us": samp,
        "rk4_sampled_1khz_floor_ratio": samp / (fc + 4.0 * fp),
        "realtime_factor_sampled_1khz_record_every_sample": rtf_samp_every,
        "timings": t,
        "arms": arms,
        "scaling_exponents": exponents,
        "machine": machine_info(),
        "settings": {**settings.__dict__, "arms": list(settings.arms)},
        "scenario": {
            "name": sc.name,
            "dt": sc.dt,
            "record_dt": sc.record_dt,
            "reading": sc.reading,
            "gains": sc.gains.name,
        },
        "ffadapt": __version__,
    }
    results["targets"] = {
        key: {"value": results[key], "limit": limit, "comparison": op,
              "met": bool(results[key] <= limit if op == "<=" else results[key] >= limit)}
        for key, op, limit in TARGETS
    }  # fmt: skip
    return results


def format_table(r: dict[str, Any]) -> str:
    """The results as a plain-text table (what ``ffadapt bench`` prints)."""
    fc, fp = r["floor_controller_us"], r["floor_plant_us"]
    tg = r["targets"]

    def verdict(key: str) -> str:
        t = tg[key]
        return f"{t['comparison']} {t['limit']:g}: {'met' if t['met'] else 'MISSED'}"

    m = r["machine"]
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores; python {m['python']}, numpy {m['numpy']}, "
        f"pinocchio {m['pinocchio']}",
        f"paper scenario ({r['scenario']['name']}, reading {r['scenario']['reading']}), "
        "medians of interleaved samples",
        "controller floor = " + " + ".join(r["floor_controller_calls"]),
        "",
        f"{'quantity':<46s} {'time [us]':>10s} {'ratio':>8s}  target",
        f"{'floor: controller (Pinocchio calls above)':<46s} {fc:10.1f}",
        f"{'floor: plant (aba)':<46s} {fp:10.1f}",
        f"{'controller evaluation (torque + rates)':<46s} {r['controller_us']:10.1f} "
        f"{r['controller_floor_ratio']:7.2f}x  {verdict('controller_floor_ratio')}",
        f"{'RK4 step, continuous (4 ctrl + 4 aba)':<46s} {r['rk4_continuous_us']:10.1f} "
        f"{r['rk4_continuous_floor_ratio']:7.2f}x  {verdict('rk4_continuous_floor_ratio')} "
        f"(of 4 x floors = {r['rk4_continuous_floor_us']:.1f} us)",
        f"{'RK4 step, sampled 1 kHz (1 ctrl + 4 aba)':<46s} {r['rk4_sampled_1khz_us']:10.1f} "
        f"{r['rk4_sampled_1khz_floor_ratio']:7.2f}x  (of ctrl floor + 4 aba)",
        "",
        f"{'real-time factor, continuous (dt 1 ms)':<46s} {r['realtime_factor_continuous']:10.2f}",
        f"{'real-time factor, sampled 1 kHz':<46s} {r['realtime_factor_sampled_1khz']:10.2f}  "
        f"{'':8s}{verdict('realtime_factor_sampled_1khz')}",
        f"{'  (a row every sample, simulate default)':<46s} "
        f"{r['realtime_factor_sampled_1khz_record_every_sample']:10.2f}",
        "",
        f"{'joints':>6s} {'floor ctrl':>11s} {'floor aba':>10s} {'controller':>11s} "
        f"{'RK4 cont.':>10s}   [us]",
    ]
    for a in r["arms"]:
        lines.append(f"{a['n']:6d} {a['floor_controller_us']:11.1f} {a['floor_plant_us']:10.1f} "
                     f"{a['controller_us']:11.1f} {a['rk4_continuous_us']:10.1f}")  # fmt: skip
    e = r["scaling_exponents"]
    lines.append(f"{'n^k':>6s} {e['floor_controller']:11.2f} {e['floor_plant']:10.2f} "
                 f"{e['controller']:11.2f} {e['rk4_continuous']:10.2f}   (fitted k)")  # fmt: skip
    return "\n".join(lines)
