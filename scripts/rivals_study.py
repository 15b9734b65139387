"""The paper among its rivals (docs/studies.md): tune the acceleration-based rival, run the study.

    python scripts/rivals_study.py --out runs/rivals              # tuning, then the study
    python scripts/rivals_study.py --out runs/rivals --no-tune    # the study with tuning.json
    python scripts/rivals_study.py --out runs/rivals --scales 1 5 # some noise levels first
    python scripts/rivals_study.py --out runs/tumbling --scenario paper-tumbling \
        --tuning runs/rivals/tuning.json --scales exact 1           # the tumbling target

Both steps resume where they stopped (rows.jsonl, tuning.jsonl in --out). Writes
--out/tuning.json, --out/study.json, --out/tables.md and --out/study.png, and prints the
wall time of each step.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ffadapt.studies import rivals


def _scale(text: str) -> float | str:
    """A noise level: ``exact`` or a number >= 0 (x the servicer's levels)."""
    if text == "exact":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number or 'exact'") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("runs/rivals"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-tune", action="store_true", help="use --out/tuning.json as it is")
    p.add_argument(
        "--tuning",
        type=Path,
        default=None,
        help="use this tuning.json (e.g. another study's) instead of tuning (implies --no-tune)",
    )
    p.add_argument(
        "--scenario",
        default="paper-noisy",
        help="the scenario of every run (default paper-noisy; paper-tumbling: the tumbling target)",
    )
    p.add_argument("--seeds", type=int, nargs="+", default=list(rivals.DEFAULT_SEEDS))
    p.add_argument(
        "--tuning-seeds",
        type=int,
        nargs="+",
        default=[100],
        help="seeds of the tuning runs (held out of the study's)",
    )
    p.add_argument("--duration", type=float, default=32.0)
    p.add_argument("--labels", nargs="+", default=None)
    p.add_argument(
        "--scales",
        nargs="+",
        type=_scale,
        default=None,
        help="noise levels to run, in this order (numbers, or 'exact'; default all)",
    )
    args = p.parse_args(argv)
    from ffadapt.scenarios.catalog import SCENARIOS

    if args.scenario not in SCENARIOS:
        p.error(f"--scenario {args.scenario!r}: expected one of {', '.join(SCENARIOS)}")
    if args.tuning is not None and not args.tuning.is_file():
        p.error(f"--tuning {args.tuning}: no such file")
    args.out.mkdir(parents=True, exist_ok=True)
    log = print
    t0 = time.perf_counter()
    if args.tuning is None and not args.no_tune:
        rivals.rival_tuning(args.out, scenario=args.scenario, seeds=args.tuning_seeds,
                            duration=args.duration, workers=args.workers, log=log)  # fmt: skip
        log(f"tuning: {time.perf_counter() - t0:.0f} s")
    best = rivals.best_settings(args.out / "tuning.json" if args.tuning is None else args.tuning)
    t1 = time.perf_counter()
    scales = (
        rivals.DEFAULT_SCALES
        if args.scales is None
        else tuple("exact" if x == "exact" else float(x) for x in args.scales)
    )
    specs = rivals.study_specs(scenario=args.scenario, labels=args.labels, seeds=args.seeds,
                               duration=args.duration, scales=scales,
                               options={"acceleration_based": best})  # fmt: skip
    rows = rivals.run_specs(specs, args.out / "rows.jsonl", workers=args.workers, log=log)
    log(f"study: {len(rows)} runs, {time.perf_counter() - t1:.0f} s")
    (args.out / "study.json").write_text(
        json.dumps({"best": {str(k): v for k, v in best.items()}, "rows": rows}, indent=1)
    )
    (args.out / "tables.md").write_text(rivals.markdown_tables(rows))
    rivals.plot_study(rows, args.out / "study.png")
    print(rivals.markdown_tables(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
