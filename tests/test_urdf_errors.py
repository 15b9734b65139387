"""Loading a bad URDF raises an ffadapt error that names the file and the problem.

The bad files are the shipped chaser (``models/chaser.urdf``) with one substitution, written
to ``tmp_path``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.dynamics import compute_dynamics
from ffadapt.exceptions import FFAdaptError, ModelError, URDFError
from ffadapt.robot import FreeFloatingRobot, UnlimitedJointWarning
from ffadapt.scenarios import paper

CHASER = paper.CHASER_URDF.read_text(encoding="utf-8")
LINK_INERTIA = '<inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>'
BASE_INERTIA = '<inertia ixx="17.28" ixy="0.0" ixz="0.0" iyy="19.2" iyz="0.0" izz="21.12"/>'
#: joint 2's limit in the shipped chaser (the first pitch joint)
PITCH_LIMIT = '<limit lower="-1.33" upper="2.967" velocity="1.5" effort="50"/>'
ANTENNA = (
    '<link name="antenna"/>'
    '<joint name="antenna_mount" type="fixed"><parent link="base"/><child link="antenna"/>'
    "</joint></robot>"
)


def substitute(old: str, new: str) -> Callable[[str], str]:
    """Replace the first occurrence of ``old`` (which must be there) by ``new``."""

    def edit(text: str) -> str:
        assert old in text, f"{old!r} not in the chaser URDF"
        return text.replace(old, new, 1)

    return edit


def write(tmp_path: Path, text: str, name: str = "bad.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load(path: Path, ee: str = paper.EE_LINK, **kwargs: str) -> FreeFloatingRobot:
    return FreeFloatingRobot.from_urdf(path, ee, **kwargs)


def assert_names(error: FFAdaptError, path: Path, *fragments: str) -> None:
    """The message is one line and names the file and each fragment of the problem."""
    message = str(error)
    assert isinstance(error, FFAdaptError)
    assert "\n" not in message, message
    assert str(path) in message, message
    for fragment in fragments:
        assert fragment in message, message


# --------------------------------------------------------------------------- file level


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.urdf"
    with pytest.raises(URDFError) as info:
        load(path)
    assert_names(info.value, path, "not found")
    assert info.value.path == str(path)


@pytest.mark.parametrize(
    "text",
    [CHASER[: len(CHASER) // 2], "not xml at all", CHASER.replace("</link>", "", 1)],
    ids=["truncated", "not-xml", "unclosed-tag"],
)
def test_malformed_xml(tmp_path: Path, text: str, capfd: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, text)
    with pytest.raises(URDFError) as info:
        load(path)
    assert_names(info.value, path, "malformed XML")
    # the parser's own complaint (line, column) is passed on, and nothing else is printed
    assert "line" in str(info.value)
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")


def test_malformed_string() -> None:
    with pytest.raises(URDFError) as info:
        FreeFloatingRobot.from_string(CHASER[:1000], paper.EE_LINK)
    assert "<string>" in str(info.value) and "malformed XML" in str(info.value)


# --------------------------------------------------------------------------- links and paths


def test_missing_end_effector_link(tmp_path: Path) -> None:
    path = write(tmp_path, CHASER)
    with pytest.raises(URDFError) as info:
        load(path, ee="gripper")
    assert_names(info.value, path, "'gripper'", "not found")


def test_missing_base_link(tmp_path: Path) -> None:
    path = write(tmp_path, CHASER)
    with pytest.raises(URDFError) as info:
        load(path, base_link="satellite")
    assert_names(info.value, path, "'satellite'", "not found")


def test_missing_target_link(tmp_path: Path) -> None:
    path = write(tmp_path, CHASER)
    with pytest.raises(URDFError) as info:
        load(path, target_link="payload")
    assert_names(info.value, path, "'payload'", "not found")


def test_end_effector_on_another_branch(tmp_path: Path) -> None:
    """An end-effector beside the arm: the arm's joints are off the base-to-EE path."""
    path = write(tmp_path, CHASER.replace("</robot>", ANTENNA))
    with pytest.raises(ModelError) as info:
        load(path, ee="antenna")
    assert_names(info.value, path, "'joint1'", "not on the path", "'antenna'")


@pytest.mark.parametrize("base", ["target", "link3"])
def test_base_not_the_root(tmp_path: Path, base: str) -> None:
    """A base that is no ancestor of the EE ('target'), or an ancestor other than the root."""
    path = write(tmp_path, CHASER)
    with pytest.raises(URDFError) as info:
        load(path, base_link=base)
    assert_names(info.value, path, f"base link {base!r}", "root")


