"""``ffadapt bench``: the closed loop against the Pinocchio floor (:mod:`ffadapt.studies.bench`).

Usage: ``ffadapt bench [--quick] [--json FILE] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..exceptions import ConfigError
from ..outputs import check_output_file, write_atomic
from ..validation import finite_or_null


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bench`` subparser to ``sub``, with :func:`run` as its ``func``."""
    p = sub.add_parser(
        "bench",
        help="time the controller and the closed loop against the bare Pinocchio calls",
        description=(
            "Time, in one process with warm-up and medians over repetitions: the Pinocchio "
            "floor of one controller evaluation (crba, computeCoriolisMatrix, the uncertain "
            "bodies' Jacobians) and of one plant evaluation (aba); one controller evaluation; "
            "one closed-loop RK4 step in continuous and in sampled (1 kHz) mode; the paper "
            "scenario's real-time factor in both modes; the same for synthetic arms of 7, 14 "
            "and 28 joints with the fitted exponent of cost against n; for the compiled core "
            "(floors timed in a C++ loop) and the Python reference side by side. Prints a table."
        ),
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a short run (seconds) for smoke tests; figures only indicative",
    )
    p.add_argument("--json", default=None, metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--force", action="store_true", help="replace an existing --json file")
    p.add_argument(
        "--repeat",
        type=int,
        default=None,
        metavar="N",
        help="samples per timed item (default 30, --quick 3)",
    )
    p.add_argument(
        "--backend",
        choices=("auto", "compiled", "python"),
        default="auto",
        help="measure the compiled core, the Python reference, or both where the core is "
        "built (auto, default); the compiled figures are the JSON's top-level keys, the Python "
        "ones under 'python'",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print its table (and the ``--json`` file); returns the exit code 0.

    Progress goes to stderr. A bad ``--repeat`` or a ``--json`` path that is someone else's
    file is refused before anything is measured.
    """
    from ..studies.bench import MAX_REPEAT, Settings, format_table, run_benchmark

    if args.repeat is not None and not 1 <= args.repeat <= MAX_REPEAT:
        raise ConfigError(
            f"--repeat must be a positive number of samples, at most {MAX_REPEAT}, "
            f"got {args.repeat}"
        )
    if args.json is not None:  # before the measurements: someone's file is not replaced
        check_output_file(args.json, force=args.force, what="--json file")
    if args.quick:
        settings = Settings.quick(args.repeat)
    else:
        settings = Settings() if args.repeat is None else Settings(repeat=args.repeat)
    results = run_benchmark(
        settings, log=lambda msg: print(msg, file=sys.stderr), backend=args.backend
    )
    print(format_table(results))
    if args.json is not None:
        path = Path(args.json)
        text = json.dumps(finite_or_null(results), indent=2, allow_nan=False)
        write_atomic(path, text + "\n")  # OutputError (one line) where it cannot be written
        print(f"wrote {path}")
    return 0
