"""A sweep's report: success per run, the one-line summary and the plots."""

from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ...outputs import write_atomic
from .evaluation import RUNS

#: the plots :func:`plot_sweep` writes into the sweep directory
PLOT_NAMES = ("sweep_errors.png", "sweep_vs_mass.png", "sweep_success.png")


def success(table: Any, threshold: float) -> np.ndarray:
    """Per row: not diverged and final-second RMS position error below ``threshold`` [m]."""
    err = table.column("final_second_rms_position_error").to_numpy(zero_copy_only=False)
    div = table.column("diverged").to_numpy(zero_copy_only=False)
    with np.errstate(invalid="ignore"):
        return ~div & (err < threshold)


def summary_line(table: Any, threshold: float) -> str:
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
        + _by_cause(table, div)
    )


def stop_reason_counts(table: Any) -> dict[str, dict[str, int]]:
    """Diverged runs per cause (``stop_reason``) and run label, most frequent cause first."""
    run = np.asarray(table.column("run").to_pylist())
    div = table.column("diverged").to_numpy(zero_copy_only=False)
    names = table.column_names
    reasons = np.asarray(
        table.column("stop_reason").to_pylist() if "stop_reason" in names else [""] * len(run)
    )
    counts: dict[str, dict[str, int]] = {}
    for reason in np.unique(reasons[div]):
        counts[str(reason) or "unknown"] = {r: int((div & (reasons == reason) & (run == r)).sum())
                                            for r in RUNS}  # fmt: skip
    return dict(sorted(counts.items(), key=lambda kv: -sum(kv[1].values())))


def _by_cause(table: Any, div: np.ndarray) -> str:
    if not div.any():
        return ""
    causes = ", ".join(f"{k} {sum(v.values())}" for k, v in stop_reason_counts(table).items())
    return f"; by cause: {causes}"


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
                # matplotlib's stub allows only a Sequence, but hist takes any array of edges
                bins=bins,  # type: ignore[arg-type]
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
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=120, format="png")
    return write_atomic(path, buffer.getvalue())
