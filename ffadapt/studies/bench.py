"""Benchmark of the closed loop against the Pinocchio floor (``ffadapt bench``).

Everything is timed in one process, the figures that are compared with each other
interleaved (every repetition times each of them once, so that a change of machine load
affects all alike), after a warm-up, as the median over repetitions of the mean over a batch
of calls. What is timed:

* **floors**: the bare Pinocchio calls that cannot be avoided. The controller floor is what
  :meth:`ffadapt.dynamics.Regressor.update` asks of Pinocchio for one controller evaluation
  on the known-link model: ``crba``, ``computeCoriolisMatrix`` and, for each uncertain body
  that is not the root, ``getJointJacobian`` and ``getJointJacobianTimeVariation`` (LOCAL;
  they read what ``computeCoriolisMatrix`` left in ``data``). The plant floor is one ``aba``
  on the true model.
* **controller**: one :meth:`~ffadapt.control.AdaptiveController.compute` (torque and
  state rate, with the input checks).
* **closed-loop steps**: one iteration of the simulator's loop without recording, i.e. the
  controller at ``t`` and the RK4 step to ``t + dt`` from a fixed state with the time
  advancing (so the trajectory is evaluated as in a run): continuous mode (4 controller
  evaluations, 4 ``aba``) and sampled mode at 1 kHz with ``dt`` = 1 ms (1 controller
  evaluation, 4 ``aba``).
* **real-time factor**: simulated seconds per wall-clock second of :func:`~ffadapt.simulate`
  on the paper scenario, both modes, rows recorded every ``record_dt`` of the scenario
  (10 ms); for sampled mode also with ``simulate``'s default there, a row every sample.
  The same for a user's controller written in Python (the README's
  :class:`~ffadapt.studies.bench_cases.JointPD`, on the backend's plant: the compiled one
  calls it back), for ``paper-noisy``'s adaptive run (a servicer's sensors and navigation
  filter, saturating actuators; rows every ``record_dt`` of the scenario, and also a row
  every sample) and for its acceleration-based rival (a Python controller), whose
  evaluation is also timed alone.
* **dynamics**: the quantities of :func:`~ffadapt.dynamics.compute_dynamics` from Python
  (:class:`~ffadapt.dynamics.CompiledDynamics` on the compiled backend) against their
  Pinocchio calls (``crba``, ``computeCoriolisMatrix``, the base frame's Jacobian; in a C++
  loop for the compiled backend).
* **scaling**: the same floors, controller and continuous step for synthetic serial arms of
  7, 14 and 28 revolute joints (alternating z and y axes) between the paper's base and target,
  with the exponent ``k`` of ``cost ~ n^k`` fitted by least squares in log-log.

Both backends are measured (``--backend`` selects one): the compiled core
(:mod:`ffadapt.sim.compiled`) with its floors timed in a C++ loop in the same run (the same
Pinocchio calls, no Python in between), and the Python reference with its floors timed from
Python. The compiled figures are the JSON's top-level keys, the Python ones the same keys
under ``"python"``.

Targets, for the compiled backend: controller <= 1.5 x
its floor; continuous RK4 step <= 1.3 x (4 x (controller floor + plant floor)); real time x 20
continuous and x 40 sampled at 1 kHz; the user's Python controller x 10 continuous and x 30
sampled; ``paper-noisy`` x 40; the dynamics <= 2 x their floor. The Python reference keeps
its earlier targets (2 x, 1.5 x, x 10 sampled).
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from ..control.controller import Controller
from ..control.signals import Measurement
from ..scenarios.catalog import get_scenario
from ..scenarios.run import simulate
from .bench_cases import Case, JointPD, _case_from_scenario, arm_case

#: the compiled backend's targets: (JSON key, comparison, limit)
TARGETS = (
    ("controller_floor_ratio", "<=", 1.5),
    ("rk4_continuous_floor_ratio", "<=", 1.3),
    ("realtime_factor_continuous", ">=", 20.0),
    ("realtime_factor_sampled_1khz", ">=", 40.0),
    ("user_controller_realtime_factor_continuous", ">=", 10.0),
    ("user_controller_realtime_factor_sampled_1khz", ">=", 30.0),
    ("noisy_realtime_factor_sampled_1khz", ">=", 40.0),
    ("compute_dynamics_floor_ratio", "<=", 2.0),
)
#: the Python reference's targets (those of the pure-Python hot path)
PYTHON_TARGETS = (
    ("controller_floor_ratio", "<=", 2.0),
    ("rk4_continuous_floor_ratio", "<=", 1.5),
    ("realtime_factor_sampled_1khz", ">=", 10.0),
)
BACKENDS = ("compiled", "python")
ARM_SIZES = (7, 14, 28)
#: the most samples per timed item (30 by default: a thousand take minutes per item)
MAX_REPEAT = 1000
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

    def __post_init__(self) -> None:
        """Refuse settings that would measure nothing or never end.

        Raises:
            ConfigError: naming the setting (at most :data:`MAX_REPEAT` samples, a sample
                of at most 1 s, runs of at most 100 s, arms of 1 to 100 joints).
        """
        from ..exceptions import ConfigError
        from ..validation import finite_real, whole

        self.repeat = whole(self.repeat, "--repeat", low=1, high=MAX_REPEAT)
        self.sim_repeat = whole(self.sim_repeat, "sim_repeat", low=1, high=MAX_REPEAT)
        for name, high in (("sample_time", 1.0), ("sim_duration", 100.0)):
            value = finite_real(getattr(self, name), name, positive=True)
            if value > high:
                raise ConfigError(f"{name} = {value:g} s: at most {high:g} s")
            setattr(self, name, value)
        if not isinstance(self.arms, (tuple, list)) or not self.arms:
            raise ConfigError(f"arms = {self.arms!r}: expected joint counts")
        self.arms = tuple(whole(n, "arms", low=1, high=100) for n in self.arms)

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


def _quartiles(
    samples: dict[str, list[float]], batches: dict[str, int]
) -> dict[str, dict[str, float]]:
    """Per item: median and quartiles of its samples [us], their number and batch size."""
    out = {}
    for name, s in samples.items():
        q1, med, q3 = np.percentile(s, [25, 50, 75])
        out[name] = {"median_us": float(med), "q1_us": float(q1), "q3_us": float(q3),
                     "samples": len(s), "calls_per_sample": batches[name]}  # fmt: skip
    return out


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
    return _quartiles(samples, batches)


# --------------------------------------------------------------------------- cases


def _realtime_factor(
    sc: Any,
    settings: Settings,
    controller: Callable[[], Controller] | None = None,
    **options: Any,
) -> float:
    """Median real-time factor of ``simulate`` (a new ``controller()`` per run, if given)."""
    rtfs = []
    for _ in range(max(1, settings.sim_repeat)):
        ctrl = None if controller is None else controller()
        r = simulate(sc, duration=settings.sim_duration, controller=ctrl, **options)
        dt = cast(float, r.metadata["dt"])  # simulate() records the step it ran with
        simulated = r.steps * float(dt)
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


def _fit_exponent(ns: Sequence[float], costs: Sequence[float]) -> float:
    if len(ns) < 2:
        return math.nan
    return float(np.polyfit(np.log(ns), np.log(costs), 1)[0])


def run_benchmark(
    settings: Settings | None = None,
    log: Callable[[str], None] | None = None,
    backend: str = "auto",
) -> dict[str, Any]:
    """Run everything (module docstring) and return the figures as a JSON-ready dict.

    ``backend``: ``"auto"`` measures both backends where the core is built (the Python one
    only otherwise), ``"compiled"`` or ``"python"`` one of them. The top-level figures are
    the compiled backend's if it was measured, else the Python one's; ``"python"`` holds the
    Python figures whenever they were measured.

    BLAS is limited to one thread throughout, as :meth:`Simulator.run` does (its threads
    only cost time on arrays this small).
    """
    from ..exceptions import ConfigError
    from ..sim import compiled

    if backend not in ("auto", *BACKENDS):
        raise ConfigError(f"backend {backend!r} is not one of ('auto', 'compiled', 'python')")
    if backend == "compiled":
        compiled.core()  # BackendUnavailable, saying how to build it
    if backend == "auto":
        backends = BACKENDS if compiled.is_available() else ("python",)
    else:
        backends = (backend,)
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_benchmark(Settings() if settings is None else settings, log, backends)


def _measure(
    backend: str, sc: Any, case: Case, settings: Settings, say: Callable[[str], None]
) -> dict[str, Any]:
    """The figures of one backend: timings of the case, real-time factors, scaling."""
    say(f"[{backend}] timing the scenario's floors, controller and steps ...")
    if backend == "python":
        t = time_interleaved(case.items(), settings)
    else:
        t = time_interleaved_compiled(compiled_items(case), settings)
    fc, fp = t["floor_controller"]["median_us"], t["floor_plant"]["median_us"]
    ctrl, cont = t["controller"]["median_us"], t["rk4_continuous"]["median_us"]
    samp = t["rk4_sampled_1khz"]["median_us"]
    cont_floor = 4.0 * (fc + fp)
    say(f"[{backend}] real-time factors ...")
    rtf: dict[str, Any] = {"backend": backend}
    rtf_cont = _realtime_factor(sc, settings, mode="continuous", **rtf)
    rtf_samp = _realtime_factor(sc, settings, mode="sampled", control_rate=1000.0,
                                record_dt=sc.record_dt, **rtf)  # fmt: skip
    rtf_samp_every = _realtime_factor(
        sc, Settings(**{**settings.__dict__, "sim_repeat": 1}), mode="sampled",
        control_rate=1000.0, **rtf,
    )  # fmt: skip
    say(f"[{backend}] a user's Python controller, paper-noisy, the acceleration-based rival ...")
    pd: dict[str, Any] = {"controller": lambda: JointPD(sc.robot, sc.phi0), **rtf}
    user_cont = _realtime_factor(sc, settings, mode="continuous", **pd)
    user_samp = _realtime_factor(sc, settings, mode="sampled", control_rate=1000.0,
                                 record_dt=sc.record_dt, **pd)  # fmt: skip
    noisy = get_scenario("paper-noisy")
    noisy_rtf = _realtime_factor(noisy, settings, record_dt=noisy.record_dt, **rtf)
    noisy_every = _realtime_factor(noisy, Settings(**{**settings.__dict__, "sim_repeat": 1}), **rtf)
    rival = _rival_timing(noisy, settings)
    rival_rtf = _realtime_factor(
        noisy, settings, controller=lambda: noisy.make_controller("acceleration_based"),
        record_dt=noisy.record_dt, **rtf,
    )  # fmt: skip
    dyn = _dynamics_timing(backend, case, settings)
    say(f"[{backend}] the physical-consistency projection ...")
    proj = _projection_timing(backend, settings)
    arms = []
    for n in settings.arms:
        say(f"[{backend}] timing the synthetic arm of {n} joints ...")
        arm = arm_case(n)
        if backend == "python":
            ta = time_interleaved(arm.items(with_sampled=False), settings)
        else:
            ta = time_interleaved_compiled(compiled_items(arm, with_sampled=False), settings)
        arms.append({"n": n, **{f"{k}_us": v["median_us"] for k, v in ta.items()}})
    ns = [a["n"] for a in arms]
    exponents = {
        key: _fit_exponent(ns, [a[f"{key}_us"] for a in arms])
        for key in ("floor_controller", "floor_plant", "controller", "rk4_continuous")
    }
    floor_names, _ = case.floor_calls()
    out: dict[str, Any] = {
        "backend": backend,
        "controller_floor_ratio": ctrl / fc,
        "rk4_continuous_floor_ratio": cont / cont_floor,
        "realtime_factor_sampled_1khz": rtf_samp,
        "realtime_factor_continuous": rtf_cont,
        "scaling_exponent": exponents["rk4_continuous"],
        "floor_controller_us": fc,
        "floor_controller_calls": floor_names,
        "floor_timed_in": "C++ loop" if backend == "compiled" else "Python loop",
        "floor_plant_us": fp,
        "floor_plant_calls": [f"aba (nv={case.plant.nv})"],
        "controller_us": ctrl,
        "rk4_continuous_us": cont,
        "rk4_continuous_floor_us": cont_floor,
        "rk4_sampled_1khz_us": samp,
        "rk4_sampled_1khz_floor_ratio": samp / (fc + 4.0 * fp),
        "realtime_factor_sampled_1khz_record_every_sample": rtf_samp_every,
        "user_controller_realtime_factor_continuous": user_cont,
        "user_controller_realtime_factor_sampled_1khz": user_samp,
        "noisy_realtime_factor_sampled_1khz": noisy_rtf,
        "noisy_realtime_factor_sampled_1khz_record_every_sample": noisy_every,
        "acceleration_based_realtime_factor_sampled_1khz": rival_rtf,
        "acceleration_based_controller_us": rival,
        "compute_dynamics_floor_ratio": dyn["compute_dynamics_us"]
        / dyn["compute_dynamics_floor_us"],
        **dyn,
        **proj,
        "timings": t,
        "arms": arms,
        "scaling_exponents": exponents,
    }
    targets = TARGETS if backend == "compiled" else PYTHON_TARGETS
    out["targets"] = {
        key: {"value": out[key], "limit": limit, "comparison": op,
              "met": bool(out[key] <= limit if op == "<=" else out[key] >= limit)}
        for key, op, limit in targets
    }  # fmt: skip
    return out


def _rival_timing(noisy: Any, settings: Settings) -> float:
    """One evaluation of the acceleration-based rival [us], from Python, at ``paper-noisy``'s start.

    The same on either backend: the controller is Python.
    """
    ctrl = noisy.make_controller("acceleration_based")
    q, v = noisy.initial_state()
    ref = noisy.trajectory()(0.5)
    meas = Measurement(0.5, q, v)
    x = ctrl.initial_state(meas, ref)
    t = time_interleaved({"rival": lambda: ctrl.compute(meas, ref, x)}, settings)
    return float(t["rival"]["median_us"])


def projection_problems(count: int = 4, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Projections as hard as the rivals' (:mod:`ffadapt.dynamics.consistency`): two bodies.

    Metrics over 8 decades (the identifiers' information matrices span 1e7 and more), each
    body's ``J`` with eigenvalues drawn in [-60, 80] (up to three negative: the projection
    lands on a face where ``J`` loses ranks, where cutting planes need ~150 cuts).
    """
    from ..dynamics.consistency import parameters_from_pseudo_inertia

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        Q = np.linalg.qr(rng.normal(size=(20, 20)))[0]
        G = Q @ np.diag(10.0 ** rng.uniform(-4.0, 4.0, 20)) @ Q.T
        x = np.concatenate(
            [
                parameters_from_pseudo_inertia(U @ np.diag(rng.uniform(-60.0, 80.0, 4)) @ U.T)
                for U in (np.linalg.qr(rng.normal(size=(4, 4)))[0] for _ in range(2))
            ]
        )
        out.append((x, G))
    return out


