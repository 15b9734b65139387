"""Replay in meshcat: run discovery, the scene and its animation, the HTML file, the live
server (127.0.0.1 only, port in use, Ctrl-C), the CLI errors, and a real headless browser.

The runs are synthetic (no simulator): the paper chaser with a smooth base motion, its arm
following a circle by damped least-squares inverse kinematics, with a decaying error
("adaptive") or a persistent one ("non_adaptive"); poses come from Pinocchio's forward
kinematics, so run file and URDF agree.

The browser tests need Debian's ``chromium`` and ``chromium-driver`` (``.ci/browser.sh``)
and skip, saying why, when either is missing. ``FFADAPT_SCREENSHOT=docs/replay.png`` makes
the HTML test also save its screenshot there (the README picture).
"""

from __future__ import annotations

import http.client
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from ffadapt import cli
from ffadapt import replay as R
from ffadapt.analysis import load_run, save_run
from ffadapt.analysis.runfile import NUM_PARAMS
from ffadapt.exceptions import ConfigError, RunFileError, URDFError
from ffadapt.scenarios.paper import CHASER_URDF, load_paper_chaser

REPO = Path(__file__).resolve().parent.parent
PHI0 = np.array([0.0, -0.6, 0.0, -1.2, 0.0, -0.6, 0.0])  # [rad] leaning away from the camera
CIRCLE_RADIUS = 0.25  # [m]


