"""Sweep configurations: scalar distributions, :class:`SweepConfig`, TOML in and out.

A configuration is the packaged default (``ffadapt/data/sweep_default.toml``) updated by a
user's TOML file and overrides (:func:`load_config`); every value is validated where it
enters (unknown keys, ranges, physically impossible draws) and raises
:class:`~ffadapt.exceptions.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import numpy as np

from ..._paths import package_file
from ...exceptions import ConfigError
from ...validation import brief, check_path, input_problem

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10: the tomli backport (a dependency there)
    import tomli as tomllib

#: the shipped default configuration
DEFAULT_CONFIG_PATH = package_file("studies", "sweep", "default.toml")
#: redraws allowed for one truncated-normal value or one inertia triple before giving up
MAX_REDRAWS = 10_000
#: the smallest acceptance rate (truncation, triangle inequality) a configuration may have
MIN_ACCEPTANCE = 0.01
#: the distributions of a draw, as keys of the TOML sections [target] and [base]
TARGET_KEYS = ("mass", "Ixx", "Iyy", "Izz", "com_x", "com_y", "com_z")
BASE_KEYS = ("true_ratio", "com_x", "com_y", "com_z")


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
            v = _finite_number(value, key)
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
        p = {k: _finite_number(v, f"{key}.{k}") for k, v in value.items() if k != "dist"}
        if kind == "fixed":
            return cls("fixed", p["value"], p["value"])
        if kind == "normal":
            if not p["std"] > 0:
                raise ConfigError(f"{key}.std = {p['std']}, must be > 0")
            lo = p.get("low", p["mean"] - 3 * p["std"])
            hi = p.get("high", p["mean"] + 3 * p["std"])
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ConfigError(f"{key}: normal({p['mean']}, {p['std']}) is beyond any body")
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

    @overload
    def sample(self, rng: np.random.Generator, size: None = None) -> float: ...

    @overload
    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray: ...

    def sample(self, rng: np.random.Generator, size: int | None = None) -> float | np.ndarray:
        """One value (``size=None``) or an array (size,) of values."""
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
        """The TOML value :meth:`parse` reads back: a number (fixed) or a distribution table."""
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
    """The distributions of the true grasped target.

    Mass [kg], principal moments about the CoM [kg m^2], CoM offset from the geometric centre
    in the target link frame [m].
    """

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
    """The distributions of the base error.

    ``true_ratio`` = true / planned base mass and inertia (§IV: the real base is 0.8 times the
    planned one); the true base CoM offset from the geometric centre in the base link frame [m]
    (planned: the centre).
    """

    true_ratio: Distribution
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
        backend: who simulates the runs (``"auto"``, ``"compiled"``, ``"python"``; see
            :func:`ffadapt.scenarios.run.simulate`). Not part of the configuration's identity:
            both backends give the same rows to round-off.
    """

    scenario: str
    duration: float
    seed: int
    success_threshold: float
    target: TargetDistribution
    base: BaseDistribution
    backend: str = "auto"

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

    def identity(self) -> dict[str, dict[str, object]]:
        """The part that determines the rows (everything but ``report``)."""
        d = self.to_dict()
        del d["report"]
        return d

    def fingerprint(self, evaluator: str = "") -> str:
        """A short hash of :meth:`identity` and the evaluator's name, stored in each part."""
        text = json.dumps([self.identity(), evaluator], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def to_toml(self) -> str:
        """The configuration as TOML text, as :func:`load_config` reads it."""
        return _to_toml(self.to_dict())


def _finite_number(value: object, key: str) -> float:
    """``value`` as a float; :class:`ConfigError` naming ``key`` unless it is a finite number.

    Booleans are not numbers here.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} = {brief(value)}, expected a finite number")
    try:
        number = float(value)
    except OverflowError:  # an integer of 400 digits
        raise ConfigError(f"{key} = {brief(value, 30)}, expected a finite number") from None
    if not math.isfinite(number):
        raise ConfigError(f"{key} = {value!r}, expected a finite number")
    return number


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
    problem = input_problem(path)
    if problem is not None and problem != "no such file":  # a FIFO would block, and so on
        raise ConfigError(f"{path}: {problem}")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: no such configuration file") from e
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"{path}: cannot read TOML: {e}") from e
    except RecursionError as e:  # arrays or tables nested beyond the parser's stack
        raise ConfigError(f"{path}: cannot read TOML: nested too deeply") from e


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
    duration = _finite_number(sw["duration"], "sweep.duration")
    if not duration > 0:
        raise ConfigError(f"sweep.duration = {duration}, must be > 0 [s]")
    seed = sw["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"sweep.seed = {seed!r}, expected an integer >= 0")
    threshold = _finite_number(rep["success_threshold"], "report.success_threshold")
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


def _check_magnitudes(target: TargetDistribution, base: BaseDistribution) -> None:
    """Refuse values beyond what a URDF may hold.

    The bounds are :data:`ffadapt.validation.MAX_MASS`, ``MAX_INERTIA`` and ``MAX_LENGTH``;
    larger values are typing errors whose draws overflow.
    """
    from ...validation import MAX_INERTIA, MAX_LENGTH, MAX_MASS

    limits = {"mass": (MAX_MASS, "kg"), "Ixx": (MAX_INERTIA, "kg m^2"),
              "Iyy": (MAX_INERTIA, "kg m^2"), "Izz": (MAX_INERTIA, "kg m^2"),
              "com_x": (MAX_LENGTH, "m"), "com_y": (MAX_LENGTH, "m"), "com_z": (MAX_LENGTH, "m"),
              "true_ratio": (1e3, "")}  # fmt: skip
    for section, dists in (("target", target), ("base", base)):
        for key, (limit, unit) in limits.items():
            d = getattr(dists, key, None)
            if d is None:
                continue
            values = [d.low, d.high] + ([d.mean, d.std] if d.kind == "normal" else [])
            if max(abs(v) for v in values) > limit:
                raise ConfigError(
                    f"{section}.{key}: values beyond {limit:g} {unit}".rstrip()
                    + " are not a body's"
                )


def _check_physical(target: TargetDistribution, base: BaseDistribution) -> None:
    """Every draw must be a rigid body: mass > 0, moments > 0, triangle inequality."""
    _check_magnitudes(target, base)
    pd = "non-positive principal moments (the inertia would not be positive definite)"
    for key, d, what in (
        ("target.mass", target.mass, "non-positive masses [kg]"),
        ("target.Ixx", target.Ixx, pd),
        ("target.Iyy", target.Iyy, pd),
        ("target.Izz", target.Izz, pd),
        ("base.true_ratio", base.true_ratio, "a true base of non-positive mass"),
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
    backend: str | None = None,
) -> SweepConfig:
    """The default configuration updated by the TOML file ``path`` and the overrides.

    Raises:
        ConfigError: unreadable file, unknown key, impossible range, bad override.
    """
    data = _read_toml(DEFAULT_CONFIG_PATH)
    source = str(DEFAULT_CONFIG_PATH)
    if path is not None:
        check_path(path, "--config")
        user = _read_toml(Path(path))
        source = str(path)
        bad = [k for k, v in user.items() if k in data and not isinstance(v, Mapping)]
        if bad:
            raise ConfigError(f"{source}: {bad[0]!r} must be a table ([{bad[0]}])")
        data = _merge(data, user)
    # the overrides come from the command line: checked here, so that an error names them
    # and not the configuration file
    if seed is not None:
        if (
            isinstance(seed, (bool, np.bool_))
            or not isinstance(seed, (int, np.integer))
            or seed < 0
        ):
            raise ConfigError(f"--seed {seed!r}: expected an integer >= 0")
        data["sweep"]["seed"] = int(seed)
    if duration is not None:
        if isinstance(duration, (bool, np.bool_)) or not isinstance(
            duration, (int, float, np.integer, np.floating)
        ):
            raise ConfigError(f"--duration {duration!r}: expected a number of seconds")
        try:
            duration = float(duration)
        except OverflowError:  # an integer of 400 digits from Python
            duration = math.inf
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError(f"--duration {duration!r}: must be a positive number of seconds")
        data["sweep"]["duration"] = float(duration)
    config = config_from_dict(data, source)
    if backend is not None:
        from ...sim.compiled import BACKENDS

        if backend not in BACKENDS:
            raise ConfigError(f"--backend {backend!r}: expected one of {BACKENDS}")
        config = dataclasses.replace(config, backend=backend)
    return config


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
