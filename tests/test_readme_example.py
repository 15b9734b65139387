"""The README's Python API example runs (docs/example_api.py, with its short duration), and
CI runs the README's two quickstart commands as they are written."""

from __future__ import annotations

import ast
import os
import re
import runpy
from pathlib import Path

from ffadapt.studies.bench_cases import JointPD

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


def _methods(tree: ast.ClassDef) -> dict[str, str]:
    """Each method's body without its docstring, as an AST dump."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            body = node.body[1:] if ast.get_docstring(node) else node.body
            out[node.name] = ast.dump(ast.Module(body=body, type_ignores=[]))
    return out


def test_the_benchmark_times_the_readme_controller() -> None:
    """ffadapt bench's user controller (ffadapt.studies.bench_cases.JointPD) is the README's
    JointPD, method for method (docstrings and annotations aside)."""
    example = ast.parse((ROOT / "docs" / "example_api.py").read_text(encoding="utf-8"))
    readme = next(n for n in example.body if isinstance(n, ast.ClassDef) and n.name == "JointPD")
    import inspect

    ours = ast.parse(inspect.getsource(JointPD)).body[0]
    assert isinstance(ours, ast.ClassDef)
    assert _methods(ours) == _methods(readme)
