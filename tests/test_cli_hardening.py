"""Extreme but well-formed input, damaged output folders, links and early Ctrl-C.

Each case ends as docs/promises.md says: one line on stderr, exit code 2 (130 for Ctrl-C),
no traceback, nothing outside the output written and nothing of the user's replaced.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ffadapt.cli import main
from ffadapt.outputs import write_atomic

SHORT = ["--duration", "0.02", "--quiet"]


def _one_line(capsys: pytest.CaptureFixture[str], command: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith(f"ffadapt {command}: error:"), err
    return err


# --------------------------------------------------------------------------- numbers


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        # ratios that overflow a count (they raised OverflowError)
        (["--dt", "1e-310"], "inf steps; at most 1e+12"),
        (["--duration", "1e306"], "inf steps; at most 1e+12"),
        (["--mode", "sampled", "--control-rate", "1e-320"], "inf steps"),
        # more steps per sample or per row than an integer of the core holds
        (["--mode", "sampled", "--control-rate", "1e-12", "--duration", "0.05"], "1e+15 steps"),
        (["--dt", "1e-200", "--duration", "1e-190"], "record_dt with dt = 1e-200 s"),
        # runs that would record the start only (the figures had nothing to draw)
        (["--mode", "sampled", "--control-rate", "10", "--duration", "0.05"], "one control period"),
        (["--duration", "0.005"], "records the start only"),
        (["--scenario", "random-target", "--seed", "-1"], "seed = -1"),
    ],
)
def test_extreme_settings_are_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    out = tmp_path / "o"
    assert main(["simulate", "--out", str(out), "--quiet", *argv]) == 2
    assert words in _one_line(capsys, "simulate")
    assert not out.exists()


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (('<mass value="3.3"/>', '<mass value="1e300"/>'), "mass 1e+300 kg is above 1e+09 kg"),
        (('<origin xyz="0 0 0.68"', '<origin xyz="0 0 1e300"'), "origin is over 10000 m away"),
        (('<box size="', '<box size="1e300 1e300 1e300" a="'), "is over 10000 m"),
    ],
)
def test_urdf_magnitudes_beyond_any_body_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edit: tuple[str, str], words: str
) -> None:
    """Finite but absurd numbers (they ended in 'SVD did not converge')."""
    from ffadapt.scenarios.paper import CHASER_URDF

    text = CHASER_URDF.read_text()
    assert edit[0] in text  # the premise: the shipped chaser holds the edited value
    urdf = tmp_path / "huge.urdf"
    urdf.write_text(text.replace(edit[0], edit[1], 1))
    assert main(["model", str(urdf), "--target", "target"]) == 2
    assert words in _one_line(capsys, "model")


def test_model_link_flags_need_a_urdf(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--ee", "nope"]) == 2
    assert "give the URDF file" in _one_line(capsys, "model")


# --------------------------------------------------------------------------- outputs


@pytest.mark.parametrize(
    ("prepare", "words"),
    [
        (lambda out: (out / "adaptive").write_text("mine"), "is a file, where"),
        (lambda out: (out / "summary.json").mkdir(), "is a directory, where"),
        (lambda out: (out / "fig5_error.png").mkdir(), "is a directory, where"),
        (lambda out: (out / "adaptive").symlink_to(out.parent), "is a symbolic link"),
        (lambda out: (out / "adaptive" / "trajectory.npz").mkdir(parents=True), "is a directory"),
    ],
)
def test_force_refuses_names_of_the_wrong_kind_before_simulating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], prepare, words: str
) -> None:
    out = tmp_path / "o"
    out.mkdir()
    prepare(out)
    before = sorted(p.name for p in out.iterdir())
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 2
    assert words in _one_line(capsys, "simulate")
    assert sorted(p.name for p in out.iterdir()) == before  # nothing written


def test_links_in_the_output_are_replaced_not_followed(tmp_path: Path) -> None:
    """With --force, a symbolic link where a file is written is replaced by the file: the
    files it pointed to, outside the output, are left as they were."""
    outside = {name: tmp_path / f"mine_{name}" for name in ("robot.urdf", "summary.json")}
    out = tmp_path / "o"
    out.mkdir()
    for name, target in outside.items():
        target.write_text(f"my {name}")
        (out / name).symlink_to(target)
    assert main(["simulate", "--out", str(out), "--force", *SHORT]) == 0
    for name, target in outside.items():
        assert target.read_text() == f"my {name}"
        assert not (out / name).is_symlink() and (out / name).stat().st_size > 100


def test_write_atomic_replaces_a_link_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "target.json"
    target.write_text("keep")
    link = tmp_path / "out.json"
    link.symlink_to(target)
    write_atomic(link, "new")
    assert target.read_text() == "keep" and link.read_text() == "new" and not link.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json", "target.json"]


# --------------------------------------------------------------------------- sweeps


def _sweep(out: Path, *extra: str) -> list[str]:
    return ["sweep", "--n", "1", "--workers", "1", "--quiet", "--duration", "0.02",
            "--out", str(out), *extra]  # fmt: skip


@pytest.mark.parametrize(
    ("toml", "words"),
    [
        ('[target]\ncom_x = { dist = "uniform", low = -1e308, high = 1e308 }\n',
         "target.com_x: values beyond 10000 m"),
        ('[base]\ncom_y = { dist = "normal", mean = 0.0, std = 1e308 }\n', "beyond any body"),
        ('[target]\nIxx = { dist = "uniform", low = 1e-300, high = 1e308 }\n',
         "target.Ixx: values beyond 1e+12 kg m^2"),
        ("[sweep]\nduration = 1e-7\n", "shorter than one step"),
    ],
)  # fmt: skip
def test_sweep_configurations_beyond_any_body_are_refused_before_any_draw(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toml: str, words: str
) -> None:
    config = tmp_path / "c.toml"
    config.write_text(toml)
    argv = _sweep(tmp_path / "s", "--config", str(config))
    if "duration" in toml:  # the configuration's duration, not the flag's
        argv.remove("--duration")
        argv.remove("0.02")
    assert main(argv) == 2
    assert words in _one_line(capsys, "sweep")
    assert not (tmp_path / "s").exists()


def test_sweep_config_that_is_not_a_regular_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A FIFO (it blocked reading) and a directory."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for config in (fifo, tmp_path):
        assert main(_sweep(tmp_path / "s", "--config", str(config))) == 2
        assert "not a regular file" in _one_line(capsys, "sweep")


def test_sweep_config_that_is_not_utf8_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """As --config, and as the config.toml of an existing sweep directory."""
    config = tmp_path / "bad.toml"
    config.write_bytes(b"\xff\xfe[sweep]\n")
    assert main(_sweep(tmp_path / "s", "--config", str(config))) == 2
    assert "cannot read TOML" in _one_line(capsys, "sweep")
    out = tmp_path / "old"
    out.mkdir()
    (out / "config.toml").write_bytes(b"\xff\xfe garbage [[[")
    assert main(_sweep(out)) == 2
    assert "cannot read TOML" in _one_line(capsys, "sweep")


def test_sweep_draw_count_is_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = _sweep(tmp_path / "s")
    argv[argv.index("--n") + 1] = str(10**12)
    assert main(argv) == 2
    assert "at most 1e+06 draws" in _one_line(capsys, "sweep")


@pytest.mark.parametrize(
    ("damage", "words"),
    [
        ("parts", "parts is a file, where"),
        ("sweep.parquet", "sweep.parquet is a directory, where"),
        ("config.toml", "config.toml is a directory, where"),
        ("parts/draw_000000.json", "draw_000000.json is a directory, where"),
    ],
)
def test_damaged_sweep_directory_is_refused_before_any_draw(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], damage: str, words: str
) -> None:
    """A sweep directory whose names hold the wrong kind (a part folder that is a file, a
    table or configuration that is a folder): refused, even with --force."""
    out = tmp_path / "s"
    if damage == "config.toml":
        (out / "config.toml").mkdir(parents=True)
    else:
        assert main(_sweep(out)) == 0
        capsys.readouterr()
        target = out / damage
        if target.is_dir():
            import shutil

            shutil.rmtree(target)
            target.write_text("x")
        else:
            target.unlink()
            target.mkdir()
    before = sorted(p.name for p in out.iterdir())
    assert main([*_sweep(out), "--force"]) == 2
    assert words in _one_line(capsys, "sweep")
    assert sorted(p.name for p in out.iterdir()) == before


# --------------------------------------------------------------------------- process


def test_a_deleted_working_directory_is_one_line(tmp_path: Path) -> None:
    gone = tmp_path / "gone"
    gone.mkdir()
    script = f"cd {gone} && rmdir {gone} && exec {sys.executable} -m ffadapt.cli model"
    proc = subprocess.run(["sh", "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == "ffadapt: error: the current directory no longer exists"


@pytest.mark.parametrize("factor", [3.0, 10.0])
def test_ctrl_c_while_starting_is_one_line_and_130(tmp_path: Path, factor: float) -> None:
    """SIGINT before the command runs: no traceback, not lost (a library that catches every
    exception during its optional imports used to swallow it), exit code 130.

    The signal is sent at ``factor`` times the time Python takes to start and import
    ``ffadapt.cli`` on this machine now (so past Python's own start-up, whose Ctrl-C is
    Python's, whatever the load), while the command's modules load (about ten times that);
    later, it lands in the simulation, which keeps what it ran and says so in one line.
    """
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import ffadapt.cli"], check=True, timeout=120)
    delay = factor * (time.perf_counter() - t0)
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "ffadapt.cli", "simulate", "--scenario", "paper",
           "--adapt", "on", "--out", str(out), "--quiet"]  # fmt: skip
    # SIGINT at its default, as a terminal starts it (a background job starts it ignored)
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    lines = err.strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1 and "interrupted" in lines[0], err


def test_an_ignored_sigint_stays_ignored(tmp_path: Path) -> None:
    """A command started with SIGINT ignored (``trap '' INT``, a background job) is not
    ended by a Ctrl-C while it loads its modules: the deferral only stands in for Python's
    default handler."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "ffadapt.cli", "simulate", "--out", str(out), *SHORT]
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )  # fmt: skip
    try:
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert (out / "summary.json").is_file()