def _projection_timing(backend: str, settings: Settings) -> dict[str, Any]:
    """One projection [us] by the interior-point method of ``backend`` and by cutting planes.

    Medians over :func:`projection_problems` (each sample projects all of them); the cutting
    planes (Python, ~70 ms a projection) with at most five samples.
    """
    from ..dynamics.consistency import project_consistent

    problems = projection_problems()
    steps = [project_consistent(x, G, backend=backend).newton_steps for x, G in problems]

    def run(method: str) -> Callable[[], None]:
        def f() -> None:
            for x, G in problems:
                project_consistent(x, G, method=method, backend=backend)

        return f

    ip = time_interleaved({"ip": run("interior-point")}, settings)["ip"]["median_us"]
    few = Settings(**{**settings.__dict__, "repeat": min(settings.repeat, 5)})
    cuts = time_interleaved({"cuts": run("cuts")}, few)["cuts"]["median_us"]
    return {
        "projection_us": float(ip) / len(problems),
        "projection_newton_steps": float(np.mean(steps)),
        "projection_cuts_us": float(cuts) / len(problems),
    }


def _dynamics_timing(backend: str, case: Case, settings: Settings) -> dict[str, Any]:
    """compute_dynamics' quantities from Python [us] and their Pinocchio floor [us].

    Compiled: :class:`~ffadapt.dynamics.CompiledDynamics` from Python, the floor
    (``crba``, ``computeCoriolisMatrix``, ``getFrameJacobian``) in a C++ loop. Python:
    :func:`~ffadapt.dynamics.compute_dynamics` and its Pinocchio calls from Python.
    """
    from ..dynamics import CompiledDynamics, compute_dynamics

    robot, q = case.robot, case.q
    v = case.v + 0.1  # [rad/s, m/s] a moving state: the Coriolis matrix is not zero
    m, d = robot.inverted_model, robot.inverted_model.createData()
    fid = m.getFrameId(robot.base_link)
    if backend == "compiled":
        dyn = CompiledDynamics(robot)
        calls = ["crba", "computeCoriolisMatrix", "getFrameJacobian (LOCAL)"]
        t = time_interleaved({"compute_dynamics": lambda: dyn(q, v)}, settings)
        floor = time_interleaved_compiled({"floor": lambda n: dyn.time_floor(q, v, n)}, settings)[
            "floor"
        ]["median_us"]
    else:
        calls = ["crba", "computeCoriolisMatrix", "computeJointJacobians",
                 "getFrameJacobian (LOCAL)"]  # fmt: skip

        def pinocchio_calls() -> None:
            pin.crba(m, d, q)
            pin.computeCoriolisMatrix(m, d, q, v)
            pin.computeJointJacobians(m, d, q)
            pin.getFrameJacobian(m, d, fid, pin.LOCAL)

        t = time_interleaved(
            {"compute_dynamics": lambda: compute_dynamics(robot, q, v), "floor": pinocchio_calls},
            settings,
        )
        floor = t["floor"]["median_us"]
    return {
        "compute_dynamics_us": float(t["compute_dynamics"]["median_us"]),
        "compute_dynamics_floor_us": float(floor),
        "compute_dynamics_floor_calls": calls,
    }