def test_end_effector_is_the_base(tmp_path: Path) -> None:
    path = write(tmp_path, CHASER)
    with pytest.raises(URDFError) as info:
        load(path, ee="base")
    assert_names(info.value, path, "no serial path", "same link")


def test_not_one_tree(tmp_path: Path) -> None:
    path = write(tmp_path, CHASER.replace("</robot>", '<link name="lost"/></robot>'))
    with pytest.raises(URDFError) as info:
        load(path)
    assert_names(info.value, path, "one tree", "'lost'")


@pytest.mark.parametrize(
    ("edit", "fragments"),
    [
        # link1 becomes joint2's child too: two parents
        (substitute('<child link="link2"/>', '<child link="link1"/>'), ("'link1'", "two parent")),
        # joint2 hangs link2 under link3: link2 -> link3 -> link2, cut off from the base
        (substitute('<parent link="link1"/>', '<parent link="link3"/>'), ("cycle", "'base'")),
        (substitute('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), ("'joint1'", "axis")),
        (substitute('<axis xyz="0 0 1"/>', '<axis xyz="0 0"/>'), ("'joint1'", "axis")),
        (substitute('lower="-1.33"', 'lower="3.5"'), ("'joint2'", "lower limit 3.5")),
        (substitute('effort="50"', 'effort="-5"'), ("'joint1'", "negative effort")),
        (
            substitute('<box size="0.805 0.719 0.625"/>', '<box size="1 1"/>'),
            ("'base'", "box size"),
        ),
        (substitute('radius="0.055" length="0.22"', 'radius="-1" length="0.22"'), ("cylinder",)),
        (substitute('<link name="link3">', '<link name="link2">'), ("two links", "'link2'")),
    ],
)
def test_structure_errors(tmp_path: Path, edit: Callable[[str], str], fragments) -> None:
    """Graph and joint problems are found before any search or Pinocchio sees the file (a
    cycle used to send the path search into an endless loop)."""
    path = write(tmp_path, edit(CHASER))
    with pytest.raises(URDFError) as info:
        load(path)
    assert_names(info.value, path, *fragments)


def test_a_non_unit_axis_is_normalised(tmp_path: Path, paper_chaser) -> None:
    """An axis of length 2 means the same joint as the unit one (URDF: the axis is a
    direction); the model is the shipped one to round-off."""
    path = write(tmp_path, CHASER.replace('<axis xyz="0 1 0"/>', '<axis xyz="0 2 0"/>'))
    robot = load(path, target_link="target")
    q = pin.neutral(robot.base_model)
    q[7:] = paper.INITIAL_PHI
    H = pin.crba(robot.base_model, robot.base_model.createData(), q)
    H0 = pin.crba(paper_chaser.base_model, paper_chaser.base_model.createData(), q)
    np.testing.assert_allclose(H, H0, rtol=0, atol=1e-12)  # round-off of a 13x13 CRBA


def _chain(n: int) -> str:
    link = (
        '<link name="l{i}"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )
    parts = ['<robot name="chain">', link.format(i=0)]
    for i in range(1, n + 1):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>' + link.format(i=i)
        )
    return "".join(parts) + "</robot>"


def test_too_large_urdfs_are_refused_before_pinocchio(tmp_path: Path) -> None:
    """A 1000-joint chain made Pinocchio's Data (nv^3 tensors) exhaust 24 GB; it is refused
    from the joint count, in milliseconds."""
    import time

    from ffadapt.robot import urdf as U

    path = write(tmp_path, _chain(U.MAX_MOVABLE_JOINTS + 1))
    t0 = time.perf_counter()
    with pytest.raises(URDFError) as info:
        load(path, ee=f"l{U.MAX_MOVABLE_JOINTS + 1}")
    assert time.perf_counter() - t0 < 5.0  # [s] generous: it is a count
    assert_names(info.value, path, "movable joints", f"at most {U.MAX_MOVABLE_JOINTS}")
    big = tmp_path / "big.urdf"
    big.write_bytes(b" " * (U.MAX_URDF_BYTES + 1))
    with pytest.raises(URDFError, match="bytes; URDFs of more than"):
        load(big)


def test_urdfdom_messages_do_not_reach_stderr(capfd: pytest.CaptureFixture[str]) -> None:
    """What Pinocchio's URDF parser prints on file descriptor 2 is folded into the one-line
    error instead (here a joint whose child link is missing, which only urdfdom sees)."""
    from ffadapt.robot.model import _pin_model

    xml = (
        '<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/>'
        '<child link="b"/></joint></robot>'
    )
    with pytest.raises(URDFError) as info:
        _pin_model(xml, "x.urdf")
    out, err = capfd.readouterr()
    assert err == "" and out == ""
    assert "\n" not in str(info.value) and "Pinocchio could not build the model" in str(info.value)


# --------------------------------------------------------------------------- mass properties


@pytest.mark.parametrize(
    ("edit", "fragments"),
    [
        (
            substitute('<mass value="3.3"/>', '<mass value="-3.3"/>'),
            ("'link1'", "non-positive mass"),
        ),
        # zero mass with a nonzero inertia is no massless placeholder
        (substitute('<mass value="3.3"/>', '<mass value="0"/>'), ("'link1'", "non-positive mass")),
        (substitute('<mass value="134.4"/>', '<mass value="nan"/>'), ("'base'", "mass")),
        # eigenvalues 0.0056 +- 0.01: indefinite
        (
            substitute(LINK_INERTIA, LINK_INERTIA.replace('ixy="0"', 'ixy="0.01"')),
            ("'link1'", "not positive definite"),
        ),
        (
            substitute(LINK_INERTIA, LINK_INERTIA.replace('izz="0.0056"', 'izz="0"')),
            ("'link1'", "not positive definite"),
        ),
        # 60 > 17.28 + 19.2: no mass distribution has these principal moments
        (
            substitute(BASE_INERTIA, BASE_INERTIA.replace('izz="21.12"', 'izz="60.0"')),
            ("'base'", "triangle inequality"),
        ),
    ],
    ids=["negative-mass", "zero-mass", "nan-mass", "indefinite", "singular", "triangle"],
)
def test_invalid_mass_properties(
    tmp_path: Path, edit: Callable[[str], str], fragments: tuple[str, ...]
) -> None:
    path = write(tmp_path, edit(CHASER))
    with pytest.raises(URDFError) as info:
        load(path)
    assert_names(info.value, path, *fragments)


def test_all_zero_inertial_is_massless(tmp_path: Path) -> None:
    """``<mass value="0"/>`` with a zero inertia means "massless" (the panda URDF has such)."""
    zero = LINK_INERTIA.replace("0.0056", "0")
    text = substitute('<mass value="3.3"/>', '<mass value="0"/>')(CHASER)
    path = write(tmp_path, substitute(LINK_INERTIA, zero)(text))
    robot = load(path)
    assert robot.total_mass == pytest.approx(297.5 - 3.3, rel=1e-14)  # round-off of a sum


def test_valid_chaser_loads_silently(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = load(write(tmp_path, CHASER, "chaser.urdf"), target_link=paper.TARGET_LINK)
    assert robot.unlimited_joints == []
    assert np.all(np.isfinite(robot.limits.lower)) and np.all(np.isfinite(robot.limits.upper))


# --------------------------------------------------------------------------- unlimited joints


@pytest.mark.parametrize(
    "edit",
    [
        substitute(PITCH_LIMIT, ""),
        substitute(
            '<joint name="joint2" type="revolute">', '<joint name="joint2" type="continuous">'
        ),
    ],
    ids=["no-limit", "continuous"],
)
def test_unlimited_joint(
    tmp_path: Path, edit: Callable[[str], str], rng: np.random.Generator
) -> None:
    """joint2 without position limit: a warning, ±inf limits, and a working model."""
    path = write(tmp_path, edit(CHASER))
    with pytest.warns(UnlimitedJointWarning, match="joint2"):
        robot = load(path, target_link=paper.TARGET_LINK)
    assert robot.unlimited_joints == ["joint2"]
    assert robot.limits.lower[1] == -np.inf and robot.limits.upper[1] == np.inf
    finite = np.arange(robot.n) != 1
    assert np.all(np.isfinite(robot.limits.lower[finite]))
    assert np.all(np.isfinite(robot.limits.upper[finite]))

    q_b, v_b = robot.random_state(rng)
    assert abs(q_b[8]) <= np.pi  # unlimited joints are drawn in ±π
    q_b[8] = 10.0  # [rad] beyond one turn: no limit to hold it
    q_i, v_i = robot.to_inverted(q_b, v_b)
    dyn = compute_dynamics(robot, q_i, v_i)
    assert np.all(np.isfinite(dyn.H)) and np.linalg.eigvalsh(dyn.H)[0] > 0
    a = pin.aba(robot.inverted_model, robot.inverted_data, q_i, v_i, np.zeros(6 + robot.n))
    assert np.all(np.isfinite(a))
    q_b2, v_b2 = robot.to_base(q_i, v_i)
    assert q_b2[8] == 10.0  # reversed and negated twice: exact
    np.testing.assert_allclose(v_b2, v_b, rtol=0, atol=1e-12)  # round-off of the round trip
