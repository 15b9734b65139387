#!/usr/bin/env python
"""The noise study of docs/studies.md: paper-noisy at several noise scales.

    python scripts/noise_study.py --out docs/noise            # 5 scales x 3 seeds x 3 runs
    python scripts/noise_study.py --scales 0 1 --seeds 0 --duration 5 --out /tmp/ns

Writes OUT/noise_study.json (every run) and OUT/noise_study.png, and prints the medians.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ffadapt.exceptions import FFAdaptError
from ffadapt.outputs import check_output_file
from ffadapt.studies import noise_study, plot_noise_study
from ffadapt.studies.noise import DEFAULT_SCALES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--scales", type=float, nargs="+", default=list(DEFAULT_SCALES))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--duration", type=float, default=None, metavar="S")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--force", action="store_true", help="replace an earlier study's files")
    args = parser.parse_args(argv)
    try:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        table = check_output_file(out / "noise_study.json", force=args.force)
        figure = check_output_file(out / "noise_study.png", force=args.force)
        study = noise_study(args.scales, args.seeds, args.duration, workers=args.workers,
                            log=lambda m: print(m, file=sys.stderr))  # fmt: skip
    except FFAdaptError as e:
        print(f"noise_study: error: {e}", file=sys.stderr)
        return 2
    table.write_text(study.to_json() + "\n", encoding="utf-8")
    plot_noise_study(study, figure)
    runs = list(dict.fromkeys(r["run"] for r in study.rows))
    print(
        f"{'scale':>6s} "
        + " ".join(f"{r:>20s}" for r in runs)
        + "   (final-second RMS [mm] / weighted parameter error)"
    )
    for s in study.settings["scales"]:
        cells = []
        for r in runs:
            e = study.median(r, "final_second_rms_position_error")[s] * 1e3
            w = study.median(r, "final_weighted_parameter_error")[s]
            cells.append(f"{e:9.3g} / {w:8.3g}")
        print(f"{s:6g} " + " ".join(f"{c:>20s}" for c in cells))
    print(f"wrote {table} and {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
