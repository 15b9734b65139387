"""``ffadapt model [URDF] [--ee LINK]``: the summary, and bad input as a one-line error."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ffadapt.cli import main
from ffadapt.dynamics import compute_dynamics
from ffadapt.scenarios import paper
from ffadapt.scenarios.paper import load_paper_chaser

URDF_ORDER = ", ".join(f"joint{i}" for i in range(1, 8))
INVERTED_ORDER = ", ".join(f"joint{i}" for i in range(7, 0, -1))


def summary_cond(out: str) -> float:
    match = re.search(r"cond\(H\) = ([0-9.e+-]+)", out)
    assert match, out
    return float(match.group(1))


def test_model_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert "total mass 297.5000 kg" in out
    assert f"joints (URDF order):           {URDF_ORDER}" in out
    assert f"inverted chain order (φ'=-φ):  {INVERTED_ORDER}" in out
    # cond(H) at the initial configuration, as printed (4 significant digits)
    robot = load_paper_chaser()
    q_b = robot.base_configuration(np.array([0, 0, 0, 0, 0, 0, 1.0]), paper.INITIAL_PHI)
    q_i, _ = robot.to_inverted(q_b)
    H = compute_dynamics(robot, q_i, np.zeros(6 + robot.n)).H
    assert summary_cond(out) == pytest.approx(np.linalg.cond(H), rel=1e-3)  # %.4g rounding
    # the clearance at the start, as printed (4 significant digits), and its pair
    from ffadapt.robot import Clearance

    distance, pair = Clearance(robot).at(q_b)
    match = re.search(r"clearance = ([0-9.e+-]+) m \((\w+) - (\w+);", out)
    assert match, out
    assert float(match.group(1)) == pytest.approx(distance, rel=1e-3)
    assert (match.group(2), match.group(3)) == pair and distance >= 0.02


def test_model_summary_of_a_file(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["model", str(paper.CHASER_URDF), "--ee", "ee", "--target", "target"]
    assert main(argv) == 0
    out, _ = capsys.readouterr()
    assert str(paper.CHASER_URDF) in out and "total mass 297.5000 kg" in out
    assert "target link 'target'" in out


def test_model_warns_about_unlimited_joints(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = paper.CHASER_URDF.read_text(encoding="utf-8")
    limit = '<limit lower="-12.566" upper="12.566" velocity="1.5" effort="50"/>'
    path = tmp_path / "unlimited.urdf"
    path.write_text(text.replace(limit, "", 1), encoding="utf-8")
    assert main(["model", str(path)]) == 0
    out, _ = capsys.readouterr()
    assert "warning:" in out and "joint1" in out
    assert "unlimited joints: joint1" in out


@pytest.mark.parametrize(
    ("content", "extra", "fragment"),
    [
        (None, [], "file not found"),
        ('<robot name="x"><link name="a"></robot>', [], "malformed XML"),
        ("chaser", ["--ee", "gripper"], "'gripper' not found"),
        ("negative-mass", [], "non-positive mass"),
    ],
    ids=["missing", "malformed", "no-ee", "negative-mass"],
)
def test_model_bad_input(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    content: str | None,
    extra: list[str],
    fragment: str,
) -> None:
    path = tmp_path / "bad.urdf"
    text = paper.CHASER_URDF.read_text(encoding="utf-8")
    if content == "chaser":
        path.write_text(text, encoding="utf-8")
    elif content == "negative-mass":
        path.write_text(text.replace('<mass value="3.3"/>', '<mass value="-1"/>', 1), "utf-8")
    elif content is not None:
        path.write_text(content, encoding="utf-8")
    assert main(["model", str(path), *extra]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err  # one line
    assert err.startswith("ffadapt model: error: ")
    assert str(path) in err and fragment in err
    assert "Traceback" not in err


def test_console_script() -> None:
    """The installed ``ffadapt`` entry point (next to this interpreter) runs the subcommand."""
    script = Path(sys.executable).with_name("ffadapt")
    if not script.is_file():
        pytest.skip(f"console script not installed at {script}")
    result = subprocess.run(
        [str(script), "model"], capture_output=True, text=True, timeout=60, check=False
    )
    assert result.returncode == 0, result.stderr
    assert "total mass 297.5000 kg" in result.stdout
    assert INVERTED_ORDER in result.stdout
    assert result.stderr == ""
