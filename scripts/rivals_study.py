"""The paper among its rivals (docs/studies.md): tune the acceleration-based rival, run the study.

    python scripts/rivals_study.py --out runs/rivals              # tuning, then the study
    python scripts/rivals_study.py --out runs/rivals --no-tune    # the study with tuning.json
    python scripts/rivals_study.py --out runs/rivals --scales 1 5 # some noise levels first
    python scripts/rivals_study.py --out runs/tumbling --scenario paper-tumbling \
        --tuning runs/rivals/tuning.json --scales exact 1           # the tumbling target
    python scripts/rivals_study.py --out runs/angular --tuning runs/rivals/tuning.json \
        --scales 1 --labels momentum_identification \
        --options momentum_identification '{"angular_information": 0.24}'  # other settings
    python scripts/rivals_study.py --out runs/effort2 --tuning runs/rivals/tuning.json \
        --scales 1 --effort-scale 2                                # 100 N m effort limits

Both steps resume where they stopped (rows.jsonl, tuning.jsonl in --out). Writes
--out/tuning.json, --out/study.json, --out/tables.md and --out/study.png, and prints the
wall time of each step.
"""

from __future__ import annotations

import argparse
import json
import math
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
    p.add_argument(
        "--effort-scale",
        type=float,
        default=1.0,
        help="factor on every joint's effort limit (default 1: the URDF's 50 N m)",
    )
    p.add_argument("--labels", nargs="+", default=None)
    p.add_argument(
        "--options",
        nargs=2,
        action="append",
        default=[],
        metavar=("LABEL", "JSON"),
        help="settings of one controller at every level (over the tuned ones), e.g. "
        "--options momentum_identification '{\"angular_information\": 0.24}'",
    )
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
    if not (math.isfinite(args.effort_scale) and args.effort_scale > 0):
        p.error(f"--effort-scale {args.effort_scale}: expected a finite number > 0")
    if args.tuning is not None and not args.tuning.is_file():
        p.error(f"--tuning {args.tuning}: no such file")
    from ffadapt.scenarios.scenario import RUN_LABELS

    extra: dict[str, dict[str, object]] = {}
    for label, text in args.options:
        if label not in RUN_LABELS:
            p.error(f"--options {label}: expected one of {', '.join(RUN_LABELS)}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError as e:
            p.error(f"--options {label} {text!r}: not JSON ({e.msg})")
        if not isinstance(value, dict):
            p.error(f"--options {label} {text!r}: expected a JSON object of settings")
        extra.setdefault(label, {}).update(value)
    if extra:  # refused here, before any run, rather than in every run
        from ffadapt.exceptions import ConfigError
        from ffadapt.scenarios import get_scenario

        sc = get_scenario(args.scenario)
        for label, settings in extra.items():
            try:
                sc.make_controller(label, **settings)
            except (ConfigError, TypeError) as e:
                p.error(f"--options {label}: {str(e).splitlines()[0]}")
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
    options: dict[str, dict[float | str, dict[str, object]]] = {"acceleration_based": best}
    for label, settings in extra.items():
        tuned = options.get(label, {})
        options[label] = {s: {**tuned.get(s, {}), **settings} for s in scales}
    specs = rivals.study_specs(scenario=args.scenario, labels=args.labels, seeds=args.seeds,
                               duration=args.duration, scales=scales,
                               options=options, effort_scale=args.effort_scale)  # fmt: skip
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