def compiled_items(case: Case, with_sampled: bool = True) -> dict[str, Callable[[int], float]]:
    """The timers of the compiled backend, one per item of :meth:`Case.items`.

    ``timer(calls)`` runs ``calls`` calls in a C++ loop and returns the time of one [s] (no
    Python call is timed).
    """
    from ..dynamics.compiled import make_regressor
    from ..sim.compiled import CompiledSimulator, make_controller, make_plant
    from ..sim.settings import RunSettings

    q, v, t = case.q, case.v, case.t
    reg = make_regressor(case.regressor)
    plant = make_plant(case.robot, case.plant)
    ctrl = make_controller(case.controller)
    ref = case.trajectory(t)
    xc = ctrl.initial_state(q, v, ref.pose, ref.twist, ref.accel)
    tau = np.zeros(case.robot.n)
    sims = {
        mode: CompiledSimulator(case.robot, case.plant, case.controller, case.trajectory,
                                RunSettings(dt=1e-3, duration=1e-3, mode=mode,
                                            control_rate=1000.0 if mode == "sampled" else None),
                                ).core_simulator
        for mode in (("continuous", "sampled") if with_sampled else ("continuous",))
    }  # fmt: skip
    out: dict[str, Callable[[int], float]] = {
        "floor_controller": lambda n: reg.time_floor(q, v, n),
        "floor_plant": lambda n: plant.time_aba(q, v, tau, n),
        "controller": lambda n: ctrl.time_compute(q, v, ref.pose, ref.twist, ref.accel, xc, n),
        "rk4_continuous": lambda n: sims["continuous"].time_step(q, v, xc, t, n),
    }
    if with_sampled:
        out["rk4_sampled_1khz"] = lambda n: sims["sampled"].time_step(q, v, xc, t, n)
    return out