def test_rows_are_counted_as_the_simulators_count_steps() -> None:
    """0.0096 s at 1 ms is 10 steps, two rows at 10 ms: accepted by both backends alike
    (the check used the raw duration and called it the start only)."""
    from ffadapt.exceptions import ConfigError
    from ffadapt.scenarios import practical_scenario, simulate

    sc = practical_scenario()
    for backend in ("python", "auto"):
        assert simulate(sc, duration=0.0096, backend=backend).run.num_samples == 2
    with pytest.raises(ConfigError, match="records the start only"):
        simulate(sc, duration=0.005, backend="auto")


# --------------------------------------------------------------------------- issue 21


def _chaser(tmp_path: Path, *edits: tuple[str, str], name: str = "robot.urdf") -> Path:
    """The shipped chaser's URDF with each ``(old, new)`` edit made everywhere."""
    import re

    from ffadapt.scenarios.paper import CHASER_URDF

    text = CHASER_URDF.read_text()
    for old, new in edits:
        assert re.search(old, text, flags=re.S), old  # the premise: the chaser holds what is edited
        text = re.sub(old, new, text, flags=re.S)
    path = tmp_path / name
    path.write_text(text)
    return path


ARM = "link[1-7]|ee"
_MASSLESS_ARM = (rf'(<link name="(?:{ARM})">\s*)<inertial>.*?</inertial>', r"\1")
_TINY_ARM = ('<mass value="3.3"/>', '<mass value="1e-9"/>')
_MASSLESS_BASE = (r'(<link name="base">\s*)<inertial>.*?</inertial>', r"\1")


