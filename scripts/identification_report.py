"""What one revolution identifies (docs/studies.md, "What one revolution can identify").

    python scripts/identification_report.py              # both parts
    python scripts/identification_report.py --skip-noisy # the identifiability table only
    python scripts/identification_report.py --online     # and twenty closed-loop runs
    python scripts/identification_report.py --tumbling   # and the tumbling target
    python scripts/identification_report.py --from-truth # and the laws started from the truth

Part 1: ``practical`` and ``paper-excited`` (the paper's law, exact measurements, 32 s):
:func:`ffadapt.analysis.identifiability_report` and least squares on the momentum equation of
the run's true states. Part 2: one ``paper-noisy`` run of the paper's law (x1, seed 0) and
offline momentum least squares on its measurements, with one measured signal at a time
replaced by the truth (which one limits the fit).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

import ffadapt
from ffadapt.analysis import identifiability_report, identify_run, weighted_parameter_error
from ffadapt.analysis.excitation import parameter_scales
from ffadapt.scenarios import get_scenario


class _Replaced:
    """A run with some of its arrays replaced (everything else read from the run)."""

    def __init__(self, run: Any, **arrays: np.ndarray) -> None:
        self._run, self._arrays = run, arrays

    def __getattr__(self, name: str) -> Any:
        return self._arrays[name] if name in self._arrays else getattr(self._run, name)


def identifiability(name: str) -> None:
    sc = get_scenario(name)
    t0 = time.perf_counter()
    res = ffadapt.simulate(sc, True, record_dt=0.01)
    run = res.run
    r = identifiability_report(run, sc)
    fit = identify_run(run, sc.robot, sc.regressor, measured=False)
    D = parameter_scales(sc.a_true)
    planned = ((sc.a_nominal - sc.a_true) / D) @ r.directions_momentum[:, 0]
    tc = 1.0 / np.maximum(r.rates, 1e-300)
    print(f"== {name} ({time.perf_counter() - t0:.0f} s, {res.metadata.get('backend')} backend)")
    print(f"excitation {r.excitation:.3g}, reference {r.excitation_reference:.3g}, "
          f"ratio {r.excitation / r.excitation_reference:.3g}")  # fmt: skip
    print(f"scaled gain largest {r.scaled_gain.max():.3g}, smallest {r.scaled_gain.min():.3g}")
    for label, s in (("dynamics", r.singular_values_dynamics),
                     ("momentum", r.singular_values_momentum)):  # fmt: skip
        rank = int((s > 1e-9 * s[0]).sum())
        print(f"{label} rows: sigma {s[0]:.3g} / {s[-1]:.3g}, condition {s[0] / s[-1]:.3g}, "
              f"rank {rank} of {s.size}")  # fmt: skip
    print(f"rates {r.rates[0]:.3g} / {r.rates[-1]:.3g} 1/s; time constant <= 32 s: "
          f"{int((tc <= 32.0).sum())} directions")  # fmt: skip
    if r.error_momentum is not None:
        print(f"best-determined momentum direction: error {r.error_momentum[0]:.4f} "
              f"(planned model {planned:.4f})")  # fmt: skip
    law, ls = (weighted_parameter_error(x, sc.a_true) for x in (run.a_hat[-1], fit.a_hat))
    print(f"the paper's law: weighted error {law:.4f}; momentum LS on the true states: {ls:.2e}")


def noisy_fits() -> None:
    sc = get_scenario("paper-noisy").replace(sensor_seed=0)
    t0 = time.perf_counter()
    run = ffadapt.simulate(sc, True, record_dt=0.001).run
    print(f"== paper-noisy x1 seed 0, the paper's law ({time.perf_counter() - t0:.0f} s)")
    a = sc.a_true
    twist_m, twist = np.asarray(run.ee_twist_measured), np.asarray(run.ee_twist)
    true_linear = twist_m.copy()
    true_linear[:, :3] = twist[:, :3]
    differentiated = twist_m.copy()
    differentiated[:, :3] = np.gradient(np.asarray(run.ee_pose_measured)[:, :3], run.t, axis=0)
    noise = sc.velocity_noise(1e-3)
    err = twist_m[:, :3] - twist[:, :3]
    print("EE linear velocity error RMS [mm/s]", np.round(1e3 * np.sqrt((err**2).mean(0)), 2),
          "signal RMS", np.round(1e3 * np.sqrt((twist[:, :3] ** 2).mean(0)), 1))  # fmt: skip
    cases: list[tuple[str, Any, dict[str, Any]]] = [
        ("measurements, residual-weighted", run, {}),
        ("measurements, noise-model weights", run, {"velocity_std": noise}),
        ("true EE linear velocity", _Replaced(run, ee_twist_measured=true_linear), {}),
        ("true EE twist", _Replaced(run, ee_twist_measured=twist), {}),
        ("true EE pose", _Replaced(run, ee_pose_measured=np.asarray(run.ee_pose)), {}),
        ("true joint angles", _Replaced(run, phi_measured=np.asarray(run.phi)), {}),
        ("true joint rates", _Replaced(run, dphi_measured=np.asarray(run.dphi)), {}),
        ("EE linear velocity d/dt measured position, 0.25 Hz",
         _Replaced(run, ee_twist_measured=differentiated), {"cutoff": 0.25}),
        ("first-moment rows (O4)", run, {"linear": "first-moment"}),
        ("first-moment rows (O4), pose delayed 1 ms", run,
         {"linear": "first-moment", "pose_delay": 1e-3}),
    ]  # fmt: skip
    for label, r, options in cases:
        e = identify_run(r, sc.robot, sc.regressor, **options).a_hat
        com = 1e3 * (e[11:14] / e[10] - a[11:14] / a[10]) if e[10] > 0 else np.full(3, np.nan)
        w = weighted_parameter_error(e, a)
        print(f"{label:52s} masses {e[0]:7.2f} {e[10]:7.2f} kg, target CoM error "
              f"{np.round(com, 1)} mm, weighted {w:.4f}", flush=True)  # fmt: skip


#: the two controllers on the first-moment rows: label and options
FIRST_MOMENT_RUNS = {"momentum_identification": {}, "composite": {"rows": "first-moment"}}


def _online_row(label: str, scale: float, seed: int, planned: str) -> dict[str, Any]:
    from ffadapt.studies.rivals import RunSpec, run_row

    spec = RunSpec(label=label, scale=scale, planned=planned, seed=seed,
                   options=FIRST_MOMENT_RUNS[label])  # fmt: skip
    return run_row(spec)


def online(scales: tuple[float, ...] = (1.0,)) -> None:
    """Both controllers on the first-moment rows, closed loop: each noise scale, seeds 0-4,
    both planned models, 32 s each (the study's runs, on two processes)."""
    from concurrent.futures import ProcessPoolExecutor

    jobs = [(label, scale, seed, planned) for scale in scales for label in FIRST_MOMENT_RUNS
            for planned in ("paper", "above") for seed in range(5)]  # fmt: skip
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(pool.map(_online_row, *zip(*jobs)))
    print(f"== online first-moment rows ({time.perf_counter() - t0:.0f} s wall)")
    for (label, scale, seed, planned), r in zip(jobs, rows):
        end = "complete" if r["complete"] else f"stop at {r['t_end']:.1f} s ({r['stop_reason']})"

        def mm(x: Any) -> str:  # a figure in mm; "n/a" where the row has none (no mass)
            return "n/a" if x is None or not np.isfinite(x) else f"{1e3 * x:.1f}"

        rms = mm(r["final_second_rms_position_error"]), mm(r["rms_position_error"])
        com = mm(r["identified_base_com_error"]), mm(r["identified_target_com_error"])
        print(f"{label} x{scale:g} {planned:5s} seed {seed}: {end}; final-second / whole-run "
              f"RMS {rms[0]} / {rms[1]} mm; identified masses {r['identified_base_mass']:.2f} "
              f"{r['identified_target_mass']:.2f} kg, CoM errors {com[0]} {com[1]} mm, weighted "
              f"{r['identified_weighted_parameter_error']:.4f}", flush=True)  # fmt: skip


def from_truth() -> None:
    """The paper's law and the baseline started from the true parameters: x1, seeds 0-4."""
    from ffadapt.studies.rivals import RunSpec, _scenario

    print("== started from the true parameters, paper-noisy x1")
    for seed in range(5):
        sc = _scenario(RunSpec(label="adaptive", scale=1.0, planned="paper", seed=seed))
        sc = sc.with_parameters(a_nominal=sc.a_true)
        for adaptive in (True, False):
            res = ffadapt.simulate(sc, adaptive, record_dt=0.01)
            run = res.run
            err = np.linalg.norm(run.ee_pose[:, :3] - run.ee_pose_des[:, :3], axis=1)
            last = run.t >= run.t[-1] - 1.0
            end = "complete" if res.complete else res.message
            print(f"seed {seed} {'adaptive' if adaptive else 'non-adaptive':12s}: {end}; "
                  f"final-second / whole-run RMS {1e3 * np.sqrt(np.mean(err[last] ** 2)):.1f} / "
                  f"{1e3 * np.sqrt(np.mean(err**2)):.1f} mm; target mass "
                  f"{run.a_hat[-1][10]:.1f} kg", flush=True)  # fmt: skip


def tumbling() -> None:
    """``paper-tumbling`` (x1, seed 0): the paper's law, then offline (O4) with the momentum."""
    sc = get_scenario("paper-tumbling").replace(sensor_seed=0)
    t0 = time.perf_counter()
    res = ffadapt.simulate(sc, True, record_dt=1e-3)
    run, h = res.run, np.asarray(sc.initial_momentum)
    drift = float(np.abs(run.momentum - h).max())
    print(f"== paper-tumbling x1 seed 0, the paper's law ({time.perf_counter() - t0:.0f} s): "
          f"{'complete' if res.complete else res.message}; |h| = {np.linalg.norm(h):.3f}, "
          f"momentum kept to {drift:.1e}")  # fmt: skip
    # the pose delayed by the encoders' latency in both (on exact states it misaligns them)
    for label, options in (("measurements", {}), ("exact states", {"measured": False})):
        fit = identify_run(run, sc.robot, sc.regressor, linear="first-moment",
                           pose_delay=1e-3, **options)  # fmt: skip
        assert fit.h0 is not None
        e, a = fit.a_hat, sc.a_true
        rel = np.linalg.norm(fit.h0 - h) / np.linalg.norm(h)
        w = weighted_parameter_error(e, a)
        print(f"first-moment rows, {label}: masses {e[0]:.2f} {e[10]:.2f} kg, weighted "
              f"{w:.4f}, momentum error {100 * rel:.2f} % of |h|")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--skip-noisy", action="store_true")
    p.add_argument("--online", action="store_true", help="also the closed-loop first-moment runs")
    p.add_argument("--online-scales", type=float, nargs="+", default=[1.0],
                   help="noise scales of the --online runs (default 1)")  # fmt: skip
    p.add_argument("--tumbling", action="store_true", help="also the tumbling target")
    p.add_argument("--from-truth", action="store_true",
                   help="also the paper's law and the baseline started from the truth")  # fmt: skip
    args = p.parse_args(argv)
    for name in ("practical", "paper-excited"):
        identifiability(name)
    if not args.skip_noisy:
        noisy_fits()
    if args.tumbling:
        tumbling()
    if args.online:
        online(tuple(args.online_scales))
    if args.from_truth:
        from_truth()
    return 0


if __name__ == "__main__":
    sys.exit(main())
