"""The compiled core's sources (``cpp/``) are formatted by the repository's ``.clang-format``.

The style is Pinocchio's own; the check uses the clang-format of the ``test`` extra
(``pyproject.toml`` pins it: formatters of other major versions place some breaks
differently), and skips with the reason where that one is not installed. To format:
``clang-format -i $(git ls-files 'cpp/*.cpp' 'cpp/*.hpp')``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
SOURCES = sorted(p for ext in ("cpp", "hpp") for p in (ROOT / "cpp").rglob(f"*.{ext}"))


def pinned_version() -> str:
    """The clang-format version of the ``test`` extra (``clang-format==X.Y.Z``)."""
    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]["test"]
    pins = [r.split("==", 1)[1].strip() for r in extra if r.startswith("clang-format==")]
    assert len(pins) == 1, f"the test extra pins clang-format once, got {extra}"
    return pins[0]


def installed_version(exe: str) -> str:
    """``X.Y.Z`` of ``exe --version``."""
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=True).stdout
    found = re.search(r"version (\d+\.\d+\.\d+)", out)
    return found.group(1) if found else out.strip()


def test_the_style_file_and_sources_exist() -> None:
    assert (ROOT / ".clang-format").is_file()
    assert len(SOURCES) >= 10, SOURCES


def test_cpp_sources_are_formatted() -> None:
    exe = shutil.which("clang-format")
    pinned = pinned_version()
    if exe is None:
        pytest.skip(f"clang-format is not installed (pip install clang-format=={pinned})")
    found = installed_version(exe)
    if found.split(".")[0] != pinned.split(".")[0]:
        pytest.skip(f"clang-format {found} at {exe}; the style is checked with {pinned}")
    res = subprocess.run(
        [exe, "--dry-run", "--Werror", *map(str, SOURCES)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    bad = sorted({line.split(":", 1)[0] for line in res.stderr.splitlines() if ": error:" in line})
    assert res.returncode == 0, f"not formatted as .clang-format says (clang-format -i): {bad}"