@pytest.mark.parametrize(
    ("edits", "words"),
    [
        ((_MASSLESS_ARM,), "mass matrix is singular or ill-conditioned"),
        ((_TINY_ARM, ('ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"',
                      'ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"')),
         "links without mass on the arm: link1"),
        ((_MASSLESS_BASE,), "links without mass on the arm: base"),
        ((('<joint name="joint3" type="revolute">',
           '<joint name="joint3" type="revolute"><mimic joint="joint2"/>'),),
         "joint 'joint3' mimics joint 'joint2'"),
        ((('<geometry><box size="0.805 0.719 0.625"/></geometry>', "<geometry></geometry>"),),
         "link 'base' visual: <geometry> holds nothing"),
        ((('<link name="base">', '<link name="">'),), "a <link> has no name"),
        ((('<joint name="joint2"', '<joint name=""'),), "a <joint> has no name"),
        ((('<child link="link2"/>', ""),), "joint 'joint2' has no <child link=...>"),
        ((('type="fixed"', 'type="hinge"'),), "has type 'hinge', expected one of"),
    ],
)  # fmt: skip
def test_urdfs_the_dynamics_cannot_use_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edits, words: str
) -> None:
    """An arm entirely massless ended in 'LinAlgError: Singular matrix' (model, and the
    Python backend's simulate); mimic joints were treated as independent; empty geometry or
    an unnamed link gave yourdfpy's and urdfdom's internals."""
    urdf = _chaser(tmp_path, *edits)
    assert main(["model", str(urdf), "--target", "target"]) == 2
    err = _one_line(capsys, "model")
    assert words in err, err
    assert "Traceback" not in err and "list index" not in err


