"""The paper's figures from run files: Fig. 4 (trajectory), Fig. 5 (error), Fig. 6 (parameters).

Each function takes runs by label (``{"adaptive": run, "non_adaptive": run}``, values are
:class:`~ffadapt.analysis.runfile.Run` objects or mappings of their arrays) and returns a matplotlib
``Figure`` (built directly, without pyplot, so that importing this module leaves the
process's matplotlib backend alone); :func:`write_figures` saves all three.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state

from ..exceptions import ConfigError
from ..outputs import write_atomic
from ..validation import brief, check_path, whole
from .metrics import orientation_error_angle, position_error

#: colours and styles as in the paper's figures: desired red, non-adaptive green, adaptive blue
STYLE = {
    "desired": {"color": "tab:red", "lw": 1.5, "label": "desired"},
    "adaptive": {"color": "tab:blue", "lw": 1.2, "label": "adaptive"},
    "non_adaptive": {"color": "tab:green", "lw": 1.2, "ls": "--", "label": "non-adaptive"},
    "acceleration_based": {
        "color": "tab:purple",
        "lw": 1.2,
        "ls": "-.",
        "label": "acceleration-based",
    },
    "momentum_identification": {
        "color": "tab:orange",
        "lw": 1.2,
        "ls": ":",
        "label": "momentum identification",
    },
    "composite": {"color": "tab:brown", "lw": 1.2, "ls": (0, (5, 1)), "label": "composite"},
}


def _arrays(run: Any) -> Mapping[str, np.ndarray]:
    return run.to_arrays() if hasattr(run, "to_arrays") else run


def _style(label: str) -> dict[str, Any]:
    return dict(STYLE.get(label, {"label": label}))


def fig4_trajectory(runs: Mapping[str, Any]) -> Figure:
    """3-D end-effector paths: desired, adaptive, non-adaptive (paper Fig. 4)."""
    fig = Figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    first = _arrays(next(iter(runs.values())))
    d = first["ee_pose_des"][:, :3]
    ax.plot(d[:, 0], d[:, 1], d[:, 2], **_style("desired"))
    for label, run in runs.items():
        p = _arrays(run)["ee_pose"][:, :3]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], **_style(label))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("End-effector trajectory (world frame)")
    pts = np.vstack([d] + [_arrays(r)["ee_pose"][:, :3] for r in runs.values()])
    center, span = pts.mean(axis=0), max(np.ptp(pts, axis=0).max(), 0.1) / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), center):
        setter(c - span, c + span)
    ax.legend(loc="upper left")
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.94)
    return fig


def fig5_error(runs: Mapping[str, Any]) -> Figure:
    """Position and orientation error norms against time (paper Fig. 5)."""
    fig = Figure(figsize=(6.4, 5.0))
    ax_p, ax_o = fig.subplots(2, 1, sharex=True)
    for label, run in runs.items():
        a = _arrays(run)
        ax_p.plot(a["t"], 1e3 * position_error(a), **_style(label))
        ax_o.plot(a["t"], np.rad2deg(orientation_error_angle(a)), **_style(label))
    ax_p.set_ylabel("position error [mm]")
    ax_o.set_ylabel("orientation error [deg]")
    ax_o.set_xlabel("t [s]")
    for ax, floor in ((ax_p, 1e-3), (ax_o, 1e-4)):  # [mm], [deg]: below is round-off
        ax.set_yscale("log")
        ax.set_ylim(bottom=floor)
        ax.grid(True, which="both", alpha=0.3)
    ax_p.legend()
    ax_p.set_title("Tracking error")
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.1, top=0.94, hspace=0.12)
    return fig


def fig6_parameters(runs: Mapping[str, Any]) -> Figure:
    """Mass and principal-axis inertias of base and target: estimates against truth (Fig. 6).

    Inertias are about the link frame origin (the geometric centre), the linear parameters
    the controller adapts.
    """
    cols = (
        ("mass [kg]", 0),
        ("$I_{xx}$ [kg m$^2$]", 4),
        ("$I_{yy}$ [kg m$^2$]", 6),
        ("$I_{zz}$ [kg m$^2$]", 9),
    )
    fig = Figure(figsize=(11.0, 4.8))
    axes = fig.subplots(2, 4, sharex=True)
    for row, body in enumerate(("base", "target")):
        for col, (name, k) in enumerate(cols):
            ax = axes[row, col]
            truth = None
            for label, run in runs.items():
                a = _arrays(run)
                ax.plot(a["t"], a["a_hat"][:, 10 * row + k], **_style(label))
                truth = a["a_true"][10 * row + k]
            if truth is not None:
                ax.axhline(truth, color="k", lw=0.8, ls=":", label="true")
            ax.set_title(f"{body} {name}", fontsize=9)
            ax.grid(True, alpha=0.3)
            if row == 1:
                ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Parameter estimates")
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.1, top=0.88, wspace=0.38, hspace=0.3)
    return fig


#: the formats :func:`write_figures` writes
FORMATS = ("png", "pdf", "svg")

FIGURES = {
    "fig4_trajectory": fig4_trajectory,
    "fig5_error": fig5_error,
    "fig6_parameters": fig6_parameters,
}


def figure_names(fmt: str = "png") -> list[str]:
    """The file names :func:`write_figures` writes."""
    return [f"{name}.{fmt}" for name in FIGURES]


def write_figures(
    runs: Mapping[str, Any], out_dir: str | Path, fmt: str = "png", dpi: int = 120
) -> list[Path]:
    """Write Figs. 4-6 as ``out_dir/<name>.<fmt>``; returns the paths.

    Each file is replaced whole (:func:`ffadapt.outputs.write_atomic`). Without runs (e.g.
    every run stopped before its second row) there is nothing to draw: nothing is written.
    """
    out: list[Path] = []
    if not isinstance(runs, Mapping):
        raise ConfigError(f"runs: expected a mapping of runs by label, got {brief(runs)}")
    if not isinstance(fmt, str) or fmt not in FORMATS:
        raise ConfigError(f"figure format must be one of {', '.join(FORMATS)}, got {brief(fmt)}")
    dpi = whole(dpi, "dpi", low=10, high=2400)
    for label, run in runs.items():
        if not (hasattr(run, "to_arrays") or isinstance(run, Mapping)):
            raise ConfigError(f"runs[{label!r}]: expected a Run or its arrays, got {brief(run)}")
    check_path(out_dir, "out_dir")
    if not runs:
        return out
    for name, make in FIGURES.items():
        fig = make(runs)
        buffer = io.BytesIO()
        fig.savefig(buffer, dpi=dpi, format=fmt)
        out.append(write_atomic(Path(out_dir) / f"{name}.{fmt}", buffer.getvalue()))
    return out
