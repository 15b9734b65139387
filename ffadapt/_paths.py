"""Locations of the files that ship inside the ffadapt package.

The files are the robots in ``ffadapt/robot/models`` and the default sweep in
``ffadapt/studies/sweep``, found with :mod:`importlib.resources` so that they are there whether
ffadapt runs from a checkout, an editable install or a wheel.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def package_file(*parts: str) -> Path:
    """Path of a file shipped in the package: ``package_file("robot", "models", "chaser.urdf")``.

    ffadapt is installed as plain files (never zipped), so the resource is a file on disk.
    """
    return Path(str(resources.files("ffadapt").joinpath(*parts)))


def model_path(name: str) -> Path:
    """Path of a model shipped in ``ffadapt/models/`` (``name`` with or without ``.urdf``)."""
    return package_file("robot", "models", name if name.endswith(".urdf") else f"{name}.urdf")