# ---------------------------------------------------------------------- synthetic runs
def synthetic_run(
    duration: float = 4.0,
    dt: float = 0.02,
    error: float = 0.05,
    decay: float = 1.0,
    complete: bool = True,
) -> dict[str, Any]:
    """A run-file mapping of the chaser following a circle (one revolution per run).

    The end-effector aims at the circle plus an error ``error * exp(-decay t)`` [m]
    (``decay=0``: the error stays); the base drifts and rocks smoothly.
    """
    robot = load_paper_chaser()
    m, d = robot.base_model, robot.base_model.createData()
    fid = m.getFrameId(robot.ee_link)
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    N, n = len(t), robot.n
    w = 2 * np.pi / duration
    base_pose = np.zeros((N, 7))
    base_pose[:, 0] = 0.05 * np.sin(w * t)
    base_pose[:, 1] = 0.04 * (1 - np.cos(w * t))
    yaw = 0.08 * np.sin(w * t)
    base_pose[:, 5], base_pose[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    pin.framesForwardKinematics(m, d, np.concatenate([base_pose[0], PHI0]))
    start = d.oMf[fid].translation.copy()
    centre = start - np.array([0.0, CIRCLE_RADIUS, 0.0])
    circle = centre + CIRCLE_RADIUS * np.stack([np.zeros(N), np.cos(w * t), np.sin(w * t)], axis=1)
    offset = error * np.exp(-decay * t)[:, None] * np.array([0.0, 0.6, 0.8])
    phi = np.zeros((N, n))
    ee_pose = np.zeros((N, 7))
    q = np.concatenate([base_pose[0], PHI0])
    for k in range(N):
        q[:7] = base_pose[k]
        for _ in range(5):  # Gauss-Newton on the position, held near PHI0 (no wind-up)
            pin.framesForwardKinematics(m, d, q)
            e = circle[k] + offset[k] - d.oMf[fid].translation
            J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
            A = J.T @ J + 1e-2 * np.eye(n)
            q[7:] += np.linalg.solve(A, J.T @ e - 1e-2 * (q[7:] - PHI0))
        pin.framesForwardKinematics(m, d, q)
        phi[k] = q[7:]
        ee_pose[k] = pin.SE3ToXYZQUAT(d.oMf[fid])
    ee_pose_des = ee_pose.copy()
    ee_pose_des[:, :3] = circle
    return {
        "t": t,
        "base_pose": base_pose,
        "base_twist": np.zeros((N, 6)),
        "phi": phi,
        "dphi": np.gradient(phi, t, axis=0),
        "tau": np.zeros((N, n)),
        "ee_pose": ee_pose,
        "ee_twist": np.zeros((N, 6)),
        "ee_pose_des": ee_pose_des,
        "ee_twist_des": np.zeros((N, 6)),
        "a_hat": np.zeros((N, NUM_PARAMS)),
        "a_true": np.zeros(NUM_PARAMS),
        "param_names": np.array([f"a{i}" for i in range(NUM_PARAMS)]),
        "lyapunov": np.full(N, np.nan),
        "lyapunov_paper": np.full(N, np.nan),
        "clearance": np.full(N, np.nan),
        "excitation": np.full(N, np.nan),
        "momentum": np.zeros((N, 6)),
        "metadata": {
            "ee_link": robot.ee_link,
            "joint_names": robot.joint_names,
            "dt": dt,
            "mode": "synthetic",
            "control_rate": None,
            "gains": {},
            "versions": {},
            "complete": complete,
            "message": "" if complete else "synthetic early stop",
            "stop_reason": "" if complete else "interrupted",
        },
    }


def write_comparison(root: Path, duration: float = 4.0, dt: float = 0.02) -> Path:
    """``root/robot.urdf``, ``root/adaptive/trajectory.npz``, ``root/non_adaptive/...``."""
    root.mkdir(parents=True, exist_ok=True)
    shutil.copy(CHASER_URDF, root / R.URDF_FILE_NAME)
    for name, decay in (("adaptive", 1.5), ("non_adaptive", 0.0)):  # error 10 cm at t = 0
        (root / name).mkdir(exist_ok=True)
        save_run(root / name / "trajectory.npz", synthetic_run(duration, dt, 0.1, decay))
    return root


@pytest.fixture(scope="module")
def comparison(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_comparison(tmp_path_factory.mktemp("runs") / "paper")


@pytest.fixture()
def server() -> Iterator[R.MeshcatServer]:
    with R.MeshcatServer(port=0) as s:
        yield s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---------------------------------------------------------------------- finding runs
def test_find_runs_comparison_order_and_urdf(comparison: Path) -> None:
    runs = R.find_runs(comparison)
    assert [r.name for r in runs] == ["adaptive", "non_adaptive"]
    assert all(r.urdf == comparison / "robot.urdf" for r in runs)  # found in the parent


def test_find_runs_single_directory_file_and_urdf_option(comparison: Path, tmp_path: Path) -> None:
    (one,) = R.find_runs(comparison / "adaptive")
    assert one.name == "adaptive" and one.run.num_samples == 201
    lone = tmp_path / "lone.npz"
    shutil.copy(comparison / "adaptive" / "trajectory.npz", lone)
    with pytest.raises(URDFError, match=r"no robot\.urdf here or in the parent folder"):
        R.find_runs(lone)
    (f,) = R.find_runs(lone, urdf=CHASER_URDF)
    assert f.name == "lone" and f.urdf == CHASER_URDF
    with pytest.raises(URDFError, match="no such file"):
        R.find_runs(lone, urdf=tmp_path / "nope.urdf")


def test_find_runs_bad_paths(tmp_path: Path) -> None:
    with pytest.raises(RunFileError, match="no such file or directory"):
        R.find_runs(tmp_path / "missing")
    with pytest.raises(RunFileError, match=r"no trajectory\.npz in it or in its sub-directories"):
        R.find_runs(tmp_path)


def test_joint_names_must_match_the_urdf(comparison: Path, tmp_path: Path) -> None:
    run = synthetic_run(1.0, 0.05)
    run["metadata"]["joint_names"] = [f"j{i}" for i in range(7)]
    save_run(tmp_path / "trajectory.npz", run)
    (bad,) = R.find_runs(tmp_path, urdf=CHASER_URDF)
    with pytest.raises(URDFError, match=r"joints \['joint1'.* do not match the run's joint_names"):
        R.load_visual_model(bad.urdf, bad.run.joint_names)


def test_auto_stride() -> None:
    run = load_run(save_run(Path(tempfile.mkdtemp()) / "r.npz", synthetic_run(1.0, 0.002)))
    assert R.auto_stride(run) == 17  # 1 / (30 frames/s * 2 ms), rounded
    assert R.auto_stride(run, fps=1000.0) == 1


@pytest.mark.parametrize("frames", [2, 3, 134, 401, 402, 1801])
def test_trace_segments_cover_the_path(frames: int) -> None:
    seg = R._trace_segments(frames)
    assert 1 <= len(seg) <= R.MAX_TRACE_SEGMENTS
    assert seg[0][0] == 0 and seg[-1][1] == frames - 1
    assert all(a < b for a, b in seg)
    assert all(seg[i][1] == seg[i + 1][0] for i in range(len(seg) - 1))  # no gaps


# ---------------------------------------------------------------------- scene and animation
def test_layout_side_by_side(comparison: Path, server: R.MeshcatServer) -> None:
    scene = R.ReplayScene(server.visualizer(), R.find_runs(comparison))
    first, second = scene.tracks
    assert np.all(first.offset == 0) and second.offset[0] == second.offset[2] == 0
    _, hi1 = first.extent()
    lo2, _ = second.extent()
    # the second run's box starts RUN_GAP beyond the first's (round-off of a sum)
    assert lo2[1] + second.offset[1] == pytest.approx(hi1[1] + R.RUN_GAP, abs=1e-12)
    lo, hi = scene.bounds
    np.testing.assert_allclose(scene.shift, -(lo + hi) / 2)
    assert first.colour != second.colour


def test_animation_poses_match_pinocchio(comparison: Path, server: R.MeshcatServer) -> None:
    runs = R.find_runs(comparison)
    scene = R.ReplayScene(server.visualizer(), runs, stride=7)
    anim = scene.animation(speed=2.0)
    clips = {path.lower(): clip for path, clip in anim.clips.items()}
    tr = scene.tracks[1]
    model, visual = tr.model, tr.visual
    data, gdata = model.createData(), pin.GeometryData(visual)
    assert list(tr.frames[:3]) == [0, 7, 14] and tr.frames[-1] == tr.run.num_samples - 1
    for i in (0, 5, len(tr.frames) - 1):
        pin.framesForwardKinematics(model, data, tr.q(i))
        pin.updateGeometryPlacements(model, data, visual, gdata)
        for g, obj in enumerate(visual.geometryObjects):
            clip = clips[f"/meshcat/{tr.name}/robot/visuals/{obj.name}"]
            assert clip.fps == 2.0  # key times are run seconds, played twice as fast
            pos, quat = clip.tracks["position"], clip.tracks["quaternion"]
            assert pos.frames[i] == pytest.approx(tr.times[i])
            np.testing.assert_allclose(pos.values[i], gdata.oMg[g].translation, atol=1e-12)
            expected = pin.Quaternion(gdata.oMg[g].rotation).coeffs()
            got = np.array(quat.values[i])
            # q and -q are one rotation; round-off of a matrix -> quaternion conversion
            assert min(np.abs(got - expected).max(), np.abs(got + expected).max()) < 1e-12
    # every clip ends at the replay's end, so that they loop together
    ends = {max(track.frames) for clip in clips.values() for track in clip.tracks.values()}
    assert ends == {scene.duration}
    # trace segment s is hidden at 0 and shown from the time of its last frame
    seg = clips[f"/meshcat/{tr.name}/trace/0003"].tracks["visible"]
    b = tr.segments[3][1]
    assert seg.values == [False, True, True]
    assert seg.frames == [0.0, pytest.approx(tr.times[b]), pytest.approx(scene.duration)]


def test_interpenetrating_bodies_are_drawn_red_while_they_overlap(
    tmp_path: Path, server: R.MeshcatServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Rows whose clearance is negative show the overlapping bodies' collision shapes in
    red, posed as the bodies, visible in exactly those frames; the legend says so. (The
    synthetic run's bodies do not overlap: the collision check is told they do between
    t = 1 s and t = 2 s.)"""
    from ffadapt.robot import Clearance

    shutil.copy(CHASER_URDF, tmp_path / "robot.urdf")
    run = synthetic_run(3.0, 0.05)
    overlap = (run["t"] >= 1.0) & (run["t"] <= 2.0)
    run["clearance"] = np.where(overlap, -0.1, 0.3)
    (tmp_path / "adaptive").mkdir()
    save_run(tmp_path / "adaptive" / "trajectory.npz", run)
    monkeypatch.setattr(
        Clearance, "below", lambda self, q, threshold=0.0: [("base", "target", -0.1)]
    )
    runs = R.find_runs(tmp_path)
    scene = R.ReplayScene(server.visualizer(), runs, stride=1)
    tr = scene.tracks[0]
    assert tr.overlap is not None and tr.overlap.objects  # the base's and the target's boxes
    anim = scene.animation()
    clips = {path.lower(): clip for path, clip in anim.clips.items()}
    for j in tr.overlap.objects:
        clip = clips[f"/meshcat/adaptive/overlap/{j}"]
        visible = np.array(clip.tracks["visible"].values)
        np.testing.assert_array_equal(visible[: len(tr.frames)], overlap[tr.frames])
        # posed as the body: the base's shape at the base pose composed with the shape's
        # placement on the base link (the free flyer's frame is the base link's)
        link = tr.overlap.clearance.links[j]
        if link == "base":
            obj = tr.overlap.clearance.geometry_model.geometryObjects[j]
            expected = pin.XYZQUATToSE3(run["base_pose"][0]) * obj.placement
            np.testing.assert_allclose(clip.tracks["position"].values[0], expected.translation,
                                       atol=1e-12)  # fmt: skip
    page = R.write_html(runs, tmp_path / "r.html").read_text()
    assert "bodies interpenetrating (contact is not modelled)" in page


def test_shorter_run_holds_its_last_pose(tmp_path: Path, server: R.MeshcatServer) -> None:
    shutil.copy(CHASER_URDF, tmp_path / "robot.urdf")
    for name, duration in (("adaptive", 2.0), ("non_adaptive", 1.0)):
        (tmp_path / name).mkdir()
        run = synthetic_run(duration, 0.05, complete=name == "adaptive")
        save_run(tmp_path / name / "trajectory.npz", run)
    scene = R.ReplayScene(server.visualizer(), R.find_runs(tmp_path))
    assert scene.duration == pytest.approx(2.0)
    anim = scene.animation()
    clips = {path.lower(): clip for path, clip in anim.clips.items()}
    pos = clips["/meshcat/non_adaptive/robot/visuals/base_0"].tracks["position"]
    assert pos.frames[-1] == pytest.approx(2.0) and pos.values[-1] == pos.values[-2]


def test_bad_stride_and_speed(comparison: Path, server: R.MeshcatServer) -> None:
    runs = R.find_runs(comparison)
    with pytest.raises(ConfigError, match="stride=0"):
        R.ReplayScene(server.visualizer(), runs, stride=0)
    scene = R.ReplayScene(server.visualizer(), runs)
    with pytest.raises(ConfigError, match="speed=0"):
        scene.animation(speed=0)


def test_player_grows_and_restarts_the_trace(comparison: Path, server: R.MeshcatServer) -> None:
    vis = server.visualizer()
    scene = R.ReplayScene(vis, R.find_runs(comparison)[:1])
    show = scene.player()
    tree = server._bridge.tree  # what a browser connecting now would be sent
    trace = tree["meshcat"]["adaptive"]["trace"]
    show(scene.duration / 2)
    half = len(trace)
    assert 0 < half < len(scene.tracks[0].segments)
    show(scene.duration)
    assert len(trace) == len(scene.tracks[0].segments)
    show(0.0)  # looped
    assert len(tree["meshcat"]["adaptive"].get("trace", {})) == 0


# ---------------------------------------------------------------------- the HTML file
def _assert_self_contained(page: str) -> None:
    urls = set(re.findall(r"""(?:https?|wss?|ftp)://[^\s"'<>)]*""", page))
    # three.js names XHTML by its namespace URI (nothing is fetched from it); the viewer's
    # connect() builds the live server's websocket URL, and the static page never calls it
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}`"}, urls
    assert "viewer.connect()" not in page
    assert not re.search(r"<(?:script|img|link|iframe)[^>]+(?:src|href)=", page)
    assert "new MeshCat.Viewer" in page
    # the scene: msgpack commands in data: URLs, read by fetch() from the page itself
    assert page.count('fetch("data:application/octet-binary;base64,') > 10


def test_write_html(comparison: Path, tmp_path: Path) -> None:
    runs = R.find_runs(comparison)
    out = R.write_html(runs, tmp_path / "replay.html", title="paper <demo>", loop=False)
    page = out.read_text()
    _assert_self_contained(page)
    assert "<title>paper &lt;demo&gt;</title>" in page
    assert "adaptive" in page and "non_adaptive" in page  # the legend
    assert sorted(p.name for p in tmp_path.iterdir()) == ["replay.html"]  # no temporary left
    with pytest.raises(ConfigError, match="does not exist"):
        R.write_html(runs[:1], tmp_path / "no_dir" / "replay.html")


def test_html_never_replaces_an_input_or_an_unforced_file(
    comparison: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--html`` onto the run's own trajectory.npz or robot.urdf is refused even with
    --force (it used to replace the run file with HTML, exit 0); an existing file of
    someone else's needs --force; the refused files are untouched."""
    import hashlib

    def digest(p: Path) -> str:
        return hashlib.sha256(p.read_bytes()).hexdigest()

    run_dir = comparison / "adaptive"
    for victim in (run_dir / "trajectory.npz", comparison / "robot.urdf"):
        before = digest(victim)
        for extra in ([], ["--force"]):
            err = _cli_error(capsys, str(run_dir), "--html", str(victim), *extra)
            assert "is an input of this command" in err
        assert digest(victim) == before
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    assert "exists (use --force" in _cli_error(capsys, str(run_dir), "--html", str(notes))
    assert notes.read_text() == "mine"
    assert cli.main(["replay", str(run_dir), "--html", str(notes), "--force"]) == 0
    assert notes.read_text().lstrip().startswith("<!DOCTYPE html>")


@pytest.mark.slow
def test_html_of_a_60_s_comparison_stays_under_20_MB(tmp_path: Path) -> None:
    # 60 s at the controller-rate-independent default: 30 frames per second of run
    root = write_comparison(tmp_path / "long", duration=60.0, dt=1 / 30)
    start = time.perf_counter()
    out = R.write_html(R.find_runs(root), tmp_path / "long.html")
    elapsed = time.perf_counter() - start
    size = out.stat().st_size
    print(f"60 s comparison: {size / 1e6:.1f} MB HTML in {elapsed:.1f} s")
    assert size < 20e6


# ---------------------------------------------------------------------- the live server
def _listening_addresses(port: int) -> list[str]:
    """Local addresses with a listening TCP socket on ``port`` (from /proc/net/tcp)."""
    out = []
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, p = local.split(":")
        if int(p, 16) == port and state == "0A":  # LISTEN
            out.append(socket.inet_ntoa(bytes.fromhex(addr)[::-1]))
    return out


def test_server_listens_on_loopback_only(server: R.MeshcatServer) -> None:
    port = server.port
    assert server.url == f"http://127.0.0.1:{port}/static/"
    assert server._bridge.zmq_url.startswith("tcp://127.0.0.1:")
    if Path("/proc/net/tcp").exists():
        assert _listening_addresses(port) == ["127.0.0.1"]
    zmq_port = int(server._bridge.zmq_url.rsplit(":", 1)[1])
    if Path("/proc/net/tcp").exists():
        assert _listening_addresses(zmq_port) == ["127.0.0.1"]
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("GET", "/static/")
    response = conn.getresponse()
    assert response.status == 200 and b"MeshCat" in response.read()
    # another loopback address of this machine: refused, the socket is bound to 127.0.0.1
    with pytest.raises(OSError), socket.create_connection(("127.0.0.2", port), timeout=2):
        pass


def test_port_in_use() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(ConfigError, match=f"port {port} on 127.0.0.1 is already in use"):
            R.MeshcatServer(port).start()
    # the port is free again: a server binds it and stops, releasing it
    with R.MeshcatServer(port) as srv:
        assert srv.port == port
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))


def test_serve_plays_and_stops(comparison: Path) -> None:
    stop = threading.Event()
    lines: list[str] = []
    port = _free_port()
    thread = threading.Thread(
        target=R.serve,
        args=(R.find_runs(comparison),),
        kwargs={
            "port": port,
            "speed": 20.0,
            "wait_for_browser": False,
            "out": lines.append,
            "stop": stop,
        },
    )
    thread.start()
    time.sleep(1.0)  # four loops at 20x
    stop.set()
    thread.join(timeout=10)
    assert not thread.is_alive()
    assert lines[0].endswith(f"http://127.0.0.1:{port}/static/")
    assert lines[-1] == "Ctrl-C to stop"
    with socket.socket() as s:  # released
        s.bind(("127.0.0.1", port))


def _start_cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "ffadapt.cli", "replay", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )


def test_cli_serve_ctrl_c_stops_cleanly(comparison: Path) -> None:
    port = _free_port()
    proc = _start_cli(str(comparison), "--port", str(port), "--no-wait")
    try:
        first = proc.stdout.readline()
        assert first.strip().endswith(f"at http://127.0.0.1:{port}/static/"), first
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert out.strip().endswith("stopped") and err == ""


# ---------------------------------------------------------------------- CLI errors
def _cli_error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    assert cli.main(["replay", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ffadapt replay: error: "), err
    return err


def test_cli_missing_run_directory(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert "no such file or directory" in _cli_error(capsys, str(tmp_path / "nope"))


def test_cli_invalid_run_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    run = synthetic_run(1.0, 0.05)
    run["phi"] = run["phi"][:, :6]
    np.savez(tmp_path / "trajectory.npz", **{**run, "metadata": np.array("{}")})
    assert "metadata is missing field(s)" in _cli_error(capsys, str(tmp_path))


def test_cli_urdf_mismatch(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    run = synthetic_run(1.0, 0.05)
    run["metadata"]["joint_names"] = [f"j{i}" for i in range(7)]
    save_run(tmp_path / "trajectory.npz", run)
    shutil.copy(CHASER_URDF, tmp_path / "robot.urdf")
    assert "do not match the run's joint_names" in _cli_error(capsys, str(tmp_path))


def test_cli_port_in_use(capsys: pytest.CaptureFixture[str], comparison: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        err = _cli_error(capsys, str(comparison), "--port", str(port))
    assert f"port {port} on 127.0.0.1 is already in use" in err


def test_cli_bad_options(capsys: pytest.CaptureFixture[str], comparison: Path) -> None:
    assert "speed=-1.0" in _cli_error(capsys, str(comparison), "--speed", "-1", "--html", "x")
    assert "stride=0" in _cli_error(capsys, str(comparison), "--stride", "0", "--html", "x")


def test_cli_html(capsys: pytest.CaptureFixture[str], comparison: Path, tmp_path: Path) -> None:
    out = tmp_path / "replay.html"
    assert cli.main(["replay", str(comparison / "adaptive"), "--html", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    _assert_self_contained(out.read_text())


def test_script_wrapper(comparison: Path, tmp_path: Path) -> None:
    out = tmp_path / "replay.html"
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "replay.py"),
            str(comparison / "adaptive"),
            "--html",
            str(out),
            "--stride",
            "10",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 0


# ---------------------------------------------------------------------- real browser
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
#: headless Chromium as root in a container. WebGL (three.js) runs on SwiftShader, on the
#: CPU: --enable-unsafe-swiftshader opts in explicitly (without it Chromium 156 still falls
#: back to it, with a deprecation warning); --use-gl=swiftshader gives no WebGL context at all
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--window-size=1000,700",  # a 1000 x 557 page: the window's height includes its frame
    "--hide-scrollbars",
)


def _browser_missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install selenium)"
    for path, package in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not os.access(path, os.X_OK):
            return f"{path} not found: install Debian's {package} (.ci/browser.sh)"
    return None


@pytest.fixture()
def browser(tmp_path: Path) -> Iterator[Any]:
    reason = _browser_missing()
    if reason:
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'chromium-profile'}"):
        options.add_argument(flag)
    # no network: every host name but the live server's fails to resolve
    options.add_argument("--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1")
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(30)
    try:
        yield driver
    finally:
        driver.quit()


def _screenshot(driver: Any) -> np.ndarray:
    from io import BytesIO

    from PIL import Image

    return np.asarray(Image.open(BytesIO(driver.get_screenshot_as_png())).convert("RGB"))


def _wait_for_scene(driver: Any, timeout: float = 20.0) -> None:
    """Until the viewer has the robot's nodes and, for an animation, has started it."""
    script = """
        if (typeof viewer === 'undefined' && typeof window.viewer === 'undefined') return false;
        const v = window.viewer || viewer;
        const root = v.scene_tree.children['meshcat'];
        return root !== undefined && Object.keys(root.children).length > 0
            && document.querySelector('canvas') !== null;
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if driver.execute_script(script):
            time.sleep(0.3)  # the frame after the last command
            return
        time.sleep(0.1)
    raise AssertionError("the meshcat scene did not appear")


def _robot_pixels(image: np.ndarray, empty: np.ndarray) -> float:
    """Fraction of pixels that differ from the empty scene by more than shading noise."""
    return float((np.abs(image.astype(int) - empty.astype(int)).sum(axis=2) > 30).mean())


def _set_robot_visible(driver: Any, visible: bool) -> None:
    driver.execute_script(
        "const v = window.viewer || viewer;"
        f"v.scene_tree.children['meshcat'].object.visible = {str(visible).lower()};"
        "v.set_dirty();"
    )
    time.sleep(0.3)


@pytest.mark.browser
def test_html_in_headless_chromium(browser: Any, comparison: Path, tmp_path: Path) -> None:
    start = time.perf_counter()
    page = R.write_html(R.find_runs(comparison), tmp_path / "replay.html", title="ffadapt replay")
    browser.get(page.as_uri())
    _wait_for_scene(browser)
    assert browser.execute_script("return viewer.animator.actions.length") > 0
    # WebGL really is there (three.js renders into a webgl context, not a 2d fallback)
    assert browser.execute_script(
        "return document.querySelector('canvas').getContext('webgl2') !== null"
        " || document.querySelector('canvas').getContext('webgl') !== null"
    )
    time.sleep(1.0)
    first, t_first = _screenshot(browser), browser.execute_script("return viewer.animator.time")
    time.sleep(1.0)
    second, t_second = _screenshot(browser), browser.execute_script("return viewer.animator.time")
    _set_robot_visible(browser, False)
    empty = _screenshot(browser)
    _set_robot_visible(browser, True)

    assert first.shape == second.shape == empty.shape and first.shape[0] > 300
    assert empty.std() > 0  # the background gradient: the canvas itself is drawn
    drawn = _robot_pixels(first, empty)
    assert drawn > 0.02, f"only {drawn:.2%} of the pixels show the robots"
    # the default camera frames the whole scene: no robot or trace pixel on the image's
    # border (a body cut by the frame would reach it)
    mask = np.abs(first.astype(int) - empty.astype(int)).sum(axis=2) > 30
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    margins = (rows[0], mask.shape[0] - 1 - rows[-1], cols[0], mask.shape[1] - 1 - cols[-1])
    print(f"framing margins (top, bottom, left, right) [px]: {margins} of {mask.shape}")
    assert min(margins) > 0, margins
    # gold base bodies (URDF colour 0.85 0.68 0.25), lit: red well above blue
    gold = (first[..., 0].astype(int) - first[..., 2] > 60) & (first[..., 1] > 80)
    assert gold.mean() > 0.002
    # the animation advances, in its clock (which may have looped) and on screen
    assert t_second != t_first
    moved = (np.abs(second.astype(int) - first.astype(int)).sum(axis=2) > 30).mean()
    assert moved > 0.002, f"only {moved:.3%} of the pixels changed in 1 s"
    # nothing came from the network (the resolver blocks it; this says nothing was tried)
    fetched = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
        ".filter(n => !n.startsWith('data:'))"
    )
    assert fetched == []
    errors = [e["message"] for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []  # e.g. "THREE.WebGLRenderer: Error creating WebGL context."
    # it loops: past the end, the clock starts again and the animation keeps playing
    duration = browser.execute_script("return viewer.animator.duration")
    assert duration == pytest.approx(4.0)
    deadline = time.monotonic() + 2 * duration
    times = []
    while time.monotonic() < deadline and not (len(times) > 1 and times[-1] < times[-2]):
        time.sleep(0.2)
        times.append(browser.execute_script("return viewer.animator.time"))
    assert len(times) > 1 and times[-1] < times[-2], times
    assert browser.execute_script("return viewer.animator.playing")
    target = os.environ.get("FFADAPT_SCREENSHOT")
    if target:  # the README picture: near the end, paused, meshcat's controls open
        browser.set_window_size(1280, 760)
        browser.execute_script(
            f"const a = viewer.animator; a.pause(); a.seek({0.9 * duration});"
            f"a.display_progress({0.9 * duration}); viewer.gui.open(); viewer.set_dirty();"
        )
        time.sleep(0.5)
        _save_png(_screenshot(browser), Path(target))
    print(f"browser test: {time.perf_counter() - start:.1f} s, robots on {drawn:.1%} of pixels")


def _save_png(image: np.ndarray, path: Path) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path, optimize=True)  # about 40 kB: flat shading, few colours


@pytest.mark.browser
def test_live_server_in_headless_chromium(browser: Any, comparison: Path) -> None:
    stop = threading.Event()
    lines: list[str] = []
    port = _free_port()
    thread = threading.Thread(
        target=R.serve,
        args=(R.find_runs(comparison),),
        kwargs={"port": port, "out": lines.append, "stop": stop},
    )
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not lines and time.monotonic() < deadline:
            time.sleep(0.05)
        browser.get(f"http://127.0.0.1:{port}/static/")
        _wait_for_scene(browser)
        time.sleep(0.7)
        first = _screenshot(browser)
        # the server pushes frames from Python; on a loaded machine it skips frames, so
        # wait (up to 10 s) for the picture to change rather than a fixed second
        for waited in range(1, 11):  # noqa: B007 - the assertion below reports it
            time.sleep(1.0)
            second = _screenshot(browser)
            moved = (np.abs(second.astype(int) - first.astype(int)).sum(axis=2) > 30).mean()
            if moved > 0.002:
                break
        _set_robot_visible(browser, False)
        empty = _screenshot(browser)
    finally:
        stop.set()
        thread.join(timeout=10)
    assert _robot_pixels(first, empty) > 0.02
    assert moved > 0.002, f"only {moved:.3%} of the pixels changed in {waited} s"
