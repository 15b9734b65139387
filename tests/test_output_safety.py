"""Outputs under faults: what is never replaced, and a run directory that never lies.

docs/promises.md: only a regular file (or a symbolic link, replaced itself) is ever replaced
by any writer; a run directory holds the outputs of one run, or the old ones untouched — also
when the disk fills (``ulimit -f``), the directory is read-only, or another process writes
it at the same time; every failure is one line.
"""

from __future__ import annotations

import json
import os
import resource
import socket
import stat
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from ffadapt.analysis import load_run, save_run
from ffadapt.cli import main
from ffadapt.exceptions import OutputError, RunFileError
from ffadapt.outputs import (
    REPLACED_PREFIX,
    STAGING_PREFIX,
    StagedDirectory,
    check_output_file,
    check_replaceable,
    write_atomic,
)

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


# --------------------------------------------------------------------------- consistent run dirs


def _staging_left(out: Path) -> list[str]:
    return [p.name for p in out.iterdir() if p.name.startswith((STAGING_PREFIX, REPLACED_PREFIX))]


def test_force_replaces_an_older_run_whole(tmp_path: Path) -> None:
    """--force over a comparison of another shape: no run, figure or summary of the old one
    stays beside the new one; names that are not a comparison's stay."""
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), "--format", "svg", *SHORT]) == 0
    (out / "notes.txt").write_text("mine")
    (out / "non_adaptive" / "plot.py").write_text("# my script")
    assert main(["simulate", "--out", str(out), "--adapt", "on", "--force", *SHORT]) == 0
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    assert names == ["adaptive", "adaptive/trajectory.npz", "fig4_trajectory.png",
                     "fig5_error.png", "fig6_parameters.png", "non_adaptive",
                     "non_adaptive/plot.py", "notes.txt", "robot.urdf", "summary.json"]  # fmt: skip
    assert list(json.loads((out / "summary.json").read_text())["runs"]) == ["adaptive"]


def test_what_a_killed_writer_left_is_cleaned_up(tmp_path: Path) -> None:
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), *SHORT]) == 0
    (out / f"{STAGING_PREFIX}999999-dead").mkdir()
    (out / f"{STAGING_PREFIX}999999-dead" / "summary.json").write_text("{}")
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 0
    assert not _staging_left(out)


def _limited(limit: int) -> Callable[[], None]:
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def _simulate(out: Path, *extra: str, limit: int | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "ffadapt.cli", "simulate", "--out", str(out), *SHORT, *extra]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=300,
        preexec_fn=None if limit is None else _limited(limit),
    )  # fmt: skip


#: [bytes] a file-size limit that the URDF (8 kB), run files (15 kB) and summary (6 kB) of a
#: 0.05 s comparison pass and its figures (34-99 kB) do not
FIGURE_LIMIT = 40_000


def test_a_full_disk_while_figures_are_written_over_an_older_run(tmp_path: Path) -> None:
    """``ulimit -f`` with --force over an older run: it was a traceback and a directory whose
    run files were the new run's and whose figures the old one's. Now: one line, exit code 2,
    and the older run byte for byte as it was."""
    out = tmp_path / "o"
    assert _simulate(out, "--duration", "0.03").returncode == 0
    before = _snapshot(out)
    proc = _simulate(out, "--force", limit=FIGURE_LIMIT)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "File too large" in lines[0] and f"{out} is as it was" in lines[0], lines[0]
    assert _snapshot(out) == before and not _staging_left(out)


def test_a_full_disk_in_a_new_directory_keeps_what_was_written(tmp_path: Path) -> None:
    out = tmp_path / "o"
    proc = _simulate(out, limit=FIGURE_LIMIT)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "File too large" in lines[0], proc.stderr
    assert f"kept {out / 'robot.urdf'}" in lines[0] and "summary.json" in lines[0]
    assert load_run(out / "non_adaptive" / "trajectory.npz").complete
    assert not list(out.glob("fig*")) and not list(out.glob(".*.tmp"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_a_read_only_run_directory_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), *SHORT]) == 0
    before = _snapshot(out)
    out.chmod(0o555)
    try:
        assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 2
        assert "cannot be written" in _one_line(capsys, "simulate")
    finally:
        out.chmod(0o755)
    assert _snapshot(out) == before


@pytest.mark.parametrize("out", ["/proc/ffadapt-test", "/proc/self/ffadapt", "/sys/ffadapt"])
def test_an_output_where_nothing_can_be_written_is_one_line(
    capsys: pytest.CaptureFixture[str], out: str
) -> None:
    assert main(["simulate", "--out", out, *SHORT]) == 2
    assert "cannot be written" in _one_line(capsys, "simulate")


def test_a_second_writer_of_the_same_directory_is_refused(tmp_path: Path) -> None:
    """Two ``simulate --force`` into one directory would have mixed their outputs."""
    out = tmp_path / "o"
    out.mkdir()
    directory = StagedDirectory(out, ["summary.json"])
    directory.open()  # this process writes it now
    try:
        proc = _simulate(out, "--force")
        assert proc.returncode == 2
        assert "is being written by another ffadapt process" in proc.stderr, proc.stderr
        assert proc.stderr.count("\n") == 1
    finally:
        directory.close()
    assert _simulate(out, "--force").returncode == 0


def test_a_failed_commit_puts_everything_back(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "o"
    out.mkdir()
    for name in ("a.txt", "b.txt"):
        (out / name).write_text(f"old {name}")
    directory = StagedDirectory(out, ["a.txt", "b.txt"])
    directory.open()
    assert directory.staged
    for name in ("a.txt", "b.txt"):
        (directory.target / name).write_text(f"new {name}")
    real_rename, calls = os.rename, []

    def rename(src, dst):
        calls.append(src)
        if len(calls) == 4:  # after the old ones moved out and one new one moved in
            raise OSError(28, "No space left on device")
        real_rename(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OutputError, match="No space left on device"):
        directory.commit()
    monkeypatch.undo()
    directory.discard()
    directory.close()
    assert {p.name: p.read_text() for p in out.iterdir()} == {
        "a.txt": "old a.txt",
        "b.txt": "old b.txt",
    }


def test_a_special_file_that_appears_during_the_run_is_not_replaced(tmp_path: Path) -> None:
    """A FIFO made at an output's name while the run was staged: the commit refuses it and
    moves nothing."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "a.txt").write_text("old")
    directory = StagedDirectory(out, ["a.txt", "b.txt"])
    directory.open()
    (directory.target / "a.txt").write_text("new")
    still = _fifo(out / "b.txt")
    with pytest.raises(OutputError, match="is a FIFO, where this command writes a file"):
        directory.commit()
    directory.discard()
    directory.close()
    assert still() and (out / "a.txt").read_text() == "old"