def test_mesh_errors_do_not_leak_the_librarys_source_paths(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "base.obj").write_text("v 1 2\nf 1 2 3\n")
    box = '<geometry><box size="0.805 0.719 0.625"/></geometry>'
    urdf = _chaser(tmp_path, (box, f'<geometry><mesh filename="{tmp_path}/base.obj"/></geometry>'))
    assert main(["model", str(urdf), "--target", "target"]) == 2
    err = _one_line(capsys, "model")
    assert "OBJ-file is too small" in err and "From file" not in err and "/project/" not in err
    run = tmp_path / "run"
    assert main(["simulate", "--out", str(run), *SHORT]) == 0
    assert main(["replay", str(run), "--urdf", str(urdf), "--html", str(tmp_path / "r.html")]) == 2
    err = _one_line(capsys, "replay")
    assert "OBJ-file is too small" in err and "From file" not in err and ".cpp" not in err


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "run"
    assert main(["simulate", "--out", str(out), "--adapt", "on", *SHORT]) == 0
    return out


def _damaged(short_run: Path, tmp_path: Path, **changes) -> Path:
    import numpy as np

    from ffadapt.analysis import load_run

    arrays = load_run(short_run / "adaptive" / "trajectory.npz").to_arrays()
    for key, change in changes.items():
        arrays[key] = change(arrays[key])
    path = tmp_path / "trajectory.npz"
    np.savez(path, **arrays)
    return path


def _far(a):
    a = a.copy()
    a[:, :3] = 1e300
    return a


def _deep(meta):
    import numpy as np

    return np.array(str(meta)[:-1] + ', "x": ' + "[" * 100_000 + "]" * 100_000 + "}")


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"t": lambda t: t * 1e-300}, "too short to replay"),
        ({"t": lambda t: (t > 0).cumsum() * 5e-324}, "too short to replay"),
        ({"metadata": _deep}, "key 'metadata' is not valid JSON: JSON nested too deeply"),
        ({"base_pose": _far, "ee_pose": _far, "ee_pose_des": _far}, "positions 1e+300 m"),
    ],
)
def test_replays_the_viewer_cannot_show_are_one_line(
    short_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], changes, words: str
) -> None:
    """A time span of 1e-300 s or a step of 5e-324 s ended in IndexError and OverflowError,
    metadata nested 100 000 deep in RecursionError; positions of 1e300 m wrote infinity
    into the HTML and exited 0."""
    run = _damaged(short_run, tmp_path, **changes)
    html = tmp_path / "r.html"
    argv = ["replay", str(run), "--urdf", str(short_run / "robot.urdf"), "--html", str(html)]
    assert main(argv) == 2
    assert words in _one_line(capsys, "replay")
    assert not html.exists()


@pytest.mark.parametrize(
    ("extra", "code", "words"),
    [
        (["--stride", str(10**30)], 0, "wrote"),  # shows the first and the last sample
        (["--speed", "1e300"], 2, "beyond the viewer's single precision"),
        (["--speed", "1e-300"], 2, "beyond the viewer's single precision"),
    ],
)
def test_replay_options_beyond_any_run(
    short_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], extra, code, words
) -> None:
    """A --stride beyond any integer was an IndexError."""
    argv = ["replay", str(short_run), "--html", str(tmp_path / "r.html"), *extra]
    assert main(argv) == code
    out = capsys.readouterr()
    assert words in (out.out if code == 0 else out.err), out


@pytest.mark.parametrize("kind", ["/dev/null", "fifo"])
def test_replay_of_something_that_is_not_a_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    path = kind
    if kind == "fifo":
        path = str(tmp_path / "fifo")
        os.mkfifo(path)
    assert main(["replay", path, "--html", str(tmp_path / "r.html")]) == 2
    assert "not a run file or a run directory" in _one_line(capsys, "replay")


def test_replay_of_a_run_with_a_continuous_joint(tmp_path: Path, capsys) -> None:
    """The URDF's continuous joint was reported as a mismatch between two identical lists."""
    from ffadapt.robot import FreeFloatingRobot
    from ffadapt.scenarios import practical_scenario
    from ffadapt.studies import run_comparison

    urdf = _chaser(tmp_path, ('<joint name="joint1" type="revolute">',
                              '<joint name="joint1" type="continuous">'))  # fmt: skip
    with pytest.warns(UserWarning, match="no position limit"):
        robot = FreeFloatingRobot.from_urdf(urdf, "ee", target_link="target")
    run_comparison(practical_scenario(robot=robot), tmp_path / "run", adapt="on", duration=0.05)
    argv = [
        "replay",
        str(tmp_path / "run"),
        "--urdf",
        str(urdf),
        "--html",
        str(tmp_path / "r.html"),
    ]
    assert main(argv) == 0, capsys.readouterr().err


