"""The figures leave matplotlib's process-wide state alone."""

from __future__ import annotations

import os
import subprocess
import sys


def test_importing_the_figures_keeps_the_backend() -> None:
    # a fresh process: this one may have imported ffadapt.analysis.plots already
    code = (
        "import matplotlib; before = matplotlib.get_backend(); "
        "import ffadapt.analysis.plots, ffadapt.studies.sweep; "
        "print(before, matplotlib.get_backend(), 'matplotlib.pyplot' in __import__('sys').modules)"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}  # any non-default backend that needs no display
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["svg", "svg", "False"]
