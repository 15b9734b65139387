"""Monte Carlo robustness sweeps: random targets and base errors, with and without adaptation.

A sweep of ``n`` draws, each simulated twice (``adapt=True`` and ``adapt=False``)::

    config = load_config()                        # ffadapt/data/sweep_default.toml
    result = run_sweep(config, 200, "runs/sweep")  # all cores; or scheduler="tcp://host:8786"
    print(result.summary)

* **Draws** (:func:`make_draw`): draw ``i`` is sampled from its own generator,
  ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` (the ``i``-th child of
  ``SeedSequence(seed).spawn(n)``), so a draw depends on the seed and its index only: not on
  ``n``, the number of workers or the order in which they finish. Growing ``n`` in the same
  output directory extends a sweep.
* **Evaluation** (:func:`evaluate_draw`, in a worker): an *evaluator* ``evaluate(draw,
  adapt, config)`` runs one simulation and returns an object with ``metrics``, ``complete``
  and ``message`` (a :class:`RunOutcome`, or a ``SimulationResult``). The default
  :func:`simulate_draw` runs :func:`ffadapt.simulation.simulate` on the scenario with the
  draw's parameters (:func:`draw_parameters`). An exception, an incomplete run or a
  non-finite error is recorded as a *diverged* row with its message, never stops the sweep.
* **Backends** (:class:`Backend`): a local ``ProcessPoolExecutor`` ('spawn' context, one
  process per core) or a Dask ``distributed`` cluster (``"local"`` for a ``LocalCluster``,
  ``"tcp://HOST:PORT"`` for a running scheduler). Same tasks, same rows.
* **Output directory** (:class:`SweepDirectory`): ``config.toml`` (the resolved
  configuration), ``parts/draw_NNNNNN.json`` (one file per finished draw, written by the
  driver as results arrive, atomically), then ``sweep.parquet`` (and ``sweep.csv``) sorted by
  draw and the plots. A restart redoes only the draws without a part; a restart with another
  configuration is refused unless ``force``.

Rows (:data:`DRAW_COLUMNS`, the metrics, :data:`STATUS_COLUMNS`) are deterministic given the
configuration, except ``wall_time``.
"""

from __future__ import annotations

import abc
import contextlib
import difflib
import functools
import hashlib
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from . import __version__
from .exceptions import ConfigError, FFAdaptError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10: the tomli backport (a dependency there)
    import tomli as tomllib

#: the shipped default configuration
DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent / "data" / "sweep_default.toml"
#: how long to wait for a Dask scheduler before giving up [s]
SCHEDULER_TIMEOUT = 10.0
#: a draw whose worker process died this many times is recorded as diverged
MAX_ATTEMPTS = 3
#: redraws allowed for one truncated-normal value or one inertia triple before giving up
MAX_REDRAWS = 10_000
#: the smallest acceptance rate (truncation, triangle inequality) a configuration may have
MIN_ACCEPTANCE = 0.01

RUNS = ("adaptive", "non_adaptive")
#: the drawn parameters, one column each (physical form: mass [kg], principal moments
#: [kg m^2], principal-axes quaternion x y z w, CoM offsets [m]; base_scale = planned / true)
DRAW_COLUMNS = (
    "target_mass",
    "target_Ixx",
    "target_Iyy",
    "target_Izz",
    "target_qx",
    "target_qy",
    "target_qz",
    "target_qw",
    "target_com_x",
    "target_com_y",
    "target_com_z",
    "base_scale",
    "base_com_x",
    "base_com_y",
    "base_com_z",
)
#: the simulation metrics recorded for every run (NaN where undefined); an evaluator's other
#: metrics are appended after these
METRIC_COLUMNS = (
    "rms_position_error",  # [m]
    "final_position_error",  # [m]
    "rms_orientation_error",  # [rad]
    "final_orientation_error",  # [rad]
    "final_second_rms_position_error",  # [m]
    "final_target_mass_error",  # [kg] estimate minus truth
    "final_base_mass_error",  # [kg] estimate minus truth
)
#: tracking errors: a run with one of these infinite, or a position error NaN, diverged
ERROR_METRICS = METRIC_COLUMNS[:5]
STATUS_COLUMNS = ("diverged", "message", "wall_time")
#: the distributions of a draw, as keys of the TOML sections [target] and [base]
TARGET_KEYS = ("mass", "Ixx", "Iyy", "Izz", "com_x", "com_y", "com_z")
BASE_KEYS = ("scale", "com_x", "com_y", "com_z")


