"""Clearance between the robot's bodies (ffadapt.robot.collision): signed distances against
hand-computed ones, invariance under a rigid motion of the whole robot, neighbours left out,
the shipped chaser's start, robots without shapes, and collision meshes that cannot be
loaded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.cli import main
from ffadapt.exceptions import URDFError
from ffadapt.robot import Clearance, FreeFloatingRobot
from ffadapt.scenarios import paper
from ffadapt.scenarios.paper import load_paper_chaser

INERTIAL = (
    '<inertial><mass value="1.0"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)


def _shape(kind: str, size: float) -> str:
    if kind == "box":
        return f'<box size="{size} {size} {size}"/>'
    return f'<sphere radius="{size / 2}"/>'


def _probe_xml(kind: str, size: float = 1.0) -> str:
    """A base carrying a cube (or sphere) of edge (diameter) ``size`` at its origin, and a
    chain yaw (joint a) - slide along x (joint b) - yaw about its own centre (joint c) ending
    in a second one: the second shape's centre is at ``x = φ_b`` on the base's x axis,
    turned by ``φ_c``. Link a carries a small sphere inside the base (neighbours: never
    measured against the base)."""
    shape = _shape(kind, size)
    xml = f"""<robot name="probe">
      <link name="base">{INERTIAL}
        <collision><geometry>{shape}</geometry></collision></link>
      <joint name="a" type="revolute"><parent link="base"/><child link="la"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
      <link name="la">{INERTIAL}
        <collision><origin xyz="0 0 -0.4"/><geometry><sphere radius="0.05"/></geometry>
        </collision></link>
      <joint name="b" type="prismatic"><parent link="la"/><child link="lb"/>
        <axis xyz="1 0 0"/><limit lower="-5" upper="5" velocity="1" effort="1"/></joint>
      <link name="lb">{INERTIAL}</link>
      <joint name="c" type="revolute"><parent link="lb"/><child link="tip"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
      <link name="tip">{INERTIAL}<collision><geometry>{shape}</geometry></collision></link>
    </robot>"""
    return xml


def probe_robot(kind: str, size: float = 1.0) -> FreeFloatingRobot:
    """The robot of :func:`_probe_xml`."""
    return FreeFloatingRobot.from_string(_probe_xml(kind, size), "tip")


def at_origin(robot: FreeFloatingRobot, phi: list[float]) -> np.ndarray:
    return robot.base_configuration(np.array([0, 0, 0, 0, 0, 0, 1.0]), np.array(phi))


# GJK/EPA stop within 1e-10 m of the exact distance for boxes and spheres (measured
# 5e-11 m); 1e-6 m leaves room and is far below anything a clearance check resolves
TOL = 1e-6


@pytest.mark.parametrize("x", [2.0, 1.3, 1.05, 0.9, 0.6, 0.25])
@pytest.mark.parametrize("kind", ["box", "sphere"])
def test_signed_distance_of_aligned_shapes(kind: str, x: float) -> None:
    """Two unit cubes with parallel faces, or two unit spheres, centres ``x`` apart: the
    signed distance is ``x - 1`` (negative: the depth of the overlap)."""
    clearance = Clearance(probe_robot(kind))
    d, pair = clearance.at(at_origin(clearance.robot, [0.0, x, 0.0]))
    assert d == pytest.approx(x - 1.0, abs=TOL)
    assert pair == ("base", "tip")


@pytest.mark.parametrize("x", [1.6, 1.25, 1.15])
def test_signed_distance_of_a_turned_cube(x: float) -> None:
    """A unit cube turned by 45 deg about z presents an edge to the other's face: the edge
    is ``1/sqrt(2)`` from its centre, so the signed distance is ``x - 1/2 - 1/sqrt(2)``,
    separated (x = 1.6, 1.25) or overlapping by 57 mm (x = 1.15; the shortest way out is
    back along x, since the edge is far from the face's rim)."""
    clearance = Clearance(probe_robot("box"))
    d, _ = clearance.at(at_origin(clearance.robot, [0.0, x, np.pi / 4]))
    assert d == pytest.approx(x - 0.5 - np.sqrt(0.5), abs=TOL)


def test_neighbours_and_shapes_of_one_body_are_not_measured() -> None:
    """The base and link a are neighbours (joint a): their pair is left out, although link
    a's sphere lies inside the base cube; link a and the tip are not neighbours."""
    clearance = Clearance(probe_robot("box"))
    assert sorted(clearance.pairs) == [("base", "tip"), ("la", "tip")]
    d, pair = clearance.at(at_origin(clearance.robot, [0.0, 3.0, 0.0]))
    assert d > 0 and pair == ("base", "tip")


def test_shipped_chaser_pairs_are_all_non_neighbouring_bodies() -> None:
    """Every measured pair of the shipped chaser joins two bodies that are not parent and
    child, and every pair of shapes on such bodies is measured."""
    robot = load_paper_chaser()
    clearance = Clearance(robot)
    gm, model = clearance.geometry_model, robot.base_model
    joints = [g.parentJoint for g in gm.geometryObjects]
    measured = {(p.first, p.second) for p in gm.collisionPairs}
    for i in range(len(joints)):
        for j in range(i + 1, len(joints)):
            a, b = joints[i], joints[j]
            neighbours = a == b or model.parents[a] == b or model.parents[b] == a
            names = (clearance.links[i], clearance.links[j])
            assert ((i, j) in measured) == (not neighbours), names
    linked = {frozenset(p) for p in clearance.pairs}
    assert frozenset(("base", "target")) in linked
    assert frozenset(("link5", "target")) in linked  # link 7's body holds the target
    assert frozenset(("link6", "target")) not in linked  # they share joint 7


def test_every_link_of_the_shipped_chaser_has_collision_shapes() -> None:
    robot = load_paper_chaser()
    links = {link.name for link in robot.urdf.robot.links if link.collisions}
    assert links == {link.name for link in robot.urdf.robot.links}


def test_clearance_is_invariant_under_a_rigid_motion_of_the_whole_robot(rng) -> None:
    """Moving and turning the base (the whole robot with it) changes no distance."""
    robot = load_paper_chaser()
    clearance = Clearance(robot)
    phi = paper.INITIAL_PHI
    ref = clearance.distances(robot.base_configuration(paper.INITIAL_BASE_POSE, phi))
    for _ in range(5):
        pose = pin.SE3ToXYZQUAT(pin.SE3.Random())
        d = clearance.distances(robot.base_configuration(pose, phi))
        # coal's GJK stops within its tolerance (1e-6) of the distance between curved shapes
        # (the links' cylinders): measured differences up to 1.5e-6 m between poses
        np.testing.assert_allclose(d, ref, atol=1e-5)


def _random_rows(rng, k: int) -> tuple[Clearance, list[np.ndarray], np.ndarray, np.ndarray]:
    """The paper's chaser's Clearance and ``k`` random base-rooted states, also as run rows."""
    robot = load_paper_chaser()
    rows = [robot.random_state(rng)[0] for _ in range(k)]
    return Clearance(robot), rows, np.array([q[:7] for q in rows]), np.array([q[7:] for q in rows])


def test_along_agrees_with_at(rng) -> None:
    clearance, rows, base_pose, phi = _random_rows(rng, 6)
    d, pairs = clearance.along(base_pose, phi)
    for q, dk, pk in zip(rows, d, pairs):
        dq, pq = clearance.at(q)
        # GJK starts from the previous call's guess: the same query may differ in the last
        # digits (measured 4e-13 m)
        assert pk == pq and dk == pytest.approx(dq, abs=1e-9)


def test_along_is_a_function_of_the_rows_alone(rng) -> None:
    """GJK's warm start made a run's clearance depend on the queries before it (the same
    paper-noisy rows measured twice differed by 7.7e-7 m); along() starts afresh: to the bit."""
    clearance, rows, base_pose, phi = _random_rows(rng, 8)
    first, _ = clearance.along(base_pose, phi)
    for q in rows[::-1]:  # other queries in between
        clearance.at(q)
    again, _ = clearance.along(base_pose, phi)
    assert np.array_equal(first, again)


def test_shipped_chaser_start_is_clear() -> None:
    """The default start keeps every non-neighbouring pair at least 2 cm apart."""
    robot = load_paper_chaser()
    q0 = robot.base_configuration(paper.INITIAL_BASE_POSE, paper.INITIAL_PHI)
    d, pair = Clearance(robot).at(q0)
    assert d >= 0.02, (d, pair)


def test_robot_without_shapes_has_nan_clearance() -> None:
    text = paper.CHASER_URDF.read_text(encoding="utf-8")
    import re

    bare = re.sub(r"<collision>.*?</collision>", "", text, flags=re.S)
    robot = FreeFloatingRobot.from_string(bare, "ee", target_link="target")
    clearance = Clearance(robot)
    assert clearance.num_pairs == 0
    q = robot.base_configuration(paper.INITIAL_BASE_POSE, paper.INITIAL_PHI)
    d, pair = clearance.at(q)
    assert np.isnan(d) and pair is None
    ds, pairs = clearance.along(q[None, :7], q[None, 7:])
    assert np.isnan(ds).all() and pairs == [None]


PROBE_MESH = '<collision><geometry><mesh filename="meshes/la.stl"/></geometry></collision>'


def _with_missing_mesh(tmp_path: Path) -> Path:
    """The probe robot, as a file, with link a's sphere replaced by a mesh that is not there."""
    text = _probe_xml("box")
    start = text.index("<collision>", text.index('<link name="la">'))
    end = text.index("</collision>", start) + len("</collision>")
    path = tmp_path / "mesh.urdf"
    path.write_text(text[:start] + PROBE_MESH + text[end:], encoding="utf-8")
    return path


def test_unloadable_collision_mesh_is_a_urdf_error_naming_file_and_link(tmp_path: Path) -> None:
    path = _with_missing_mesh(tmp_path)
    robot = FreeFloatingRobot.from_urdf(path, "tip")  # the dynamics need no geometry
    with pytest.raises(URDFError) as info:
        Clearance(robot)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message and "link 'la'" in message and "meshes/la.stl" in message


def test_model_cli_refuses_an_unloadable_collision_mesh(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _with_missing_mesh(tmp_path)
    assert main(["model", str(path), "--ee", "tip"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("ffadapt model: error: "), err
    assert str(path) in err and "link 'la'" in err and "cannot be loaded" in err


# ---------------------------------------------------------------------- runs


def test_a_run_records_its_clearance_and_closest_pair() -> None:
    """simulate() fills the run file's clearance from the recorded rows (the same numbers as
    Clearance.along on them) and puts the closest approach into the metadata."""
    from ffadapt.scenarios import practical_scenario, simulate

    scenario = practical_scenario()
    run = simulate(scenario, adapt=True, duration=0.05).run
    expected, pairs = Clearance(scenario.robot).along(run.base_pose, run.phi)
    # GJK starts from the previous query's guess: the last digits may differ (measured 4e-13)
    np.testing.assert_allclose(run.clearance, expected, rtol=0, atol=1e-9)
    closest = run.metadata["min_clearance"]
    k = int(np.argmin(expected))
    assert closest["pair"] == list(pairs[k]) and closest["t"] == run.t[k]
    assert closest["distance_m"] == pytest.approx(expected[k], abs=1e-9)
    assert closest["distance_m"] >= 0.02


def _overlapping_scenario():
    """The practical scenario on a chaser whose target box is 3 m long: it reaches into the
    base from the start."""
    from ffadapt.scenarios import practical_scenario

    text = paper.CHASER_URDF.read_text(encoding="utf-8")
    start = text.index("<collision>", text.index('<link name="target">'))
    end = text.index("</collision>", start) + len("</collision>")
    big = '<collision><geometry><box size="3 3 3"/></geometry></collision>'
    robot = FreeFloatingRobot.from_string(
        text[:start] + big + text[end:], "ee", base_link="base", target_link="target"
    )
    return practical_scenario(robot=robot)


def test_an_interpenetrating_run_is_reported_in_the_summary_and_the_log(tmp_path: Path) -> None:
    import json

    from ffadapt.studies import run_comparison

    lines: list[str] = []
    run_comparison(_overlapping_scenario(), tmp_path / "o", duration=0.02, log=lines.append)
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    warnings = [s for s in lines if "interpenetrate" in s]
    assert len(warnings) == 2  # one line per run
    for label in ("adaptive", "non_adaptive"):
        entry = summary["runs"][label]
        assert entry["min_clearance_m"] < 0
        assert entry["min_clearance_pair"] == ["base", "target"]
        assert entry["min_clearance_t"] == pytest.approx(0.0, abs=0.02)
        line = next(s for s in warnings if f" {label}:" in s)
        assert "base and target" in line and "t = " in line and "100 % of the rows" in line


def test_a_clear_run_logs_no_overlap_and_reports_its_clearance(tmp_path: Path) -> None:
    import json

    from ffadapt.scenarios import practical_scenario
    from ffadapt.studies import run_comparison

    lines: list[str] = []
    run_comparison(practical_scenario(), tmp_path / "c", duration=0.02, log=lines.append)
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert not [s for s in lines if "interpenetrate" in s]
    for entry in summary["runs"].values():
        assert entry["min_clearance_m"] >= 0.02 and len(entry["min_clearance_pair"]) == 2


@pytest.mark.slow
def test_the_default_comparison_keeps_two_centimetres_over_the_whole_run() -> None:
    """The scene's promise (docs/modelling.md): both runs of the default ``ffadapt
    simulate`` (practical, 32 s) keep every pair of non-neighbouring bodies at least 2 cm
    apart in every recorded row (measured 5.7 cm), and finish."""
    from ffadapt.scenarios import practical_scenario, simulate

    sc = practical_scenario()
    for adapt in (True, False):
        res = simulate(sc, adapt=adapt)
        assert res.complete, res.message
        assert res.run.t[-1] == pytest.approx(sc.duration)
        assert np.nanmin(res.run.clearance) >= 0.02, res.metadata["min_clearance"]


def test_a_run_of_a_robot_whose_meshes_do_not_load_keeps_going_without_clearance(
    tmp_path: Path,
) -> None:
    """simulate() warns and records NaN rather than losing the run."""
    from ffadapt.robot import ClearanceWarning
    from ffadapt.scenarios import practical_scenario, simulate

    text = paper.CHASER_URDF.read_text(encoding="utf-8")
    start = text.index("<collision>", text.index('<link name="link3">'))
    end = text.index("</collision>", start) + len("</collision>")
    path = tmp_path / "mesh.urdf"
    mesh = '<collision><geometry><mesh filename="meshes/link3.stl"/></geometry></collision>'
    path.write_text(text[:start] + mesh + text[end:], encoding="utf-8")
    robot = FreeFloatingRobot.from_urdf(path, "ee", target_link="target")
    with pytest.warns(ClearanceWarning, match="link3"):
        res = simulate(practical_scenario(robot=robot), adapt=False, duration=0.02)
    assert res.complete and np.isnan(res.run.clearance).all()
    assert res.run.metadata["min_clearance"] == {"distance_m": None, "pair": None, "t": None}
