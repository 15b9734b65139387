"""The base-rooted and the inverted-chain model describe the same physics.

Every check runs on both robots of ``conftest.py`` (the paper's chaser and the panda chaser),
on seeded random states. States come from :meth:`FreeFloatingRobot.random_state` (base-rooted,
base twist and joint rates ~ N(0, 1)) and are converted with ``to_inverted``.

Scales, for the tolerances below: total mass ~330 kg, positions within ~3 m of the origin,
velocities ~1 m/s and ~1 rad/s, so momenta are ~1e3 and kinetic energies ~1e2-1e3 J.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ffadapt.dynamics import center_of_mass, kinetic_energy, spatial_momentum_world
from ffadapt.robot import FreeFloatingRobot

N_STATES = 20  # random states per robot and check

LOCAL = pin.ReferenceFrame.LOCAL
BODY = pin.FrameType.BODY


def states(robot: FreeFloatingRobot, rng: np.random.Generator, count: int = N_STATES):
    """``count`` random states as (q_base, v_base, q_inv, v_inv)."""
    for _ in range(count):
        q_b, v_b = robot.random_state(rng)
        q_i, v_i = robot.to_inverted(q_b, v_b)
        yield q_b, v_b, q_i, v_i


def se3_error(M1: pin.SE3, M2: pin.SE3) -> float:
    """Distance between two poses: |log(M1^-1 M2)| ([m] and [rad] mixed, both small)."""
    return float(np.linalg.norm(pin.log6(M1.actInv(M2)).vector))


def pose_error(x1: np.ndarray, x2: np.ndarray) -> float:
    """Distance between two poses given as x y z qx qy qz qw (the quaternion sign is free)."""
    return se3_error(pin.XYZQUATToSE3(x1), pin.XYZQUATToSE3(x2))


def path_links(robot: FreeFloatingRobot) -> list[str]:
    return list(robot.link_offsets)


# --------------------------------------------------------------------------- structure


def test_no_gravity_in_orbit(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """The URDF parser's default gravity (-9.81 z) must not survive: the system is in orbit."""
    q_b, _ = robot.random_state(rng)
    q_i, _ = robot.to_inverted(q_b)
    for model, q in ((robot.base_model, q_b), (robot.inverted_model, q_i)):
        np.testing.assert_array_equal(model.gravity.vector, np.zeros(6))
        g = pin.computeGeneralizedGravity(model, model.createData(), q)
        np.testing.assert_array_equal(g, np.zeros(model.nv))


def test_total_mass(robot: FreeFloatingRobot) -> None:
    urdf_mass = sum(
        link.inertial.mass for link in robot.urdf.robot.links if link.inertial is not None
    )
    for model in (robot.base_model, robot.inverted_model):
        # summing ~15 masses of ~1-200 kg: a few ulps of 331 kg
        assert pin.computeTotalMass(model) == pytest.approx(urdf_mass, rel=1e-14)
    assert robot.total_mass == pytest.approx(urdf_mass, rel=1e-14)


def test_paper_chaser_mass(paper_chaser: FreeFloatingRobot) -> None:
    # 134.4 kg base (0.8 x Table III) + 7 x 3.3 kg links + 140 kg target (Tables II-IV)
    assert paper_chaser.total_mass == pytest.approx(297.5, rel=1e-14)  # round-off of a sum


def test_joint_orders(robot: FreeFloatingRobot) -> None:
    assert robot.n == 7
    assert list(robot.base_model.names)[2:] == robot.joint_names
    assert list(robot.inverted_model.names)[2:] == robot.joint_names[::-1]
    assert robot.inverted_joint_names == robot.joint_names[::-1]
    # the inverted chain's root body holds the end-effector and the grasped target
    root_frames = {f.name for f in robot.inverted_model.frames if f.parentJoint == 1}
    assert {robot.ee_link, robot.target_link} <= root_frames
    tip_frames = {f.name for f in robot.inverted_model.frames if f.parentJoint == robot.tip_joint}
    assert robot.base_link in tip_frames


