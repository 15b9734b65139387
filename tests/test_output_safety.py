"""Outputs under faults: what is never replaced, and a run directory that never lies.

docs/promises.md: only a regular file (or a symbolic link, replaced itself) is ever replaced
by any writer; a run directory holds the outputs of one run, or the old ones untouched — also
when the disk fills (``ulimit -f``), the directory is read-only, or another process writes
it at the same time; every failure is one line.
"""

from __future__ import annotations

import os
import socket
import stat
from collections.abc import Callable
from pathlib import Path

import pytest

from ffadapt.analysis import load_run, save_run
from ffadapt.cli import main
from ffadapt.exceptions import OutputError, RunFileError
from ffadapt.outputs import check_output_file, check_replaceable, write_atomic

SHORT = ["--duration", "0.05", "--quiet"]


def _one_line(capsys: pytest.CaptureFixture[str], command: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith(f"ffadapt {command}: error:"), err
    return err


def _fifo(path: Path) -> Callable[[], bool]:
    os.mkfifo(path)
    return lambda: stat.S_ISFIFO(os.lstat(path).st_mode)


def _socket(path: Path) -> Callable[[], bool]:
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(path))
    s.close()
    return lambda: stat.S_ISSOCK(os.lstat(path).st_mode)


SPECIAL = {"fifo": _fifo, "socket": _socket}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "r"
    assert main(["simulate", "--out", str(out), *SHORT]) == 0
    return out


def _snapshot(root: Path) -> dict[str, bytes]:
    files = sorted(p for p in root.rglob("*") if p.is_file())
    return {str(p.relative_to(root)): p.read_bytes() for p in files}


# --------------------------------------------------------------------------- regular files only


def test_devices_are_never_replaceable() -> None:
    """``bench --json /dev/null --force`` replaced the machine's /dev/null with a file."""
    for path in ("/dev/null", "/dev/zero"):
        with pytest.raises(OutputError, match="character device, not a regular file"):
            check_replaceable(path)
        with pytest.raises(OutputError, match="character device"):
            check_output_file(path, force=True, what="--json file")


@pytest.mark.parametrize("kind", sorted(SPECIAL))
def test_no_writer_replaces_a_special_file(
    tmp_path: Path, run_dir: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    """Every writer, forced or not: the FIFO or socket is still there afterwards."""
    target = tmp_path / f"the.{kind}"
    still = SPECIAL[kind](target)
    kind_name = {"fifo": "FIFO", "socket": "socket"}[kind]

    assert main(["bench", "--quick", "--json", str(target), "--force"]) == 2
    assert f"is a {kind_name}, not a regular file" in _one_line(capsys, "bench")
    assert main(["replay", str(run_dir), "--html", str(target), "--force"]) == 2
    assert f"is a {kind_name}, not a regular file" in _one_line(capsys, "replay")
    with pytest.raises(RunFileError, match=f"a {kind_name}, not a regular file"):
        save_run(target, load_run(run_dir / "adaptive" / "trajectory.npz"))
    with pytest.raises(OutputError, match=f"a {kind_name}, not a regular file"):
        write_atomic(target, "text")
    assert still()
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]  # no temporary left


@pytest.mark.parametrize("name", ["summary.json", "fig5_error.png", "adaptive/trajectory.npz"])
def test_simulate_refuses_a_special_file_in_its_run_directory(
    tmp_path: Path, run_dir: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "adaptive").mkdir()
    still = _fifo(out / name)
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 2
    assert "is a FIFO, where this command writes a file" in _one_line(capsys, "simulate")
    assert still()


@pytest.mark.parametrize("name", ["sweep.parquet", "parts/draw_000000.json", "config.toml"])
def test_sweep_refuses_a_special_file_in_its_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """A FIFO among the parts also hung a resume (reading it blocked)."""
    out = tmp_path / "s"
    argv = ["sweep", "--n", "1", "--workers", "1", "--quiet", "--duration", "0.02",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    (out / name).unlink()
    still = _fifo(out / name)
    for extra in ([], ["--force"]):
        assert main([*argv, *extra]) == 2
        assert "is a FIFO" in _one_line(capsys, "sweep")
        assert still()
