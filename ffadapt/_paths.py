"""Locations of the files that ship with ffadapt."""

from __future__ import annotations

from pathlib import Path

#: the repository's ``models/`` folder (ffadapt is installed in editable mode from it)
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"


def model_path(name: str) -> Path:
    """Path of a model shipped in ``models/`` (``name`` with or without ``.urdf``)."""
    p = MODELS_DIR / (name if name.endswith(".urdf") else f"{name}.urdf")
    return p
