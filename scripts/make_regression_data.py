#!/usr/bin/env python
"""Regenerate the saved runs of ``tests/data/`` — only with ``--write``.

Without ``--write`` it re-simulates every case and prints how far the saved files are from
the new runs (what the regression test checks), writing nothing.

    python scripts/make_regression_data.py           # compare only
    python scripts/make_regression_data.py --write   # overwrite tests/data/*.npz
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from regression_cases import CASES, DATA_DIR, path_of, simulate_case

from ffadapt.analysis import load_run, save_run
from ffadapt.exceptions import RunFileError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--write", action="store_true", help="overwrite the saved runs")
    args = parser.parse_args(argv)
    DATA_DIR.mkdir(exist_ok=True)
    for name in CASES:
        result = simulate_case(name)
        if not result.complete:
            print(f"{name}: run stopped early ({result.message}); not saved", file=sys.stderr)
            return 1
        path = path_of(name)
        if path.exists():
            try:
                old = load_run(path)
            except RunFileError as e:  # e.g. written before a key was added to run files
                print(f"{name}: the saved run cannot be read ({e.problem})")
            else:
                dev = max(
                    float(np.max(np.abs(getattr(old, k) - getattr(result.run, k))))
                    for k in ("ee_pose", "phi", "dphi", "tau", "a_hat")
                )
                print(f"{name}: largest difference from the saved run {dev:.3g}")
        else:
            print(f"{name}: no saved run yet")
        if args.write:
            save_run(path, result.run)
            print(f"  wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