def test_limits_reversed(robot: FreeFloatingRobot) -> None:
    """The inverted model's limits are the URDF limits, reversed and negated."""
    lower = robot.inverted_model.lowerPositionLimit[7:]
    upper = robot.inverted_model.upperPositionLimit[7:]
    assert np.array_equal(lower, -robot.limits.upper[::-1])
    assert np.array_equal(upper, -robot.limits.lower[::-1])
    assert np.array_equal(robot.base_model.lowerPositionLimit[7:], robot.limits.lower)


# --------------------------------------------------------------------------- same physics


def test_same_com_energy_momentum(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    mb, mi = robot.base_model, robot.inverted_model
    db, di = mb.createData(), mi.createData()
    worst = np.zeros(4)
    for q_b, v_b, q_i, v_i in states(robot, rng):
        com_b, com_i = center_of_mass(mb, db, q_b), center_of_mass(mi, di, q_i)
        ke_b, ke_i = kinetic_energy(mb, db, q_b, v_b), kinetic_energy(mi, di, q_i, v_i)
        h_b = spatial_momentum_world(mb, db, q_b, v_b)
        h_i = spatial_momentum_world(mi, di, q_i, v_i)
        # round-off of chained placements over a ~3 m tree (measured 6e-16 m)
        np.testing.assert_allclose(com_i, com_b, rtol=0, atol=1e-12)
        # a sum of ~10 body energies of up to ~1e3 J: relative round-off (measured 6e-16)
        assert ke_i == pytest.approx(ke_b, rel=1e-12)
        # momenta ~1e3 (angular about the world origin): relative round-off, measured 8e-16
        scale = np.linalg.norm(h_b)
        np.testing.assert_allclose(h_i[:3], h_b[:3], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(h_i[3:], h_b[3:], rtol=0, atol=1e-12 * scale)
        worst = np.maximum(
            worst,
            [
                np.max(np.abs(com_i - com_b)),
                abs(ke_i - ke_b) / ke_b,
                np.max(np.abs(h_i[:3] - h_b[:3])) / scale,
                np.max(np.abs(h_i[3:] - h_b[3:])) / scale,
            ],
        )
    print(f"{robot.name}: worst CoM [m], rel. KE, rel. linear, rel. angular momentum: {worst}")


def test_momentum_helper_against_centroidal(
    robot: FreeFloatingRobot, rng: np.random.Generator
) -> None:
    """spatial_momentum_world agrees with Pinocchio's centroidal momentum moved to the origin."""
    for model in (robot.base_model, robot.inverted_model):
        data = model.createData()
        for q_b, v_b, q_i, v_i in states(robot, rng, 5):
            q, v = (q_b, v_b) if model is robot.base_model else (q_i, v_i)
            h = spatial_momentum_world(model, data, q, v)
            hg = pin.computeCentroidalMomentum(model, data, q, v)  # about the CoM
            angular_origin = hg.angular + np.cross(data.com[0], hg.linear)
            scale = np.linalg.norm(h)
            # two sums over ~10 bodies: relative round-off
            np.testing.assert_allclose(h[:3], hg.linear, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(h[3:], angular_origin, rtol=0, atol=1e-12 * scale)


def test_round_trip(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """to_base(to_inverted(x)) == x, and the other way round."""
    for q_b, v_b, q_i, v_i in states(robot, rng):
        q_b2, v_b2 = robot.to_base(q_i, v_i)
        # a pose through ~10 placements and back: round-off, measured 1.2e-15 (m, rad)
        assert pose_error(q_b2[:7], q_b[:7]) < 1e-12
        np.testing.assert_array_equal(q_b2[7:], q_b[7:])  # joints only reversed and negated
        # twists ~1 through ~10 motion transforms and back: round-off, measured 1.6e-15
        np.testing.assert_allclose(v_b2, v_b, rtol=0, atol=1e-12)
        q_i2, v_i2 = robot.to_inverted(q_b2, v_b2)
        assert pose_error(q_i2[:7], q_i[:7]) < 1e-12
        np.testing.assert_allclose(v_i2, v_i, rtol=0, atol=1e-12)
        # configuration only
        q_b3, none = robot.to_base(q_i)
        assert none is None and pose_error(q_b3[:7], q_b[:7]) < 1e-12


def test_ee_is_inverted_root(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """The base model's EE pose and LOCAL twist are the inverted model's root joint's."""
    mb, mi = robot.base_model, robot.inverted_model
    db, di = mb.createData(), mi.createData()
    fid = mb.getFrameId(robot.ee_link, BODY)
    for q_b, v_b, q_i, v_i in states(robot, rng):
        pin.forwardKinematics(mb, db, q_b, v_b)
        M_ee = pin.updateFramePlacement(mb, db, fid)
        v_ee = pin.getFrameVelocity(mb, db, fid, LOCAL).vector
        pin.forwardKinematics(mi, di, q_i, v_i)
        # round-off of a ~2 m chain of placements and twists (measured 1.6e-15)
        assert se3_error(di.oMi[1], M_ee) < 1e-12
        np.testing.assert_allclose(di.v[1].vector, v_ee, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v_i[:6], v_ee, rtol=0, atol=1e-12)


def test_every_link_same_place_and_velocity(
    robot: FreeFloatingRobot, rng: np.random.Generator
) -> None:
    """Each link is at the same world pose with the same twist in both models.

    On the path, the inverted model's link frame is the original one moved by
    ``robot.link_offsets[link]``; off the path (target, hand, fingers) frames are unchanged.
    """
    mb, mi = robot.base_model, robot.inverted_model
    db, di = mb.createData(), mi.createData()
    links = [f.name for f in mb.frames if f.type == BODY]
    assert set(links) == {f.name for f in mi.frames if f.type == BODY}
    for q_b, v_b, q_i, v_i in states(robot, rng, 5):
        pin.forwardKinematics(mb, db, q_b, v_b)
        pin.forwardKinematics(mi, di, q_i, v_i)
        pin.updateFramePlacements(mb, db)
        pin.updateFramePlacements(mi, di)
        for link in links:
            fb, fi = mb.getFrameId(link, BODY), mi.getFrameId(link, BODY)
            off = robot.link_offsets.get(link, pin.SE3.Identity())
            # placements and twists through <= ~12 joints: round-off (measured 1.1e-15 and
            # 1.8e-15)
            assert se3_error(di.oMf[fi] * off, db.oMf[fb]) < 1e-12, link
            v_inv_frame = pin.getFrameVelocity(mi, di, fi, LOCAL)
            v_base_frame = pin.getFrameVelocity(mb, db, fb, LOCAL)
            np.testing.assert_allclose(
                off.actInv(v_inv_frame).vector, v_base_frame.vector, rtol=0, atol=1e-12
            )


# --------------------------------------------------------------------------- same motion


def inverted_torque(robot: FreeFloatingRobot, tau: np.ndarray) -> np.ndarray:
    """Generalised force of the inverted model for joint torques ``tau`` in URDF order/sign."""
    return np.concatenate([np.zeros(6), robot.phi_to_inverted(tau)])


def base_torque(tau: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros(6), tau])


def test_same_motion_under_same_torques(robot: FreeFloatingRobot, rng: np.random.Generator) -> None:
    """Forward dynamics of both models: same joint, end-effector and base accelerations.

    Pinocchio's free-flyer acceleration ``ddq[:6]`` is the time derivative of the LOCAL twist,
    which is the frame's spatial acceleration in LOCAL coordinates
    (``getFrameAcceleration(..., LOCAL)``), not the classical acceleration of its origin.
    """
    mb, mi = robot.base_model, robot.inverted_model
    db, di = mb.createData(), mi.createData()
    fid_ee = mb.getFrameId(robot.ee_link, BODY)
    fid_base = mi.getFrameId(robot.base_link, BODY)
    off = robot.link_offsets[robot.base_link]
    worst = np.zeros(3)
    for q_b, v_b, q_i, v_i in states(robot, rng):
        tau = rng.normal(scale=10.0, size=robot.n)  # [N m]
        a_b = pin.aba(mb, db, q_b, v_b, base_torque(tau)).copy()
        a_i = pin.aba(mi, di, q_i, v_i, inverted_torque(robot, tau)).copy()
        scale = max(1.0, np.max(np.abs(a_b)))
        # accelerations up to ~800 rad/s^2 (light wrist links under 10 N m): relative
        # round-off of two O(n) recursions with cond(H) up to 3e5, measured 3e-13 of the
        # largest entry (joints) and 2e-15 (end-effector, base)
        tol = 1e-11 * scale
        np.testing.assert_allclose(a_i[6:], robot.phi_to_inverted(a_b[6:]), rtol=0, atol=tol)
        pin.forwardKinematics(mb, db, q_b, v_b, a_b)
        a_ee = pin.getFrameAcceleration(mb, db, fid_ee, LOCAL).vector
        np.testing.assert_allclose(a_i[:6], a_ee, rtol=0, atol=tol)
        pin.forwardKinematics(mi, di, q_i, v_i, a_i)
        a_base = off.actInv(pin.getFrameAcceleration(mi, di, fid_base, LOCAL)).vector
        np.testing.assert_allclose(a_base, a_b[:6], rtol=0, atol=tol)
        worst = np.maximum(
            worst,
            [
                np.max(np.abs(a_i[6:] - robot.phi_to_inverted(a_b[6:]))) / scale,
                np.max(np.abs(a_i[:6] - a_ee)) / scale,
                np.max(np.abs(a_base - a_b[:6])) / scale,
            ],
        )
    print(f"{robot.name}: worst rel. joint, EE, base acceleration difference: {worst}")


def test_same_motion_over_small_steps(
    robot: FreeFloatingRobot, rng: np.random.Generator, rk4_step
) -> None:
    """Integrate ±h in each model under the same torques; compare the converted states.

    Also a finite-difference check of the acceleration mapping that uses neither
    ``getFrameAcceleration`` nor the offsets: the central difference of the converted
    inverted-model velocities is the base model's ``aba``.
    """
    h = 1e-6  # [s]
    mb, mi = robot.base_model, robot.inverted_model
    db, di = mb.createData(), mi.createData()
    for q_b, v_b, q_i, v_i in states(robot, rng, 5):
        tau = rng.normal(scale=10.0, size=robot.n)  # [N m]
        a_b = pin.aba(mb, db, q_b, v_b, base_torque(tau)).copy()
        v_conv = []
        for step in (h, -h):
            qb1, vb1 = rk4_step(mb, db, q_b, v_b, base_torque(tau), step)
            qi1, vi1 = rk4_step(mi, di, q_i, v_i, inverted_torque(robot, tau), step)
            qb2, vb2 = robot.to_base(qi1, vi1)
            # two independent integrations, RK4 error ~h^5 |d5x| negligible: round-off of
            # the conversion (measured 3e-15)
            assert pose_error(qb2[:7], qb1[:7]) < 1e-12
            np.testing.assert_allclose(qb2[7:], qb1[7:], rtol=0, atol=1e-12)
            np.testing.assert_allclose(vb2, vb1, rtol=0, atol=1e-12)
            v_conv.append(vb2)
        fd = (v_conv[0] - v_conv[1]) / (2 * h)
        # the light wrist links under 10 N m reach ~800 rad/s^2 and jerks ~1e6 rad/s^3:
        # central-difference truncation h^2/6 |jerk| dominates round-off (eps |v| / h ~ 2e-9),
        # measured 4e-10 of the largest acceleration (it shrinks as h^2)
        np.testing.assert_allclose(fd, a_b, rtol=0, atol=1e-8 * max(1.0, np.max(np.abs(a_b))))
