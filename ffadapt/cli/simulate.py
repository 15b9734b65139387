"""``ffadapt simulate``: the paper's experiment, adaptive against non-adaptive."""

from __future__ import annotations

import argparse
import sys

from ..scenarios.catalog import SCENARIOS


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subparser to ``sub``, with :func:`run` as its ``func``."""
    p = sub.add_parser(
        "simulate",
        help="simulate a scenario with and without adaptation; write run files and Figs. 4-6",
        description="Simulate a scenario with and without adaptation and write, in --out: "
        "robot.urdf, adaptive/trajectory.npz, non_adaptive/trajectory.npz, summary.json, "
        "fig4_trajectory, fig5_error, fig6_parameters.",
    )
    p.add_argument(
        "--scenario",
        default="practical",
        metavar="NAME",
        help=f"scenario name (default: practical; known: {', '.join(sorted(SCENARIOS))})",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated time [s] (default: the scenario's)",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=None,
        metavar="S",
        help="integration step [s] (default: the scenario's)",
    )
    p.add_argument(
        "--mode",
        choices=("continuous", "sampled"),
        default=None,
        help="controller inside RK4 (continuous) or at --control-rate with torque held (sampled)",
    )
    p.add_argument(
        "--control-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="controller rate in sampled mode [Hz] (default 1000)",
    )
    p.add_argument(
        "--adapt",
        choices=("both", "on", "off"),
        default="both",
        help="run every controller of the scenario (both, the default: adaptive and "
        "non-adaptive, and the acceleration-based one where the scenario has it), only the "
        "adaptive one (on) or only the non-adaptive one (off)",
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output directory (default: runs/<scenario>)"
    )
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png", help="figure format")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="N",
        help="seed of the scenario's random choices (scenarios that have any, e.g. random-target)",
    )
    p.add_argument(
        "--backend",
        choices=("auto", "compiled", "python"),
        default="auto",
        help="who runs the closed loop: the compiled core, the Python reference, or auto "
        "(compiled where it is built; default)",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no log lines")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate the scenario's runs and write the run directory; returns the exit code 0.

    With ``--backend compiled`` a missing core is reported before any work. Unless
    ``--quiet``, log lines go to stderr and, at the end, what was written and each run's
    position and orientation errors to stdout.
    """
    from ..scenarios.catalog import get_scenario
    from ..studies.comparison import run_comparison

    if args.backend == "compiled":
        from ..sim.compiled import core

        core()  # BackendUnavailable (how to build it) before any work
    scenario = get_scenario(args.scenario, seed=args.seed)
    out = args.out if args.out is not None else f"runs/{args.scenario}"

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr)

    settings = {
        k: v
        for k, v in (
            ("duration", args.duration),
            ("dt", args.dt),
            ("mode", args.mode),
            ("control_rate", args.control_rate),
        )
        if v is not None
    }
    results = run_comparison(
        scenario,
        out,
        adapt=args.adapt,
        fmt=args.format,
        force=args.force,
        progress=not args.quiet,
        log=log,
        extra_metadata={"seed": args.seed},
        backend=args.backend,
        **settings,
    )
    if not args.quiet:
        runs = ", ".join(f"{k}/trajectory.npz" for k in results)
        print(f"wrote {out}: robot.urdf, {runs}, summary.json, figures")
        for label, r in results.items():
            m = r.metrics
            print(
                f"{label:>13s}: RMS position error {1e3 * m['rms_position_error']:.3f} mm, "
                f"final-second RMS {1e3 * m['final_second_rms_position_error']:.3f} mm, "
                f"final orientation error {m['final_orientation_error']:.3g} rad"
            )
    return 0
