"""The README's Python API example runs (docs/example_api.py, with its short duration), and
CI runs the README's two quickstart commands as they are written."""

from __future__ import annotations

import os
import re
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_python_example_runs(tmp_path: Path, capsys) -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    example = (ROOT / "docs" / "example_api.py").read_text(encoding="utf-8")
    body = example.split('"""', 2)[2].strip()
    assert body in readme, "README's Python example differs from docs/example_api.py"
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        runpy.run_path(str(ROOT / "docs" / "example_api.py"), run_name="__main__")
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "adaptive: final position error" in out
    assert (tmp_path / "pd_trajectory.npz").is_file()


def test_ci_runs_the_quickstart_commands_as_written() -> None:
    """The two ``bash`` blocks of the README's Quickstart are lines of .ci/run, verbatim."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    quickstart = readme.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)\n```", quickstart, flags=re.S)
    assert len(commands) == 2, commands
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    for command in commands:
        assert command.strip() in (line.strip() for line in ci), command
