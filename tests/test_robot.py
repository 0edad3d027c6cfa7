"""The thesis arm against its closed-form model, loading, validation and inertial edits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from conftest import thesis_dynamics
from fbl_pin import InvalidArgument, InvalidRobot, Robot, RobotNotFound, load_robot, load_urdf

REPO = Path(__file__).resolve().parents[1]


def random_states(count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-np.pi, np.pi, (3, 2))) for _ in range(count)]  # type: ignore[misc]


def test_two_link_matches_thesis_closed_form(two_link):
    # Pinocchio's RNEA/CRBA/ABA on urdf/two_link.urdf against eq. (4.4)-(4.8).
    # Magnitudes are O(100) N m, so 1e-12 relative is ~1e-10 absolute: round-off level.
    for q, v, a in random_states(200, seed=1):
        mass, coriolis, gravity = thesis_dynamics(q, v)
        tau = mass @ a + coriolis + gravity
        np.testing.assert_allclose(two_link.mass_matrix(q), mass, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            two_link.nonlinear_effects(q, v), coriolis + gravity, rtol=1e-12, atol=1e-11
        )
        np.testing.assert_allclose(two_link.gravity_torque(q), gravity, rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(two_link.inverse_dynamics(q, v, a), tau, rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(two_link.forward_dynamics(q, v, tau), a, rtol=1e-10, atol=1e-11)


def test_two_link_geometry_matches_thesis(two_link):
    # Angles from the horizontal: q = 0 stretches the arm along +x; tip at l1 + l2 = 2.5 m.
    np.testing.assert_allclose(two_link.frame_position(np.zeros(2), "tip"), [2.5, 0, 0], atol=1e-15)
    q = np.array([0.3, 0.4])
    expected = [np.cos(0.3) + 1.5 * np.cos(0.7), 0.0, np.sin(0.3) + 1.5 * np.sin(0.7)]
    np.testing.assert_allclose(two_link.frame_position(q, "tip"), expected, atol=1e-14)
    np.testing.assert_allclose(two_link.masses, [2.0, 3.0])
    assert two_link.joint_names == ["joint1", "joint2"]


def test_urdf_path_and_example_robot_data_names(ur5, panda):
    assert load_urdf(REPO / "urdf" / "two_link.urdf").nq == 2
    assert load_robot(str(REPO / "urdf" / "two_link.urdf")).name == "two_link"
    assert (ur5.nq, panda.nq) == (6, 9)
    assert load_robot("double_pendulum").nq == 2


def test_mass_change_leaves_original_untouched(two_link):
    changed = two_link.with_masses([2.5, 1.0])
    np.testing.assert_allclose(changed.masses, [2.5, 1.0])
    np.testing.assert_allclose(two_link.masses, [2.0, 3.0])
    q, v, a = random_states(1, seed=2)[0]
    mass, coriolis, gravity = thesis_dynamics(q, v, m1=2.5, m2=1.0)
    np.testing.assert_allclose(
        changed.inverse_dynamics(q, v, a), mass @ a + coriolis + gravity, rtol=1e-12, atol=1e-11
    )
    assert changed.model is not two_link.model


def test_payload_at_tip_equals_heavier_tip_mass(two_link):
    # A 1 kg point mass at the tip frame is exactly m2 = 3 + 1 kg at the link end.
    loaded = two_link.with_payload(1.0, "tip")
    np.testing.assert_allclose(loaded.masses, [2.0, 4.0])
    q, v, a = random_states(1, seed=3)[0]
    mass, coriolis, gravity = thesis_dynamics(q, v, m2=4.0)
    np.testing.assert_allclose(
        loaded.inverse_dynamics(q, v, a), mass @ a + coriolis + gravity, rtol=1e-12, atol=1e-11
    )
    np.testing.assert_allclose(two_link.masses, [2.0, 3.0])


def test_mass_scale(ur5):
    scaled = ur5.with_mass_scale(np.full(6, 1.5))
    np.testing.assert_allclose(scaled.masses, 1.5 * ur5.masses)
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(
        scaled.gravity_torque(q), 1.5 * ur5.gravity_torque(q), rtol=1e-12, atol=1e-12
    )


def test_missing_file(tmp_path):
    with pytest.raises(RobotNotFound, match="does not exist"):
        load_robot(tmp_path / "nope.urdf")


def test_malformed_xml(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(InvalidRobot, match="not well-formed XML"):
        load_robot(path)


def test_not_a_robot(tmp_path):
    path = tmp_path / "other.urdf"
    path.write_text("<sdf version='1.6'/>")
    with pytest.raises(InvalidRobot, match="expected <robot>"):
        load_robot(path)


def test_no_actuated_joint(tmp_path):
    path = tmp_path / "static.urdf"
    path.write_text(
        "<robot name='static'><link name='base'/><link name='arm'/>"
        "<joint name='weld' type='fixed'><parent link='base'/><child link='arm'/></joint></robot>"
    )
    with pytest.raises(InvalidRobot, match="no actuated joint"):
        load_robot(path)


def test_unknown_name_lists_choices():
    with pytest.raises(RobotNotFound, match=r"unknown robot 'ur55'.*ur5"):
        load_robot("ur55")


def test_continuous_joints_load_with_one_angle_each():
    robot = load_robot("double_pendulum_continuous")
    assert (robot.nq, robot.nv, robot.configuration_size) == (2, 2, 4)
    assert robot.joint_types == ["continuous", "continuous"]
    np.testing.assert_array_equal(robot.continuous_joints, [True, True])


def test_bad_edits(two_link):
    with pytest.raises(InvalidArgument, match="wrong size; expected 2 instead of 3"):
        two_link.with_masses([1.0, 2.0, 3.0])
    with pytest.raises(InvalidArgument, match="non-negative"):
        two_link.with_masses([-1.0, 2.0])
    with pytest.raises(InvalidArgument, match="finite"):
        two_link.with_masses([np.nan, 2.0])
    with pytest.raises(InvalidArgument, match="no frame 'hand'"):
        two_link.with_payload(1.0, "hand")


# -- continuous joints: joint angles, Pinocchio's configuration, integrate and difference -------
@pytest.fixture(scope="module")
def kinova():
    # Kinova Gen3: joints 1, 4 and 6 are continuous (Pinocchio's RUBZ, nq = 2, nv = 1).
    return load_robot("kinova", geometry=False)


def test_kinova_has_three_continuous_joints(kinova):
    assert (kinova.nq, kinova.nv, kinova.configuration_size) == (6, 6, 9)
    assert kinova.joint_types == [
        "continuous", "revolute", "revolute", "continuous", "revolute", "continuous"
    ]  # fmt: skip
    # the neutral configuration (cos 0, sin 0) per continuous joint is the angle 0
    np.testing.assert_array_equal(kinova.configuration(np.zeros(6)), pin.neutral(kinova.model))
    np.testing.assert_array_equal(kinova.angles(pin.neutral(kinova.model)), np.zeros(6))


def test_angles_integrate_as_pinocchio_integrates_the_configuration(kinova):
    # Adding v dt to the angles is pinocchio.integrate on the configuration: the angle is
    # the configuration lifted to the real line. Both are a few operations on numbers of
    # order 1, so they agree to rounding (measured 2.2e-16); 1e-15 is 4.5 ulps at 1.
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        q, v = rng.uniform(-10.0, 10.0, 6), rng.uniform(-5.0, 5.0, 6)
        integrated = pin.integrate(kinova.model, kinova.configuration(q), v * 1e-3)
        worst = max(worst, np.abs(kinova.configuration(q + v * 1e-3) - integrated).max())
        # and back: angles() inverts configuration() up to whole turns
        back = kinova.angles(kinova.configuration(q))
        np.testing.assert_allclose(kinova.wrapped(back - q), 0.0, atol=1e-13)
    assert worst <= 1e-15


def test_joint_error_is_pinocchio_difference_and_wraps(kinova):
    rng = np.random.default_rng(4)
    for _ in range(200):
        q, q_desired = rng.uniform(-10.0, 10.0, (2, 6))
        error = kinova.joint_error(q_desired, q)
        expected = pin.difference(
            kinova.model, kinova.configuration(q), kinova.configuration(q_desired)
        )
        np.testing.assert_array_equal(error, expected)
        # continuous joints: the shortest rotation, in (-pi, pi]; revolute: the plain difference
        assert np.all(np.abs(error[kinova.continuous_joints]) <= np.pi)
        np.testing.assert_array_equal(error[[1, 2, 4]], (q_desired - q)[[1, 2, 4]])
        # on_same_turn moves the reference by whole turns only, onto the error above
        shifted = kinova.on_same_turn(q_desired, q)
        np.testing.assert_allclose(shifted - q, error, atol=1e-13)
        turns = (shifted - q_desired) / (2 * np.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-13)
    # a whole turn apart is no error at all on a continuous joint, 2 pi on a revolute one
    turn = np.full(6, 2 * np.pi)
    np.testing.assert_allclose(kinova.joint_error(turn, np.zeros(6))[[0, 3, 5]], 0.0, atol=1e-15)
    np.testing.assert_array_equal(kinova.joint_error(turn, np.zeros(6))[[1, 2, 4]], 2 * np.pi)


def test_arms_without_continuous_joints_keep_plain_vectors(ur5):
    # Bit for bit what they were before continuous joints: no map, no copy, plain subtraction.
    q, q_desired = np.random.default_rng(5).uniform(-4.0, 4.0, (2, 6))
    assert ur5.configuration(q) is q
    assert ur5.on_same_turn(q_desired, q) is q_desired
    np.testing.assert_array_equal(ur5.joint_error(q_desired, q), q_desired - q)
    assert not ur5.has_continuous_joints and ur5.configuration_size == ur5.nq == 6


def test_numeric_dynamics_take_angles(kinova):
    # Robot's dynamics take joint angles; Pinocchio's take the configuration.
    rng = np.random.default_rng(6)
    q, v, a = rng.uniform(-3.0, 3.0, (3, 6))
    configuration = kinova.configuration(q)
    np.testing.assert_array_equal(
        kinova.inverse_dynamics(q, v, a),
        pin.rnea(kinova.model, kinova.model.createData(), configuration, v, a),
    )
    # a whole turn of a continuous joint is the same pose: the same dynamics
    turned = q + 2 * np.pi * kinova.continuous_joints
    np.testing.assert_allclose(kinova.mass_matrix(turned), kinova.mass_matrix(q), atol=1e-12)


def test_desk_mounted_so100_is_built_fixed_to_the_world():
    # example-robot-data's loader adds a free-flyer; the arm stands on a desk.
    robot = load_robot("so100", geometry=False)
    assert (robot.nq, robot.configuration_size) == (6, 6)
    assert robot.model.joints[1].shortname() != "JointModelFreeFlyer"


def test_floating_base_and_spherical_joints_are_refused_saying_so():
    with pytest.raises(InvalidRobot, match=r"floating base .* free-flyer .* fixed-base arms only"):
        load_robot("talos", geometry=False)
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "shoulder")
    with pytest.raises(InvalidRobot, match="joint 'shoulder' of type JointModelSpherical"):
        Robot(model, "ball", "test")


def test_geometry_free_loading_gives_the_loaders_model():
    # load_robot(geometry=False) builds the model itself: the same joints, placements,
    # inertias and (talos_arm's SRDF states them) rotor parameters as the loader's.
    for name in ("talos_arm", "so100"):
        fast, full = load_robot(name, geometry=False), load_robot(name)
        assert fast.visual_model is None and full.visual_model is not None
        assert fast.kinematic_signature() == full.kinematic_signature()
        assert fast.joint_names == full.joint_names
        for i in range(1, fast.model.njoints):
            np.testing.assert_array_equal(
                fast.model.inertias[i].toDynamicParameters(),
                full.model.inertias[i].toDynamicParameters(),
            )
    assert np.max(load_robot("talos_arm", geometry=False).model.armature) > 0.0


def test_mimic_joints_are_named_and_kept_independent(panda):
    # panda_finger_joint2 mimics finger 1 in the URDF; Pinocchio's model (no mimic support)
    # keeps it as its own actuated joint, and the robot says so.
    assert panda.mimic_joints == ["panda_finger_joint2"]
    assert "panda_finger_joint2" in panda.joint_names and panda.nq == 9