# --------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class Distribution:
    """A scalar distribution: ``fixed``, ``uniform``, ``loguniform`` or truncated ``normal``.

    ``low``/``high`` bound every kind (for ``normal`` the truncation, default mean ± 3 std);
    ``mean``/``std`` are used by ``normal`` only.
    """

    kind: str
    low: float
    high: float
    mean: float = math.nan
    std: float = math.nan

    KINDS = ("fixed", "uniform", "loguniform", "normal")

    @classmethod
    def parse(cls, value: object, key: str) -> Distribution:
        """From a TOML value: a number (fixed) or a table ``{dist = ..., ...}``."""
        if isinstance(value, bool):
            raise ConfigError(f"{key}: expected a number or a distribution table, got {value!r}")
        if isinstance(value, (int, float)):
            v = _finite(value, key)
            return cls("fixed", v, v)
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a number or a distribution table, got {value!r}")
        kind = value.get("dist")
        if kind not in cls.KINDS:
            raise ConfigError(f"{key}.dist = {kind!r}, expected one of {', '.join(cls.KINDS)}")
        required = {
            "fixed": ("value",),
            "uniform": ("low", "high"),
            "loguniform": ("low", "high"),
            "normal": ("mean", "std"),
        }[kind]
        allowed = ("dist", *required, *(("low", "high") if kind == "normal" else ()))
        _check_keys(value, allowed, key)
        for name in required:
            if name not in value:
                raise ConfigError(f"{key}: a {kind} distribution needs {name!r}")
        p = {k: _finite(v, f"{key}.{k}") for k, v in value.items() if k != "dist"}
        if kind == "fixed":
            return cls("fixed", p["value"], p["value"])
        if kind == "normal":
            if not p["std"] > 0:
                raise ConfigError(f"{key}.std = {p['std']}, must be > 0")
            lo = p.get("low", p["mean"] - 3 * p["std"])
            hi = p.get("high", p["mean"] + 3 * p["std"])
            d = cls("normal", lo, hi, p["mean"], p["std"])
            if not lo < hi:
                raise ConfigError(f"{key}: truncation low = {lo} must be below high = {hi}")
            if d.acceptance() < MIN_ACCEPTANCE:
                raise ConfigError(
                    f"{key}: only {d.acceptance():.2%} of normal({p['mean']}, {p['std']}) "
                    f"falls in [{lo}, {hi}]"
                )
            return d
        if not p["low"] <= p["high"]:
            raise ConfigError(f"{key}: low = {p['low']} is above high = {p['high']}")
        if kind == "loguniform" and not p["low"] > 0:
            raise ConfigError(f"{key}: a loguniform distribution needs low > 0, got {p['low']}")
        return cls(kind, p["low"], p["high"])

    def acceptance(self) -> float:
        """Probability that a draw lands in [low, high] (1 except for a truncated normal)."""
        if self.kind != "normal":
            return 1.0

        def cdf(x: float) -> float:
            return 0.5 * (1 + math.erf((x - self.mean) / (self.std * math.sqrt(2))))

        return cdf(self.high) - cdf(self.low)

    def sample(self, rng: np.random.Generator, size: int | None = None) -> Any:
        """One value (``size=None``) or an array of ``size`` values."""
        k = 1 if size is None else size
        if self.kind == "fixed":
            out = np.full(k, self.low)
        elif self.kind == "uniform":
            out = rng.uniform(self.low, self.high, k)
        elif self.kind == "loguniform":
            out = np.exp(rng.uniform(math.log(self.low), math.log(self.high), k))
        else:
            out = np.empty(k)
            todo = np.arange(k)
            for _ in range(MAX_REDRAWS):
                out[todo] = rng.normal(self.mean, self.std, todo.size)
                todo = todo[(out[todo] < self.low) | (out[todo] > self.high)]
                if todo.size == 0:
                    break
            else:  # pragma: no cover - excluded by the acceptance check in parse()
                raise ConfigError(f"normal({self.mean}, {self.std}): no draw in range")
        return float(out[0]) if size is None else out

    def to_toml_value(self) -> object:
        if self.kind == "fixed":
            return self.low
        if self.kind == "normal":
            return {
                "dist": "normal",
                "mean": self.mean,
                "std": self.std,
                "low": self.low,
                "high": self.high,
            }
        return {"dist": self.kind, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class TargetDistribution:
    """The true grasped target: mass [kg], principal moments about the CoM [kg m^2], CoM
    offset from the geometric centre in the target link frame [m]."""

    mass: Distribution
    Ixx: Distribution
    Iyy: Distribution
    Izz: Distribution
    com_x: Distribution
    com_y: Distribution
    com_z: Distribution
    random_rotation: bool = False


@dataclass(frozen=True)
class BaseDistribution:
    """The base error: ``scale`` = planned / true base mass and inertia; the true base CoM
    offset from the geometric centre in the base link frame [m] (planned: the centre)."""

    scale: Distribution
    com_x: Distribution
    com_y: Distribution
    com_z: Distribution


@dataclass(frozen=True)
class SweepConfig:
    """A resolved sweep configuration (see ``ffadapt/data/sweep_default.toml``).

    Attributes:
        scenario: :func:`ffadapt.scenarios.get_scenario` name.
        duration: simulated time of each run [s].
        seed: root of the draws' seed sequence.
        success_threshold: final-second RMS position error of a successful run [m].
        target, base: the distributions of a draw.
    """

    scenario: str
    duration: float
    seed: int
    success_threshold: float
    target: TargetDistribution
    base: BaseDistribution

    def to_dict(self) -> dict[str, dict[str, object]]:
        """The TOML structure (sections ``sweep``, ``report``, ``target``, ``base``)."""
        t, b = self.target, self.base
        target: dict[str, object] = {k: getattr(t, k).to_toml_value() for k in TARGET_KEYS}
        target["random_rotation"] = t.random_rotation
        return {
            "sweep": {"scenario": self.scenario, "duration": self.duration, "seed": self.seed},
            "report": {"success_threshold": self.success_threshold},
            "target": target,
            "base": {k: getattr(b, k).to_toml_value() for k in BASE_KEYS},
        }

    def identity(self) -> dict[str, object]:
        """The part that determines the rows (everything but ``report``)."""
        d = self.to_dict()
        del d["report"]
        return d

    def fingerprint(self, evaluator: str = "") -> str:
        """A short hash of :meth:`identity` and the evaluator's name, stored in each part."""
        text = json.dumps([self.identity(), evaluator], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def to_toml(self) -> str:
        return _to_toml(self.to_dict())


def _finite(value: object, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r}, expected a finite number")
    return float(value)


def _check_keys(table: Mapping[str, object], allowed: Sequence[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            name = f"{where}.{key}" if where else key
            raise ConfigError(f"unknown key {name!r}{hint}; expected one of {', '.join(allowed)}")


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``over`` one section deep (a section's keys replace whole values)."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    return out


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: no such configuration file") from e
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"{path}: cannot read TOML: {e}") from e


def config_from_dict(data: Mapping[str, Any], source: str = "<config>") -> SweepConfig:
    """Validate a complete TOML structure (unknown keys, ranges, physical validity)."""
    try:
        return _config_from_dict(data)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


def _config_from_dict(data: Mapping[str, Any]) -> SweepConfig:
    _check_keys(data, ("sweep", "report", "target", "base"), "")
    sections = {}
    for name, keys in (
        ("sweep", ("scenario", "duration", "seed")),
        ("report", ("success_threshold",)),
        ("target", (*TARGET_KEYS, "random_rotation")),
        ("base", BASE_KEYS),
    ):
        sec = data.get(name, {})
        if not isinstance(sec, Mapping):
            raise ConfigError(f"[{name}] must be a table")
        _check_keys(sec, keys, name)
        missing = [k for k in keys if k not in sec]
        if missing:
            raise ConfigError(f"[{name}] is missing {', '.join(missing)}")
        sections[name] = sec
    sw, rep, tg, bs = (sections[k] for k in ("sweep", "report", "target", "base"))

    scenario = sw["scenario"]
    if not isinstance(scenario, str) or not scenario:
        raise ConfigError(f"sweep.scenario = {scenario!r}, expected a scenario name")
    duration = _finite(sw["duration"], "sweep.duration")
    if not duration > 0:
        raise ConfigError(f"sweep.duration = {duration}, must be > 0 [s]")
    seed = sw["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"sweep.seed = {seed!r}, expected an integer >= 0")
    threshold = _finite(rep["success_threshold"], "report.success_threshold")
    if not threshold > 0:
        raise ConfigError(f"report.success_threshold = {threshold}, must be > 0 [m]")

    d = {k: Distribution.parse(tg[k], f"target.{k}") for k in TARGET_KEYS}
    rotation = tg["random_rotation"]
    if not isinstance(rotation, bool):
        raise ConfigError(f"target.random_rotation = {rotation!r}, expected true or false")
    target = TargetDistribution(**d, random_rotation=rotation)
    base = BaseDistribution(**{k: Distribution.parse(bs[k], f"base.{k}") for k in BASE_KEYS})
    _check_physical(target, base)
    return SweepConfig(scenario, duration, seed, threshold, target, base)


def _check_physical(target: TargetDistribution, base: BaseDistribution) -> None:
    """Every draw must be a rigid body: mass > 0, moments > 0, triangle inequality."""
    pd = "non-positive principal moments (the inertia would not be positive definite)"
    for key, d, what in (
        ("target.mass", target.mass, "non-positive masses [kg]"),
        ("target.Ixx", target.Ixx, pd),
        ("target.Iyy", target.Iyy, pd),
        ("target.Izz", target.Izz, pd),
        ("base.scale", base.scale, "a planned base of non-positive mass"),
    ):
        if not d.low > 0:
            raise ConfigError(f"{key}: range [{d.low}, {d.high}] allows {what}")
    # a deterministic estimate of the fraction of triples that are physical
    rng = np.random.default_rng(np.random.SeedSequence(0))
    moments = np.stack([d.sample(rng, 20_000) for d in (target.Ixx, target.Iyy, target.Izz)])
    ok = _triangle(moments).mean()
    if ok < MIN_ACCEPTANCE:
        raise ConfigError(
            f"target.Ixx/Iyy/Izz: only {ok:.2%} of the drawn principal moments satisfy the "
            "triangle inequality (Ixx + Iyy >= Izz and permutations) that every rigid body "
            "satisfies; these ranges are impossible"
        )


def _triangle(moments: np.ndarray) -> np.ndarray:
    """Whether principal moments (3, ...) satisfy the triangle inequality."""
    s = moments.sum(axis=0)
    return np.all(2 * moments <= s * (1 + 1e-12), axis=0)


def load_config(
    path: str | os.PathLike[str] | None = None,
    *,
    seed: int | None = None,
    duration: float | None = None,
) -> SweepConfig:
    """The default configuration updated by the TOML file ``path`` and the overrides.

    Raises:
        ConfigError: unreadable file, unknown key, impossible range, bad override.
    """
    data = _read_toml(DEFAULT_CONFIG_PATH)
    source = str(DEFAULT_CONFIG_PATH)
    if path is not None:
        user = _read_toml(Path(path))
        source = str(path)
        bad = [k for k, v in user.items() if k in data and not isinstance(v, Mapping)]
        if bad:
            raise ConfigError(f"{source}: {bad[0]!r} must be a table ([{bad[0]}])")
        data = _merge(data, user)
    if seed is not None:
        data["sweep"]["seed"] = seed
    if duration is not None:
        data["sweep"]["duration"] = duration
    return config_from_dict(data, source)


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # shortest round-trip form, valid TOML for finite values
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _to_toml(data: Mapping[str, Mapping[str, object]], header: str = "") -> str:
    lines = [header] if header else []
    for section, table in data.items():
        lines += ["", f"[{section}]"] if lines else [f"[{section}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- draws


@dataclass(frozen=True)
class Draw:
    """One sampled target and base error (physical form).

    Attributes:
        index: position in the sweep.
        target_mass: [kg].
        target_inertia: principal moments about the CoM [kg m^2] (3,).
        target_rotation: quaternion x y z w of the principal axes in the target link frame.
        target_com: CoM offset from the geometric centre, target link frame [m] (3,).
        base_scale: planned / true base mass and inertia.
        base_com: true base CoM offset from the geometric centre, base link frame [m] (3,).
    """

    index: int
    target_mass: float
    target_inertia: tuple[float, float, float]
    target_rotation: tuple[float, float, float, float]
    target_com: tuple[float, float, float]
    base_scale: float
    base_com: tuple[float, float, float]

    def columns(self) -> dict[str, float]:
        """The values of :data:`DRAW_COLUMNS`."""
        values = (
            self.target_mass,
            *self.target_inertia,
            *self.target_rotation,
            *self.target_com,
            self.base_scale,
            *self.base_com,
        )
        return dict(zip(DRAW_COLUMNS, values, strict=True))

    def target_inertia_matrix(self) -> np.ndarray:
        """Inertia about the CoM in the target link frame [kg m^2] (3, 3)."""
        R = _quaternion_matrix(np.asarray(self.target_rotation))
        return R @ np.diag(self.target_inertia) @ R.T


def draw_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of draw ``index``: ``SeedSequence(seed).spawn(n)[index]`` for any n."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def make_draw(config: SweepConfig, index: int) -> Draw:
    """Draw ``index`` of the sweep (a function of ``config.seed`` and ``index`` only)."""
    rng = np.random.default_rng(draw_seed(config.seed, index))
    t, b = config.target, config.base
    mass = t.mass.sample(rng)
    for _ in range(MAX_REDRAWS):  # redraw triples that are not a rigid body's
        moments = np.array([t.Ixx.sample(rng), t.Iyy.sample(rng), t.Izz.sample(rng)])
        if _triangle(moments):
            break
    else:  # pragma: no cover - excluded by the acceptance check of the configuration
        raise ConfigError(f"draw {index}: no principal moments satisfying the triangle inequality")
    if t.random_rotation:  # uniform on SO(3): a normalised 4-D Gaussian
        q = rng.standard_normal(4)
        q = q / np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
    else:
        q = np.array([0.0, 0.0, 0.0, 1.0])
    target_com = (t.com_x.sample(rng), t.com_y.sample(rng), t.com_z.sample(rng))
    scale = b.scale.sample(rng)
    base_com = (b.com_x.sample(rng), b.com_y.sample(rng), b.com_z.sample(rng))
    return Draw(
        index, mass, tuple(moments.tolist()), tuple(q.tolist()), target_com, scale, base_com
    )


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def draw_parameters(
    draw: Draw, a_true: np.ndarray, a_nominal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's parameter vectors (20,) = [base, target] with the draw applied.

    True: the scenario's base mass and inertia about its CoM, with the CoM moved to the
    drawn offset; the drawn target. Planned: base mass and inertia ``base_scale`` × true with
    the CoM at the geometric centre (the paper's planned model); the scenario's planned
    target (zero in the paper).
    """
    from .parameters import dynamic_to_physical, physical_to_dynamic

    m_b, _, I_b = dynamic_to_physical(np.asarray(a_true)[:10])
    true = np.concatenate(
        [
            physical_to_dynamic(m_b, draw.base_com, I_b),
            physical_to_dynamic(draw.target_mass, draw.target_com, draw.target_inertia_matrix()),
        ]
    )
    s = draw.base_scale
    nominal = np.concatenate(
        [
            physical_to_dynamic(s * m_b, np.zeros(3), s * I_b),
            np.asarray(a_nominal, dtype=float)[10:],
        ]
    )
    return true, nominal


# --------------------------------------------------------------------------- evaluation


class Outcome(Protocol):
    """What an evaluator returns (:class:`RunOutcome` or ``ffadapt.simulation`` results)."""

    metrics: Mapping[str, float]
    complete: bool
    message: str


@dataclass
class RunOutcome:
    """The result of one simulated run, as far as a sweep needs it."""

    metrics: dict[str, float]
    complete: bool = True
    message: str = ""


#: ``evaluate(draw, adapt, config) -> Outcome``; must be picklable (a module-level function)
Evaluator = Callable[[Draw, bool, SweepConfig], Outcome]


@functools.lru_cache(maxsize=4)
def _scenario(name: str) -> Any:
    from .scenarios import get_scenario

    return get_scenario(name)


def simulate_draw(draw: Draw, adapt: bool, config: SweepConfig) -> RunOutcome:
    """The default evaluator: the real simulation of ``config.scenario`` with the draw."""
    from .simulation import simulate

    sc = _scenario(config.scenario)
    a_true, a_nominal = draw_parameters(draw, sc.a_true, sc.a_nominal)
    res = simulate(
        sc.with_parameters(a_true=a_true, a_nominal=a_nominal),
        adapt=adapt,
        duration=config.duration,
        progress=False,
    )
    return RunOutcome(dict(res.metrics), bool(res.complete), str(res.message))


def check_evaluator(evaluate: Evaluator, config: SweepConfig) -> None:
    """Fail before any work if the default evaluator cannot build the scenario."""
    if evaluate is not simulate_draw:
        return
    from .parameters import is_physical

    try:
        sc = _scenario(config.scenario)
    except FFAdaptError as e:
        raise ConfigError(f"sweep.scenario = {config.scenario!r}: {e}") from e
    except (KeyError, ValueError) as e:
        raise ConfigError(f"sweep.scenario = {config.scenario!r}: unknown scenario ({e})") from e
    a_true, _ = draw_parameters(make_draw(config, 0), sc.a_true, sc.a_nominal)
    for b, body in enumerate(("base", "target")):
        if not is_physical(a_true[10 * b : 10 * b + 10]):
            raise ConfigError(f"draw 0: the true {body} parameters are not physical")


def evaluate_draw(draw: Draw, config: SweepConfig, evaluate: Evaluator) -> list[dict[str, Any]]:
    """Both runs of a draw as table rows (runs in a worker). Never raises for a run: an
    exception, an incomplete run or a non-finite error becomes a diverged row."""
    return [_run_row(draw, adapt, config, evaluate) for adapt in (True, False)]


def _run_row(draw: Draw, adapt: bool, config: SweepConfig, evaluate: Evaluator) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        out = evaluate(draw, adapt, config)
        metrics = {str(k): float(v) for k, v in out.metrics.items()}
        complete, message = bool(out.complete), str(out.message)
    except Exception as e:  # a failed run is data, not a reason to stop the sweep
        metrics, complete, message = {}, False, f"{type(e).__name__}: {e}"
    wall = time.perf_counter() - t0
    diverged = not complete
    bad = [k for k in ERROR_METRICS if k in metrics and _nonfinite(k, metrics[k])]
    if bad and not diverged:
        diverged = True
        message = f"non-finite {', '.join(bad)}" + (f"; {message}" if message else "")
    row: dict[str, Any] = {"draw": draw.index, "run": RUNS[0] if adapt else RUNS[1]}
    row.update(draw.columns())
    row.update({k: metrics.get(k, math.nan) for k in METRIC_COLUMNS})
    row.update({k: v for k, v in sorted(metrics.items()) if k not in row})
    row.update(diverged=diverged, message=message, wall_time=wall)
    return row


def _nonfinite(key: str, value: float) -> bool:
    # NaN means "undefined" for most metrics (e.g. no final second in a short run); the
    # whole-run position errors are always defined, so NaN there is a blown-up state
    return math.isinf(value) or (math.isnan(value) and key in ERROR_METRICS[:2])


def failed_rows(draw: Draw, message: str) -> list[dict[str, Any]]:
    """Rows of a draw whose evaluation never returned (its worker died)."""
    rows = []
    for run in RUNS:
        row: dict[str, Any] = {"draw": draw.index, "run": run, **draw.columns()}
        row.update(dict.fromkeys(METRIC_COLUMNS, math.nan))
        row.update(diverged=True, message=message, wall_time=math.nan)
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- backends


class WorkerLost(Exception):
    """The worker running a task died.

    Attributes:
        final: the backend has already retried the task (Dask's ``allowed-failures``): record
            it as failed. Otherwise (a broken process pool, which fails every task in flight)
            the task may be innocent and is retried alone.
    """

    def __init__(self, message: str, final: bool = False) -> None:
        self.final = final
        super().__init__(message)


class Backend(abc.ABC):
    """Where draws are evaluated: submit tasks, collect them as they finish."""

    #: a human-readable description for the progress bar and messages
    name: str = "backend"

    @abc.abstractmethod
    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Start ``fn(*args)``; returns a future."""

    @abc.abstractmethod
    def wait_any(self, futures: list[Any]) -> Iterable[Any]:
        """Block until at least one of ``futures`` has finished; returns the finished ones."""

    def result(self, future: Any) -> Any:
        """The future's value; :class:`WorkerLost` if its worker died."""
        return future.result()

    def recover(self) -> None:  # noqa: B027 - optional hook
        """Make the backend usable again after a :class:`WorkerLost`."""

    @abc.abstractmethod
    def close(self, cancel: bool = False) -> None:
        """Release the workers (``cancel``: drop tasks not yet finished)."""

    #: at most this many tasks in flight (None: submit all at once)
    max_in_flight: int | None = None


class ProcessBackend(Backend):
    """A local ``ProcessPoolExecutor`` ('spawn' context, safe with Pinocchio)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or cpu_count()
        self.name = f"{self.workers} local processes"
        # a short queue: a dying worker fails every task in flight, which are then retried
        self.max_in_flight = self.workers + 1
        self._pool = self._start()

    def _start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init
        )

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        return self._pool.submit(fn, *args)

    def wait_any(self, futures: list[Any]) -> Iterable[Any]:
        return wait(futures, return_when=FIRST_COMPLETED).done

    def result(self, future: Any) -> Any:
        from concurrent.futures.process import BrokenProcessPool

        try:
            return future.result()
        except BrokenProcessPool as e:
            raise WorkerLost(f"a worker process died abruptly ({e})") from e

    def recover(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._start()

    def close(self, cancel: bool = False) -> None:
        if not cancel:
            self._pool.shutdown()
            return
        # interrupted: do not wait minutes for the draws being simulated (their results would
        # be lost anyway); ProcessPoolExecutor has no public way to stop them before 3.14
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()


def cpu_count() -> int:
    """The cores this process may use (its CPU affinity where the OS tells, else all)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def _worker_init() -> None:
    # Ctrl-C is the driver's to handle (it keeps the finished parts and stops the pool);
    # without this every worker would print its own KeyboardInterrupt traceback
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class DaskBackend(Backend):
    """A Dask ``distributed`` cluster: ``"local"`` starts a ``LocalCluster`` of ``workers``
    single-threaded processes; an address (``tcp://HOST:PORT``) connects to a running
    scheduler whose workers must have this version of ffadapt installed."""

    def __init__(
        self, scheduler: str, workers: int | None = None, timeout: float | None = None
    ) -> None:
        try:
            import distributed
        except ImportError as e:
            raise ConfigError(f"--scheduler {scheduler}: dask.distributed is not installed") from e
        self._cluster = None
        try:
            if scheduler == "local":
                import logging

                n = workers or cpu_count()
                self._cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = distributed.Client(self._cluster)
                self.name = f"Dask LocalCluster of {n} processes"
            else:
                self.client = distributed.Client(
                    scheduler, timeout=SCHEDULER_TIMEOUT if timeout is None else timeout
                )
                self.name = f"Dask scheduler {scheduler}"
        except (OSError, TimeoutError, ValueError) as e:
            if self._cluster is not None:
                self._cluster.close()
            raise ConfigError(f"cannot reach the Dask scheduler {scheduler!r}: {e}") from e
        self._distributed = distributed

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def wait_any(self, futures: list[Any]) -> Iterable[Any]:
        return self._distributed.wait(futures, return_when="FIRST_COMPLETED").done

    def result(self, future: Any) -> Any:
        try:
            return future.result()
        except self._distributed.KilledWorker as e:
            raise WorkerLost(f"Dask workers died running this draw ({e})", final=True) from e

    def close(self, cancel: bool = False) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def check_scheduler(scheduler: str | None, workers: int | None) -> None:
    """Validate the ``--scheduler`` and ``--workers`` values (without connecting)."""
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ConfigError(f"--workers {workers}: need at least 1")
    if scheduler is None or scheduler == "local":
        return
    if "://" not in scheduler:
        raise ConfigError(
            f"--scheduler {scheduler!r}: expected 'local' or a Dask address like tcp://HOST:PORT"
        )
    if workers is not None:
        raise ConfigError("--workers applies to the local pool and --scheduler local only")


def make_backend(
    scheduler: str | None = None, workers: int | None = None, timeout: float | None = None
) -> Backend:
    """``None``: a local process pool; ``"local"``: a Dask LocalCluster; an address: that
    Dask scheduler (:class:`ConfigError` if it cannot be reached)."""
    check_scheduler(scheduler, workers)
    if scheduler is None:
        return ProcessBackend(workers)
    return DaskBackend(scheduler, workers, timeout)


# --------------------------------------------------------------------------- output directory


class SweepDirectory:
    """A sweep's output directory: ``config.toml``, ``parts/``, ``sweep.parquet``, plots."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.parts = self.path / "parts"
        self.config_path = self.path / "config.toml"
        self.table_path = self.path / "sweep.parquet"
        self.csv_path = self.path / "sweep.csv"

    def check_config(self, config: SweepConfig, force: bool = False) -> None:
        """Refuse a directory holding another configuration's sweep (unless ``force``)."""
        if force or not self.config_path.exists():
            return
        try:
            old = config_from_dict(_read_toml(self.config_path), str(self.config_path))
        except ConfigError as e:
            raise ConfigError(
                f"{self.path} holds an unreadable sweep ({e}); --force to replace"
            ) from e
        diff = _diff(old.identity(), config.identity())
        if diff:
            raise ConfigError(
                f"{self.path} holds a sweep with another configuration ({'; '.join(diff[:3])}); "
                "use another --out, or --force to discard it"
            )

    def start(self, config: SweepConfig, n: int, force: bool = False) -> None:
        """Create the directory and write ``config.toml`` (``force``: discard old results)."""
        self.parts.mkdir(parents=True, exist_ok=True)
        if force:
            for p in self.parts.glob("draw_*.json"):
                p.unlink()
            for p in (self.table_path, self.csv_path):
                p.unlink(missing_ok=True)
        header = (
            f"# ffadapt {__version__} sweep configuration (resolved); last started with "
            f"n = {n}\n# only [report] may change when resuming into this directory"
        )
        _write_atomic(self.config_path, _to_toml(config.to_dict(), header))

    def part_path(self, index: int) -> Path:
        return self.parts / f"draw_{index:06d}.json"

    def write_part(self, index: int, rows: list[dict[str, Any]], fingerprint: str) -> None:
        text = json.dumps({"draw": index, "fingerprint": fingerprint, "rows": rows})
        _write_atomic(self.part_path(index), text)

    def read_part(self, index: int, fingerprint: str) -> list[dict[str, Any]] | None:
        """The rows of a finished draw, ``None`` if missing, unreadable or from another config."""
        data = self._load(index)
        return data["rows"] if data and data.get("fingerprint") == fingerprint else None

    def _load(self, index: int) -> dict[str, Any] | None:
        try:
            data = json.loads(self.part_path(index).read_text())
        except (OSError, ValueError):  # missing, or not ours (parts are written atomically)
            return None
        ok = isinstance(data, dict) and data.get("draw") == index and "rows" in data
        return data if ok else None

    def scan(self, n: int, fingerprint: str) -> tuple[dict[int, list[dict[str, Any]]], list[int]]:
        """The finished draws among ``0..n-1`` and the draws whose part has another
        fingerprint (another configuration or evaluator)."""
        done, foreign = {}, []
        for p in sorted(self.parts.glob("draw_*.json")):
            try:
                i = int(p.stem.removeprefix("draw_"))
            except ValueError:
                continue
            data = self._load(i)
            if data is None:
                continue
            if data.get("fingerprint") != fingerprint:
                foreign.append(i)
            elif i < n:
                done[i] = data["rows"]
        return done, foreign


def _diff(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, Mapping) and isinstance(b, Mapping) and prefix.count(".") < 1:
            out += _diff(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(
                f"{prefix}{k} was {_toml_value(a) if a is not None else 'unset'}, "
                f"now {_toml_value(b) if b is not None else 'unset'}"
            )
    return out


def _write_atomic(path: Path, text: str) -> None:
    """Write via a temporary file in the same directory and ``os.replace``: a reader (or a
    restart after a crash) sees the old file or the new one, never half of one."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


# --------------------------------------------------------------------------- table


def rows_to_table(rows: list[dict[str, Any]], config: SweepConfig | None = None) -> Any:
    """A ``pyarrow.Table`` of sweep rows sorted by draw and run, with a fixed schema."""
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: (r["draw"], RUNS.index(r["run"])))
    extra = sorted(
        {k for r in rows for k in r}
        - {"draw", "run", *DRAW_COLUMNS, *METRIC_COLUMNS, *STATUS_COLUMNS}
    )
    floats = (*DRAW_COLUMNS, *METRIC_COLUMNS, *extra)
    arrays = {
        "draw": pa.array([r["draw"] for r in rows], pa.int64()),
        "run": pa.array([r["run"] for r in rows], pa.string()),
    }
    for k in floats:
        arrays[k] = pa.array([float(r.get(k, math.nan)) for r in rows], pa.float64())
    arrays["diverged"] = pa.array([bool(r["diverged"]) for r in rows], pa.bool_())
    arrays["message"] = pa.array([str(r["message"]) for r in rows], pa.string())
    arrays["wall_time"] = pa.array([float(r["wall_time"]) for r in rows], pa.float64())
    table = pa.table(arrays)
    if config is not None:
        table = table.replace_schema_metadata(
            {"ffadapt.version": __version__, "ffadapt.sweep.config": config.to_toml()}
        )
    return table


def read_table(path: str | os.PathLike[str]) -> Any:
    """A sweep table (``sweep.parquet``) as a ``pyarrow.Table``."""
    import pyarrow.parquet as pq

    return pq.read_table(path)


def _write_outputs(table: Any, d: SweepDirectory, csv: bool) -> None:
    import pyarrow.csv
    import pyarrow.parquet as pq

    tmp = d.table_path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, d.table_path)
    if csv:
        tmp = d.csv_path.with_suffix(".csv.tmp")
        pyarrow.csv.write_csv(table, tmp)
        os.replace(tmp, d.csv_path)


# --------------------------------------------------------------------------- report


def success(table: Any, threshold: float) -> np.ndarray:
    """Per row: not diverged and final-second RMS position error below ``threshold`` [m]."""
    err = table.column("final_second_rms_position_error").to_numpy(zero_copy_only=False)
    div = table.column("diverged").to_numpy(zero_copy_only=False)
    with np.errstate(invalid="ignore"):
        return ~div & (err < threshold)


def summarize(table: Any, threshold: float) -> str:
    """One line: success rates, median final-second RMS errors, diverged runs."""
    run = np.asarray(table.column("run").to_pylist())
    err = table.column("final_second_rms_position_error").to_numpy(zero_copy_only=False)
    div = table.column("diverged").to_numpy(zero_copy_only=False)
    ok = success(table, threshold)
    n = int(np.unique(table.column("draw").to_numpy()).size)
    parts, medians = [], []
    for r in RUNS:
        sel = run == r
        rate = 100 * ok[sel].mean() if sel.any() else math.nan
        parts.append(f"{r.replace('_', '-')} success {rate:.1f} %")
        # a diverged run counts as an infinite error, so the median stays honest
        e = np.where(div[sel] | np.isnan(err[sel]), np.inf, err[sel])
        medians.append(_mm(float(np.median(e))) if e.size else "n/a")
    n_div = [int(div[run == r].sum()) for r in RUNS]
    return (
        f"{n} draws: {', '.join(parts)} (final-second RMS error < {_mm(threshold)}); median "
        f"final-second RMS error {medians[0]} (adaptive) vs {medians[1]} (non-adaptive); "
        f"{sum(n_div)} diverged ({n_div[0]} adaptive, {n_div[1]} non-adaptive)"
    )


def _mm(x: float) -> str:
    if not math.isfinite(x):
        return "inf"
    mm = 1e3 * x
    return f"{mm:.3g} mm" if mm < 100 else f"{mm:.0f} mm"


def plot_sweep(table: Any, out: str | os.PathLike[str], threshold: float) -> list[Path]:
    """Write ``sweep_errors.png``, ``sweep_vs_mass.png`` and ``sweep_success.png``."""
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, safe in any process

    out = Path(out)
    run = np.asarray(table.column("run").to_pylist())
    err = table.column("final_second_rms_position_error").to_numpy(zero_copy_only=False)
    div = table.column("diverged").to_numpy(zero_copy_only=False)
    mass = table.column("target_mass").to_numpy(zero_copy_only=False)
    ok = success(table, threshold)
    style = {RUNS[0]: ("tab:blue", "adaptive"), RUNS[1]: ("tab:orange", "non-adaptive")}
    good = ~div & np.isfinite(err) & (err > 0)
    paths = []

    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    if good.any():
        lo, hi = err[good].min(), err[good].max()
        bins = np.geomspace(lo / 1.05, hi * 1.05, 40)
        for r, (color, label) in style.items():
            sel = (run == r) & good
            n_div = int((div & (run == r)).sum())
            ax.hist(
                err[sel],
                bins=bins,
                histtype="stepfilled",
                alpha=0.45,
                color=color,
                label=f"{label} ({n_div} diverged)",
            )
    ax.axvline(threshold, color="k", ls="--", lw=1, label=f"success threshold {_mm(threshold)}")
    ax.set_xscale("log")
    ax.set_xlabel("final-second RMS position error [m]")
    ax.set_ylabel("runs")
    ax.set_title(f"Tracking error over {np.unique(table.column('draw')).size} draws")
    ax.legend()
    paths.append(_save(fig, out / "sweep_errors.png"))

    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    top = err[good].max() * 2 if good.any() else 1.0
    for r, (color, label) in style.items():
        sel = run == r
        ax.scatter(mass[sel & good], err[sel & good], s=12, color=color, label=label)
        if (sel & ~good).any():
            ax.scatter(
                mass[sel & ~good],
                np.full((sel & ~good).sum(), top),
                marker="x",
                color=color,
                label=f"{label}: diverged (drawn at the top)",
            )
    ax.axhline(threshold, color="k", ls="--", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("target mass [kg]")
    ax.set_ylabel("final-second RMS position error [m]")
    ax.set_title("Tracking error against target mass")
    ax.legend()
    paths.append(_save(fig, out / "sweep_vs_mass.png"))

    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    edges = (
        np.linspace(mass.min(), mass.max(), 9)
        if np.ptp(mass) > 0
        else np.array([mass.min() - 0.5, mass.min() + 0.5])
    )
    centres = 0.5 * (edges[1:] + edges[:-1])
    width = (edges[1] - edges[0]) * 0.4
    k = np.clip(np.searchsorted(edges, mass, side="right") - 1, 0, len(centres) - 1)
    for j, (r, (color, label)) in enumerate(style.items()):
        sel = run == r
        rate = [
            100 * ok[sel & (k == b)].mean() if (sel & (k == b)).any() else np.nan
            for b in range(len(centres))
        ]
        ax.bar(centres + (j - 0.5) * width, rate, width, color=color, label=label)
    counts = np.bincount(k[run == RUNS[0]], minlength=len(centres))
    for c, m in zip(centres, counts, strict=True):
        ax.annotate(f"n = {m}", (c, 101), ha="center", fontsize=7)
    ax.set_ylim(0, 108)
    ax.set_xlabel("target mass [kg]")
    ax.set_ylabel("success rate [%]")
    ax.set_title(f"Success: not diverged, final-second RMS error < {_mm(threshold)}")
    ax.legend(loc="lower left")
    paths.append(_save(fig, out / "sweep_success.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=120)
    return path


# --------------------------------------------------------------------------- sweep


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        table: all rows (``pyarrow.Table``, two per draw, sorted by draw and run).
        out: the output directory.
        n: number of draws; ``n_new`` of them evaluated by this call, the others resumed.
        wall_time: wall time of this call [s].
        summary: the one-line summary (:func:`summarize`).
        plots: the plot files written.
    """

    table: Any
    out: Path
    n: int
    n_new: int
    wall_time: float
    summary: str
    plots: list[Path] = field(default_factory=list)


def run_sweep(
    config: SweepConfig,
    n: int,
    out: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    evaluate: Evaluator = simulate_draw,
    progress: bool = True,
    force: bool = False,
    csv: bool = False,
    plots: bool = True,
    max_attempts: int = MAX_ATTEMPTS,
    timeout: float | None = None,
    on_part: Callable[[int], None] | None = None,
) -> SweepResult:
    """Run (or resume) a sweep of ``n`` draws into ``out``.

    Args:
        config: the resolved configuration (:func:`load_config`).
        n: number of draws (draws ``0..n-1``).
        out: output directory; draws with a part there are not evaluated again.
        scheduler: ``None`` (local process pool), ``"local"`` (Dask LocalCluster) or a Dask
            scheduler address.
        workers: processes of the local pool or LocalCluster (default: one per core).
        evaluate: the evaluator (default: the real simulation), a module-level function.
        progress: show a progress bar over draws (on stderr).
        force: discard results of another configuration in ``out`` instead of refusing.
        csv: also write ``sweep.csv``.
        plots: write the plots.
        max_attempts: a draw whose worker died this many times is recorded as diverged.
        timeout: how long to wait for a Dask scheduler [s] (default :data:`SCHEDULER_TIMEOUT`).
        on_part: called with the draw index after each part is written (tests use it to
            interrupt a sweep).

    Raises:
        ConfigError: bad ``n``, another configuration in ``out``, unreachable scheduler; all
            before any draw is evaluated.
    """
    t0 = time.perf_counter()
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--n {n!r}: need a positive number of draws")
    check_scheduler(scheduler, workers)
    d = SweepDirectory(out)
    d.check_config(config, force)
    check_evaluator(evaluate, config)
    fingerprint = config.fingerprint(_qualified_name(evaluate))
    done, foreign = ({}, []) if force else d.scan(n, fingerprint)
    if foreign:
        raise ConfigError(
            f"{d.parts} holds {len(foreign)} draws made with another configuration or evaluator "
            f"(draw {foreign[0]}, ...); use another --out, or --force to discard them"
        )
    todo = [i for i in range(n) if i not in done]
    backend = make_backend(scheduler, workers, timeout) if todo else None
    d.start(config, n, force)
    if backend is not None:
        try:
            _evaluate_all(
                config, todo, d, fingerprint, backend, evaluate, progress, n, max_attempts, on_part
            )
        except BaseException:
            backend.close(cancel=True)
            raise
        backend.close()
    rows = []
    for i in range(n):
        part = done.get(i) or d.read_part(i, fingerprint)
        if part is None:  # pragma: no cover - every evaluated draw has written its part
            raise FFAdaptError(f"draw {i}: no result in {d.parts}; run again to resume")
        rows += part
    table = rows_to_table(rows, config)
    _write_outputs(table, d, csv)
    paths = plot_sweep(table, d.path, config.success_threshold) if plots else []
    wall = time.perf_counter() - t0
    counts = [f"{len(todo)} new in {wall:.0f} s"] if todo else []
    counts += [f"{len(done)} resumed"] if done else []
    summary = f"{summarize(table, config.success_threshold)}; {', '.join(counts)}"
    return SweepResult(table, d.path, n, len(todo), wall, summary, paths)


def _qualified_name(fn: object) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__name__)}"


def _evaluate_all(
    config: SweepConfig,
    todo: list[int],
    d: SweepDirectory,
    fingerprint: str,
    backend: Backend,
    evaluate: Evaluator,
    progress: bool,
    n: int,
    max_attempts: int,
    on_part: Callable[[int], None] | None,
) -> None:
    """Evaluate the draws ``todo`` on ``backend``, writing each part as it arrives.

    A broken process pool fails every draw in flight; those become *suspects* and are rerun
    one at a time, so that only a draw that kills its worker while running alone uses up its
    ``max_attempts`` (then it is recorded as diverged).
    """
    from collections import deque

    from tqdm import tqdm

    queue = deque(make_draw(config, i) for i in todo)
    suspects: deque[Draw] = deque()
    attempts = dict.fromkeys(todo, 0)
    limit = backend.max_in_flight or len(queue)
    in_flight: dict[Any, Draw] = {}
    solo: Draw | None = None  # the suspect running alone
    broken = False
    bar = tqdm(
        total=n,
        initial=n - len(todo),
        unit="draw",
        desc="sweep",
        disable=not progress,
        dynamic_ncols=True,
    )

    def record(draw: Draw, rows: list[dict[str, Any]]) -> None:
        d.write_part(draw.index, rows, fingerprint)
        bar.update()
        if on_part is not None:
            on_part(draw.index)

    try:
        while queue or suspects or in_flight:
            if not in_flight:
                solo = None
                if broken:  # every task of the broken pool has come back
                    backend.recover()
                    broken = False
                if suspects:
                    solo = suspects.popleft()
                    in_flight[backend.submit(evaluate_draw, solo, config, evaluate)] = solo
            while solo is None and not broken and queue and len(in_flight) < limit:
                draw = queue.popleft()
                in_flight[backend.submit(evaluate_draw, draw, config, evaluate)] = draw
            for fut in backend.wait_any(list(in_flight)):
                draw = in_flight.pop(fut)
                try:
                    rows = backend.result(fut)
                except WorkerLost as e:
                    broken = broken or not e.final
                    if draw is solo or e.final:
                        attempts[draw.index] += 1
                    if e.final or attempts[draw.index] >= max_attempts:
                        k = attempts[draw.index]
                        record(draw, failed_rows(draw, f"{e}; gave up after {k} attempts"))
                    elif draw is solo:
                        suspects.appendleft(draw)
                    else:
                        suspects.append(draw)
                    continue
                record(draw, rows)
    finally:
        bar.close()
