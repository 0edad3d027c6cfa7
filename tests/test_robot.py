"""The thesis arm against its closed-form model, loading, validation and inertial edits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import thesis_dynamics
from fbl_pin import InvalidArgument, InvalidRobot, RobotNotFound, load_robot, load_urdf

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


def test_continuous_joints_are_rejected():
    with pytest.raises(InvalidRobot, match="nq = 4 != nv = 2"):
        load_robot("double_pendulum_continuous")


def test_bad_edits(two_link):
    with pytest.raises(InvalidArgument, match="wrong size; expected 2 instead of 3"):
        two_link.with_masses([1.0, 2.0, 3.0])
    with pytest.raises(InvalidArgument, match="non-negative"):
        two_link.with_masses([-1.0, 2.0])
    with pytest.raises(InvalidArgument, match="finite"):
        two_link.with_masses([np.nan, 2.0])
    with pytest.raises(InvalidArgument, match="no frame 'hand'"):
        two_link.with_payload(1.0, "hand")