def time_interleaved_compiled(
    timers: dict[str, Callable[[int], float]], settings: Settings
) -> dict[str, dict[str, float]]:
    """:func:`time_interleaved` for C++ timers (``timer(calls)`` -> seconds per call)."""
    batches = {}
    for name, timer in timers.items():
        one = max(timer(20), 1e-9)  # also the warm-up
        batches[name] = max(1, int(settings.sample_time / one))
    samples: dict[str, list[float]] = {name: [] for name in timers}
    for _ in range(max(1, settings.repeat)):
        for name, timer in timers.items():
            samples[name].append(timer(batches[name]) * 1e6)
    return _quartiles(samples, batches)


def _run_benchmark(
    settings: Settings, log: Callable[[str], None] | None, backends: Sequence[str]
) -> dict[str, Any]:
    from .._version import __version__
    from ..scenarios.catalog import practical_scenario

    say = log or (lambda msg: None)
    sc = practical_scenario()
    case = _case_from_scenario(sc)
    figures = {b: _measure(b, sc, case, settings, say) for b in backends}
    results: dict[str, Any] = {"schema": SCHEMA_VERSION, **figures[backends[0]]}
    if "python" in figures and backends[0] != "python":
        results["python"] = figures["python"]
    results.update({
        "backends": list(backends),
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
    })  # fmt: skip
    return results


