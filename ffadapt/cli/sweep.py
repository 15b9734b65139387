"""``ffadapt sweep``: a Monte Carlo robustness sweep, adaptive against non-adaptive.

    ffadapt sweep --n 200 [--config FILE] [--scheduler local|tcp://HOST:PORT] [--out DIR]
                  [--seed N] [--duration S] [--csv] [--workers W] [--quiet] [--force]

See :mod:`ffadapt.studies.sweep`. Bad configuration, another sweep's directory or an unreachable
scheduler are reported before any draw is evaluated (exit code 2).
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subparser to ``sub``, with :func:`run` as its ``func``."""
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo sweep over targets and base errors, with and without adaptation",
        description=(
            "Draw N targets (mass, inertia, CoM) and base errors, simulate each with and "
            "without adaptation, and write OUT/sweep.parquet (one row per draw and run) and "
            "plots. Restarting with the same OUT resumes: only missing draws are run."
        ),
    )
    p.add_argument("--n", type=int, default=200, metavar="N", help="number of draws (200)")
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="TOML file overriding ffadapt/data/sweep_default.toml",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="local|tcp://HOST:PORT",
        help="run on Dask: 'local' starts a LocalCluster, an address connects to a "
        "scheduler (default: a local process pool)",
    )
    p.add_argument(
        "--out", default="runs/sweep", metavar="DIR", help="output directory (default: runs/sweep)"
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="N",
        help="root seed of the draws (default: the config's, 0)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated time of each run [s] (default: the config's)",
    )
    p.add_argument("--csv", action="store_true", help="also write OUT/sweep.csv")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="W",
        help="local processes (default: one per core)",
    )
    p.add_argument(
        "--backend",
        choices=("auto", "compiled", "python"),
        default=None,
        help="who simulates the runs (default auto: the compiled core where it is built)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--force", action="store_true", help="discard results of another configuration in OUT"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the sweep in ``--out`` and print its summary; returns the exit code 0."""
    from ..studies import sweep  # Dask and the figures: imported by the command, not the parser

    config = sweep.load_config(
        args.config, seed=args.seed, duration=args.duration, backend=args.backend
    )
    result = sweep.run_sweep(
        config,
        args.n,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.quiet,
        force=args.force,
        csv=args.csv,
    )
    print(result.summary)
    print(f"table: {result.out / 'sweep.parquet'}")
    return 0