def test_a_run_file_small_on_disk_but_huge_once_read(tmp_path: Path, monkeypatch) -> None:
    """Numbers are counted as the float64 they become: a 3.9 MB archive of a compressed 4 GB
    float16 array passed the header check, then asked for 15 GiB. Here the limit is lowered
    to 500 kB and the array is 100 000 float16 (200 kB on disk, 800 kB once read)."""
    import numpy as np

    import ffadapt.analysis.runfile as RF

    monkeypatch.setattr(RF, "MAX_RUN_BYTES", 500_000)
    path = tmp_path / "r.npz"
    np.savez_compressed(path, t=np.zeros(100_000, np.float16))
    with pytest.raises(RF.RunFileError, match="declares more than 500000 bytes"):
        RF.load_run(path)


@pytest.mark.parametrize(
    ("toml", "words"),
    [
        ("[sweep]\nduration = 1" + "0" * 400 + "\n", "sweep.duration = 1000"),
        ('[target]\nmass = { dist = "uniform", low = 1, high = 1' + "0" * 400 + " }\n",
         "target.mass.high = 1000"),
        ("[target]\nmass = " + "[" * 100_000 + "]" * 100_000 + "\n", "nested too deeply"),
    ],
)  # fmt: skip
def test_sweep_configurations_beyond_the_parsers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toml: str, words: str
) -> None:
    """A 400-digit integer was an OverflowError; arrays nested 100 000 deep a RecursionError."""
    config = tmp_path / "c.toml"
    config.write_text(toml)
    argv = _sweep(tmp_path / "s", "--config", str(config))
    if "duration" in toml:
        argv.remove("--duration")
        argv.remove("0.02")
    assert main(argv) == 2
    assert words in _one_line(capsys, "sweep")
    assert not (tmp_path / "s").exists()


def test_a_sweep_past_a_file_size_limit_is_one_line(tmp_path: Path) -> None:
    import resource

    out = tmp_path / "s"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))  # parts, not the plots

    argv = [sys.executable, "-m", "ffadapt.cli", *_sweep(out, "--n", "2")]
    proc = subprocess.run(argv, capture_output=True, text=True,
                          timeout=300, preexec_fn=limit)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "File too large" in lines[0], proc.stderr
    assert "all 2 draws are kept" in lines[0]
    assert len(list((out / "parts").glob("draw_*.json"))) == 2


@pytest.mark.parametrize("out", ["/proc/ffadapt-sweep", "/sys/ffadapt-sweep"])
def test_a_sweep_where_nothing_can_be_written(capsys, out: str) -> None:
    assert main(_sweep(Path(out))) == 2
    assert "cannot be written" in _one_line(capsys, "sweep")


def test_bench_repeat_beyond_any_sensible_count(capsys: pytest.CaptureFixture[str]) -> None:
    """--repeat 10**12 ran for ever."""
    for repeat in ("1001", str(10**12), str(10**40)):
        assert main(["bench", "--quick", "--repeat", repeat]) == 2
        assert "at most 1000" in _one_line(capsys, "bench")


@pytest.mark.parametrize("kind", ["too long", "loop"])
def test_paths_the_system_refuses_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    """A name longer than the file system takes (ENAMETOOLONG) or a loop of symbolic links:
    Path.exists raised OSError through every command and loader."""
    import ffadapt
    from ffadapt.exceptions import FFAdaptError
    from ffadapt.replay import find_runs

    if kind == "too long":
        bad = tmp_path / ("x" * 300)
    else:
        (tmp_path / "a").symlink_to(tmp_path / "b")
        (tmp_path / "b").symlink_to(tmp_path / "a")
        bad = tmp_path / "a" / "x"
    for argv, command in (
        (["simulate", "--out", str(bad), *SHORT], "simulate"),
        (["replay", str(bad)], "replay"),
        (["model", str(bad)], "model"),
        (["bench", "--quick", "--json", str(bad / "b.json")], "bench"),
        (_sweep(bad), "sweep"),
        (["sweep", "--config", str(bad), "--out", str(tmp_path / "s")], "sweep"),
    ):
        assert main(argv) == 2, argv
        _one_line(capsys, command)
    for load in (
        ffadapt.load_run,
        find_runs,
        lambda p: ffadapt.FreeFloatingRobot.from_urdf(p, "ee"),
    ):
        with pytest.raises(FFAdaptError):
            load(bad)