def format_table(r: dict[str, Any]) -> str:
    """The results as a plain-text table (what ``ffadapt bench`` prints).

    The table has one column per backend measured.
    """
    columns = [r] + ([r["python"]] if "python" in r else [])
    names = [c["backend"] for c in columns]

    def row(label: str, key: str, fmt: str = "10.1f", suffix: str = "") -> str:
        return f"{label:<44s}" + "".join(f" {c[key]:{fmt}}{suffix}" for c in columns)

    def verdicts(key: str) -> str:
        parts = []
        for c in columns:
            t = c["targets"].get(key)
            if t:
                met = "met" if t["met"] else "MISSED"
                parts.append(f"{c['backend']} {t['comparison']} {t['limit']:g}: {met}")
        return "   " + "; ".join(parts) if parts else ""

    m = r["machine"]
    head = f"{'quantity':<44s}" + "".join(f" {n:>10s}" for n in names)
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores; python {m['python']}, numpy {m['numpy']}, "
        f"pinocchio {m['pinocchio']}",
        f"scenario {r['scenario']['name']} (reading {r['scenario']['reading']}), medians of "
        "interleaved samples; compiled floors timed in a C++ loop, Python's from Python",
        "controller floor = " + " + ".join(r["floor_controller_calls"]),
        "",
        head + "   [us]",
        row("floor: controller (Pinocchio calls above)", "floor_controller_us"),
        row("floor: plant (aba)", "floor_plant_us"),
        row("controller evaluation (torque + rates)", "controller_us"),
        row("RK4 step, continuous (4 ctrl + 4 aba)", "rk4_continuous_us"),
        row("  of 4 x (ctrl floor + aba floor)", "rk4_continuous_floor_us"),
        row("RK4 step, sampled 1 kHz (1 ctrl + 4 aba)", "rk4_sampled_1khz_us"),
        "",
        head + "   [ratio, x real time]",
        row("controller / its floor", "controller_floor_ratio", "10.2f")
        + verdicts("controller_floor_ratio"),
        row("RK4 continuous / 4 x floors", "rk4_continuous_floor_ratio", "10.2f")
        + verdicts("rk4_continuous_floor_ratio"),
        row("sampled step / (ctrl floor + 4 aba)", "rk4_sampled_1khz_floor_ratio", "10.2f"),
        row("real-time factor, continuous (dt 1 ms)", "realtime_factor_continuous", "10.2f")
        + verdicts("realtime_factor_continuous"),
        row("real-time factor, sampled 1 kHz", "realtime_factor_sampled_1khz", "10.2f")
        + verdicts("realtime_factor_sampled_1khz"),
        row(
            "  (a row every sample, simulate default)",
            "realtime_factor_sampled_1khz_record_every_sample",
            "10.2f",
        ),
        row("user's Python controller (README), continuous",
            "user_controller_realtime_factor_continuous", "10.2f")
        + verdicts("user_controller_realtime_factor_continuous"),
        row("user's Python controller (README), sampled",
            "user_controller_realtime_factor_sampled_1khz", "10.2f")
        + verdicts("user_controller_realtime_factor_sampled_1khz"),
        row("paper-noisy adaptive (sensors, actuators)", "noisy_realtime_factor_sampled_1khz",
            "10.2f")
        + verdicts("noisy_realtime_factor_sampled_1khz"),
        row("  (a row every sample, simulate default)",
            "noisy_realtime_factor_sampled_1khz_record_every_sample", "10.2f"),
        row("paper-noisy acceleration-based (Python)",
            "acceleration_based_realtime_factor_sampled_1khz", "10.2f"),
        row("compute_dynamics / its Pinocchio calls", "compute_dynamics_floor_ratio", "10.2f")
        + verdicts("compute_dynamics_floor_ratio"),
        "",
        head + "   [us]",
        row("compute_dynamics quantities, from Python", "compute_dynamics_us"),
        row("  their Pinocchio calls", "compute_dynamics_floor_us"),
        row("acceleration-based rival, one evaluation", "acceleration_based_controller_us"),
        row("consistency projection, interior point", "projection_us"),
        row("  the same, cutting planes (Python)", "projection_cuts_us"),
    ]  # fmt: skip
    for c in columns:
        lines += [
            "",
            f"[{c['backend']}] {'joints':>6s} {'floor ctrl':>11s} {'floor aba':>10s} "
            f"{'controller':>11s} {'RK4 cont.':>10s}   [us]",
        ]
        pad = " " * (len(c["backend"]) + 3)
        for a in c["arms"]:
            lines.append(f"{pad}{a['n']:6d} {a['floor_controller_us']:11.1f} "
                         f"{a['floor_plant_us']:10.1f} {a['controller_us']:11.1f} "
                         f"{a['rk4_continuous_us']:10.1f}")  # fmt: skip
        e = c["scaling_exponents"]
        lines.append(f"{pad}{'n^k':>6s} {e['floor_controller']:11.2f} "
                     f"{e['floor_plant']:10.2f} {e['controller']:11.2f} "
                     f"{e['rk4_continuous']:10.2f}   (fitted k)")  # fmt: skip
    return "\n".join(lines)
