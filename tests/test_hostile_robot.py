"""Hostile robot descriptions: bad physics and oversized files are refused at load.

Each probe of the project's hostile-input issue gets a test: what urdfdom (inside
Pinocchio's URDF parser) drops with a note on stderr (NaN or infinite masses, a NaN
inertia component), what it accepts (negative masses, unphysical inertias, a zero joint
axis) and a joint count whose Pinocchio data would not fit in memory. Every refusal must
be the library's own error and name the file and the link or joint. The arms the project
uses, and the example-robot-data catalogue robots that loaded before these checks, must
still load unchanged; the catalogue test lists the three whose files have genuinely
unphysical inertias.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

from fbl_pin import InvalidArgument, InvalidRobot, Robot, load_robot, load_urdf
from fbl_pin.robot import MAX_JOINTS, builtin_urdf

# -- fixtures ----------------------------------------------------------------------------------
LINK1_INERTIA = {"ixx": "0.1", "ixy": "0", "ixz": "0", "iyy": "0.1", "iyz": "0", "izz": "0.1"}


def arm_urdf(
    mass: str = "1.0",
    inertia: dict[str, str] | None = None,
    axis: str = "0 0 1",
    com: str = "0.5 0 0",
    joint_origin: str = "0 0 0",
    joint_type: str = "revolute",
) -> str:
    """A one-joint arm: ``base`` -(``joint1``)- ``link1`` -(fixed ``tip_joint``)- ``tip``.

    ``tip`` carries a 0.5 kg point mass, so ``link1``'s inertial is merged with it.
    """
    components = {**LINK1_INERTIA, **(inertia or {})}
    attributes = " ".join(f'{key}="{value}"' for key, value in components.items())
    return textwrap.dedent(
        f"""\
        <?xml version="1.0"?>
        <robot name="probe">
          <link name="base"/>
          <joint name="joint1" type="{joint_type}">
            <parent link="base"/><child link="link1"/>
            <origin xyz="{joint_origin}" rpy="0 0 0"/>
            <axis xyz="{axis}"/>
            <limit lower="-3" upper="3" effort="10" velocity="5"/>
          </joint>
          <link name="link1">
            <inertial>
              <origin xyz="{com}" rpy="0.1 0.2 0.3"/>
              <mass value="{mass}"/>
              <inertia {attributes}/>
            </inertial>
          </link>
          <joint name="tip_joint" type="fixed">
            <parent link="link1"/><child link="tip"/><origin xyz="1 0 0"/>
          </joint>
          <link name="tip">
            <inertial>
              <mass value="0.5"/>
              <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
            </inertial>
          </link>
        </robot>
        """
    )


def chain_urdf(joints: int) -> str:
    """A chain of ``joints`` revolute joints, each moving a 0.1 kg link (about 330 B each)."""
    parts = ['<?xml version="1.0"?>\n<robot name="chain">\n<link name="base"/>\n']
    parent = "base"
    for i in range(joints):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n'
            f'<link name="l{i}"><inertial><origin xyz="0.05 0 0"/><mass value="0.1"/>'
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>'
            "</inertial></link>\n"
        )
        parent = f"l{i}"
    parts.append("</robot>\n")
    return "".join(parts)


def write(tmp_path: Path, text: str, name: str = "probe.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def refusal(path: Path, max_joints: int = MAX_JOINTS) -> str:
    """The message of the InvalidRobot ``load_urdf(path)`` raises; it must name the file."""
    with pytest.raises(InvalidRobot) as caught:
        load_urdf(path, max_joints=max_joints)
    message = str(caught.value)
    assert str(path) in message
    return message


# -- probes of the issue: inertials ----------------------------------------------------------
@pytest.mark.parametrize("mass", ["nan", "NaN", "inf", "-inf"])
def test_non_finite_mass_is_refused(tmp_path: Path, mass: str) -> None:
    # urdfdom drops the whole <inertial> (stderr only): link1 would silently get mass 0.
    message = refusal(write(tmp_path, arm_urdf(mass=mass)))
    assert "link 'link1'" in message
    assert "<mass value> must be a finite mass > 0 [kg]" in message
    assert repr(mass) in message


def test_one_nan_inertia_component_is_refused(tmp_path: Path) -> None:
    # urdfdom zeroes the whole tensor for one NaN component and keeps the mass.
    message = refusal(write(tmp_path, arm_urdf(inertia={"iyz": "nan"})))
    assert "link 'link1'" in message
    assert "<inertia iyz> must be a finite number [kg m²]" in message


def test_negative_mass_is_refused(tmp_path: Path) -> None:
    # Pinocchio loads it: the body's centre of mass lands at ~1e62 m.
    message = refusal(write(tmp_path, arm_urdf(mass="-1")))
    assert "link 'link1'" in message
    assert "must be > 0 [kg]" in message
    assert "got -1" in message


def test_non_positive_semidefinite_inertia_is_refused(tmp_path: Path) -> None:
    message = refusal(write(tmp_path, arm_urdf(inertia={"ixx": "-0.1"})))
    assert "link 'link1'" in message
    assert "must be positive-semidefinite" in message
    assert "(-0.1, 0.1, 0.1)" in message  # the principal moments [kg m²]


def test_off_diagonal_inertia_that_makes_it_indefinite_is_refused(tmp_path: Path) -> None:
    # Every diagonal entry is positive, but ixy > ixx: one principal moment is negative.
    message = refusal(write(tmp_path, arm_urdf(inertia={"ixy": "0.2"})))
    assert "link 'link1'" in message
    assert "positive-semidefinite" in message


def test_triangle_inequality_violation_is_refused(tmp_path: Path) -> None:
    # Principal moments 0.1, 0.1, 1.0: positive-definite, but no rigid body has them.
    message = refusal(write(tmp_path, arm_urdf(inertia={"izz": "1.0"})))
    assert "link 'link1'" in message
    assert "A + B >= C" in message
    assert "(0.1, 0.1, 1)" in message


def test_triangle_inequality_tolerates_decimal_rounding_of_a_flat_plate(tmp_path: Path) -> None:
    # A flat plate lies on the boundary Izz = Ixx + Iyy; written with 6 significant digits,
    # 1/3 and 2/3 rounded down, it crosses it by 1e-6 (5e-7 of the moments' sum).
    plate = {"ixx": "0.333333", "iyy": "0.666666", "izz": "1.00000"}
    robot = load_urdf(write(tmp_path, arm_urdf(inertia=plate)))
    assert robot.nq == 1
    message = refusal(write(tmp_path, arm_urdf(inertia={**plate, "izz": "1.001"}), "over.urdf"))
    assert "A + B >= C" in message


def test_mass_zero_is_only_a_massless_placeholder(tmp_path: Path) -> None:
    # UR and Franka URDFs write <mass value="0"/> with a zero tensor for tool frames: legal.
    zero = dict.fromkeys(LINK1_INERTIA, "0")
    robot = load_urdf(write(tmp_path, arm_urdf(mass="0", inertia=zero)))
    np.testing.assert_allclose(robot.masses, [0.5])  # only the tip's point mass
    # A rotational inertia without mass is not a body.
    message = refusal(write(tmp_path, arm_urdf(mass="0"), "flywheel.urdf"))
    assert "link 'link1'" in message
    assert "or 0 with an all-zero <inertia>" in message


@pytest.mark.parametrize("com", ["nan 0 0", "0 inf 0", "0.5 0"])
def test_inertial_origin_must_be_three_finite_numbers(tmp_path: Path, com: str) -> None:
    message = refusal(write(tmp_path, arm_urdf(com=com)))
    assert "link 'link1'" in message
    assert "<inertial><origin xyz> [m] must be 3 finite numbers" in message


def test_missing_or_unreadable_inertial_values_are_refused(tmp_path: Path) -> None:
    text = arm_urdf().replace('<mass value="1.0"/>', "<mass/>")
    assert "link 'link1'" in refusal(write(tmp_path, text))
    text = arm_urdf(inertia={"ixx": "heavy"})
    message = refusal(write(tmp_path, text, "words.urdf"))
    assert "link 'link1'" in message
    assert "<inertia ixx> [kg m²] must be a number; got 'heavy'" in message


# -- the cross-check: nothing urdfdom drops goes unnoticed -----------------------------------
def test_a_mass_urdfdom_cannot_read_is_caught_by_the_cross_check(tmp_path: Path) -> None:
    # Python reads "1_0" as 10 kg, urdfdom refuses it and drops link1's <inertial>: the
    # body of joint1 then has the tip's 0.5 kg only. The XML checks pass; the comparison
    # of what Pinocchio built with the XML catches it.
    message = refusal(write(tmp_path, arm_urdf(mass="1_0")))
    assert "['link1', 'tip'] moved by joint 'joint1'" in message
    assert "mass of 10.5 kg in the URDF, but Pinocchio built 0.5 kg" in message


def test_an_inertia_urdfdom_cannot_read_is_caught_by_the_cross_check(tmp_path: Path) -> None:
    # "0.1_0" is 0.1 for Python; urdfdom zeroes link1's tensor but keeps its mass, so the
    # masses agree and only the spatial inertias differ.
    message = refusal(write(tmp_path, arm_urdf(inertia={"ixx": "0.1_0"})))
    assert "moved by joint 'joint1' have a spatial inertia in the URDF that differs" in message


def test_the_cross_check_agrees_with_pinocchio_on_merged_rotated_links(tmp_path: Path) -> None:
    # link1 (rotated inertial frame) and the tip are merged into joint1's body.
    robot = load_urdf(write(tmp_path, arm_urdf()))
    np.testing.assert_allclose(robot.masses, [1.5])


# -- probes of the issue: joints -------------------------------------------------------------
def test_zero_axis_is_refused(tmp_path: Path) -> None:
    # Pinocchio accepts it: a joint that moves nothing, a singular mass matrix.
    message = refusal(write(tmp_path, arm_urdf(axis="0 0 0")))
    assert "joint 'joint1'" in message
    assert "<axis xyz> must be a non-zero direction" in message


@pytest.mark.parametrize("axis", ["nan 0 0", "0 inf 0", "0 0", "0 0 1 0"])
def test_non_finite_or_malformed_axis_is_refused(tmp_path: Path, axis: str) -> None:
    message = refusal(write(tmp_path, arm_urdf(axis=axis)))
    assert "joint 'joint1'" in message
    assert "<axis xyz> must be 3 finite numbers" in message


def test_axis_too_short_for_pinocchio_to_normalise_is_refused(tmp_path: Path) -> None:
    # Its squared length underflows to 0: Eigen's normalize() leaves it as it is.
    message = refusal(write(tmp_path, arm_urdf(axis="1e-200 1e-200 0")))
    assert "joint 'joint1'" in message
    assert "so that Pinocchio can normalise it" in message


def test_bare_axis_element_is_refused(tmp_path: Path) -> None:
    # urdfdom reads <axis/> without xyz as the zero vector.
    text = arm_urdf().replace('<axis xyz="0 0 1"/>', "<axis/>")
    message = refusal(write(tmp_path, text))
    assert "joint 'joint1'" in message
    assert "<axis> has no xyz" in message


@pytest.mark.parametrize("joint_type", ["revolute", "prismatic"])
def test_non_unit_axis_is_normalised_like_pinocchio_does(tmp_path: Path, joint_type: str) -> None:
    unit = load_urdf(write(tmp_path, arm_urdf(joint_type=joint_type)))
    long = load_urdf(write(tmp_path, arm_urdf(axis="0 0 2", joint_type=joint_type), "long.urdf"))
    q = np.array([0.4])
    np.testing.assert_allclose(long.mass_matrix(q), unit.mass_matrix(q), rtol=1e-14)


def test_non_finite_joint_origin_is_refused(tmp_path: Path) -> None:
    message = refusal(write(tmp_path, arm_urdf(joint_origin="0 nan 0")))
    assert "joint 'joint1'" in message
    assert "<origin xyz> [m] must be 3 finite numbers" in message


def test_floating_bases_are_refused_saying_so_and_continuous_joints_load(tmp_path: Path) -> None:
    path = write(tmp_path, arm_urdf(joint_type="floating"), "floating.urdf")
    message = refusal(path)
    assert "has a floating base" in message and "free-flyer" in message
    assert "nq = 7, nv = 6" in message and "fixed-base arms only" in message
    continuous = load_urdf(write(tmp_path, arm_urdf(joint_type="continuous"), "continuous.urdf"))
    assert (continuous.nq, continuous.configuration_size) == (1, 2)
    assert load_robot("double_pendulum_continuous").joint_types == ["continuous"] * 2
    with pytest.raises(InvalidRobot, match=r"has a floating base .*free-flyer"):
        load_robot("solo8")  # its floating base comes from the loader, not from the URDF


# -- resource limit ----------------------------------------------------------------------------
HUGE_PROBE = """
import json, resource, sys, time
import pinocchio as pin
import fbl_pin
from fbl_pin import InvalidRobot, Robot

def peak_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

report = {}
before, start = peak_mb(), time.perf_counter()
try:
    fbl_pin.load_urdf(sys.argv[1])
except InvalidRobot as error:
    report["urdf"] = str(error)
report["urdf_seconds"] = time.perf_counter() - start
# The same robot as a Pinocchio model built in code: Robot() refuses it before createData.
model = pin.Model()
for i in range(1000):
    model.addJoint(i, pin.JointModelRZ(), pin.SE3.Identity(), f"j{i}")
start = time.perf_counter()
try:
    Robot(model, "chain", "code")
except InvalidRobot as error:
    report["model"] = str(error)
report["model_seconds"] = time.perf_counter() - start
report["growth_mb"] = peak_mb() - before
print(json.dumps(report))
"""


def test_thousand_joint_urdf_is_refused_with_bounded_memory(tmp_path: Path) -> None:
    # Pinocchio's createData for this file grows to ~24 GB. The probe runs in a child
    # process capped at 8 GiB of address space, so a regression fails instead of taking
    # the machine's memory.
    path = write(tmp_path, chain_urdf(1000), "chain1000.urdf")
    assert path.stat().st_size > 300_000
    limit = f"import resource; resource.setrlimit(resource.RLIMIT_AS, ({8 << 30}, {8 << 30}))\n"
    child = subprocess.run(
        [sys.executable, "-c", limit + HUGE_PROBE, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert child.returncode == 0, child.stderr
    report = json.loads(child.stdout.strip().splitlines()[-1])
    assert str(path) in report["urdf"]
    assert "has 1000 movable joints, more than max_joints = 64" in report["urdf"]
    assert "pass max_joints=1000 (or more) to fbl_pin.load_urdf" in report["urdf"]
    assert "has 1000 joints, more than max_joints = 64" in report["model"]
    assert report["growth_mb"] < 100.0  # peak RSS growth of the child [MB]


def test_a_urdf_at_the_limit_loads_and_one_past_it_does_not(tmp_path: Path) -> None:
    assert MAX_JOINTS == 64
    at_limit = load_urdf(write(tmp_path, chain_urdf(64), "chain64.urdf"))
    assert at_limit.nq == 64
    past = write(tmp_path, chain_urdf(65), "chain65.urdf")
    assert "has 65 movable joints, more than max_joints = 64" in refusal(past)
    raised = load_urdf(past, max_joints=65)
    assert raised.nq == 65
    # Copies and edits keep the raised limit.
    assert raised.with_mass_scale(np.full(65, 2.0)).max_joints == 65
    assert load_robot(past, max_joints=65).nq == 65


def test_fixed_joints_and_transmissions_do_not_count(tmp_path: Path) -> None:
    # Fixed joints are merged into their parent body; <transmission> names joints too.
    text = chain_urdf(2).replace(
        "</robot>",
        "".join(
            f'<joint name="f{i}" type="fixed"><parent link="l1"/><child link="x{i}"/></joint>'
            f'<link name="x{i}"/><transmission name="t{i}"><joint name="j1"/></transmission>'
            for i in range(100)
        )
        + "</robot>",
    )
    assert load_urdf(write(tmp_path, text), max_joints=2).nq == 2


def test_example_robot_data_urdf_is_counted_before_the_loader_builds_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def no_build(name: str) -> None:
        raise AssertionError(f"example-robot-data built {name!r}")

    monkeypatch.setattr(example_robot_data, "load", no_build)
    with pytest.raises(InvalidRobot) as caught:
        load_robot("ur5", max_joints=5)
    message = str(caught.value)
    assert "/ur_description/urdf/ur5_robot.urdf' has 6 movable joints" in message
    assert "more than max_joints = 5" in message


def test_robot_counts_joints_of_a_model_it_is_given(ur5: Robot) -> None:
    with pytest.raises(InvalidRobot, match="has 6 joints, more than max_joints = 5"):
        Robot(ur5.model, "ur5", "test", max_joints=5)
    assert Robot(ur5.model, "ur5", "test", max_joints=6).nq == 6


@pytest.mark.parametrize("max_joints", [0, -1, 2.5, True, "64", None])
def test_max_joints_must_be_a_positive_integer(tmp_path: Path, max_joints: object) -> None:
    path = write(tmp_path, arm_urdf())
    for load in (load_urdf, load_robot):
        with pytest.raises(InvalidArgument, match="max_joints must be a positive integer"):
            load(path, max_joints=max_joints)  # type: ignore[arg-type]


# -- Robot() and the inertial edits ------------------------------------------------------------
def test_robot_refuses_a_model_with_an_unphysical_body(two_link: Robot) -> None:
    model = two_link.model.copy()
    model.inertias[2] = pin.Inertia(-1.0, np.zeros(3), np.zeros((3, 3)))
    with pytest.raises(InvalidRobot, match=r"body of joint 'joint2' a mass of -1 kg"):
        Robot(model, "bad", "test")
    model.inertias[2] = pin.Inertia(1.0, np.zeros(3), np.diag([0.1, 0.1, 1.0]))
    with pytest.raises(InvalidRobot, match=r"joint 'joint2' a rotational inertia .* A \+ B >= C"):
        Robot(model, "bad", "test")


def test_mass_scale_that_overflows_is_refused(two_link: Robot) -> None:
    # 1e308 * 2 kg overflows to infinity; the refusal is the library's, not a RuntimeWarning.
    with pytest.raises(InvalidArgument, match=r"with_mass_scale .* joint 'joint1' a mass of inf"):
        two_link.with_mass_scale([1e308, 1.0])
    np.testing.assert_allclose(two_link.masses, [2.0, 3.0])


def test_mass_scale_that_overflows_the_inertia_is_refused(two_link: Robot) -> None:
    # 1 g with a radius of gyration of 100 m: physical; scaled by 1e308, the mass stays
    # finite (1e305 kg) but the rotational inertia overflows.
    model = two_link.model.copy()
    model.inertias[1] = pin.Inertia(1e-3, np.zeros(3), np.diag([10.0, 10.0, 10.0]))
    robot = Robot(model, "wide", "test")
    with pytest.raises(InvalidArgument, match=r"with_mass_scale .* joint 'joint1' a rotational"):
        robot.with_mass_scale([1e308, 1.0])


def test_payload_that_overflows_is_refused(two_link: Robot) -> None:
    with pytest.raises(InvalidArgument, match=r"with_payload .* joint 'joint2'"):
        two_link.with_payload(1.0, "tip", offset=(1e200, 0.0, 0.0))
    with pytest.raises(InvalidArgument, match="mass must be finite"):
        two_link.with_payload(np.inf, "tip")
    np.testing.assert_allclose(two_link.masses, [2.0, 3.0])


def test_edits_that_stay_physical_still_work(two_link: Robot, ur5: Robot) -> None:
    np.testing.assert_allclose(two_link.with_masses([0.0, 0.0]).masses, [0.0, 0.0])
    np.testing.assert_allclose(two_link.with_mass_scale([0.0, 1.0]).masses, [0.0, 3.0])
    np.testing.assert_allclose(two_link.with_payload(0.0, "tip").masses, [2.0, 3.0])
    np.testing.assert_allclose(ur5.with_payload(2.0, "tool0").masses[-1], ur5.masses[-1] + 2.0)


# -- the project's own arms load unchanged -----------------------------------------------------
def assert_same_model(robot: Robot, model: pin.Model) -> None:
    assert robot.model.njoints == model.njoints
    for i in range(model.njoints):
        np.testing.assert_array_equal(robot.model.inertias[i].matrix(), model.inertias[i].matrix())
        np.testing.assert_array_equal(
            robot.model.jointPlacements[i].homogeneous, model.jointPlacements[i].homogeneous
        )


def test_two_link_loads_unchanged(two_link: Robot) -> None:
    assert_same_model(two_link, pin.buildModelFromUrdf(str(builtin_urdf("two_link"))))
    np.testing.assert_allclose(two_link.masses, [2.0, 3.0])


@pytest.mark.parametrize("name", ["ur5", "panda", "double_pendulum"])
def test_example_robot_data_arms_load_unchanged(name: str) -> None:
    assert_same_model(load_robot(name), example_robot_data.load(name).model)


#: example-robot-data 5.0.0 catalogue robots that fbl_pin loaded before the physics checks
#: (all others have a floating base or continuous joints, or are SDF-only: cassie).
LOADED_BEFORE = frozenset(
    {
        "alex_nub_hands", "alex_psyonic_hands", "alex_sake_hands", "allegro_left_hand",
        "allegro_right_hand", "asr_twodof", "baxter", "double_pendulum",
        "double_pendulum_simple", "finger_edu", "panda", "panda_collision", "talos_arm",
        "ur10", "ur10_limited", "ur3", "ur3_gripper", "ur3_limited", "ur5", "ur5_gripper",
        "ur5_limited", "xarm7", "z1",
    }
)  # fmt: skip
#: Of those, the ones whose URDFs have genuinely unphysical inertias, with the first link
#: the loader names. The Allegro hands' fingertip links have principal moments (2.30e-6,
#: 3.49e-6, 7.27e-6) kg m², 11 % of their sum past A + B >= C; the Psyonic hands' base
#: links (2.66e-4, 1.01e-3, 1.40e-3) kg m², 4.6 % past, and the file itself says "the mass
#: and inertia here are NOT correct" above them.
GENUINELY_BAD = {
    "allegro_left_hand": "link_11.0",
    "allegro_right_hand": "link_3.0",
    "alex_psyonic_hands": "LeftPsyonicAbilityBaseLink",
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(LOADED_BEFORE))
def test_example_robot_data_catalogue_loads_as_before_except_genuinely_bad_inertias(
    name: str,
) -> None:
    from example_robot_data.robots_loader import ROBOTS

    assert name in ROBOTS
    if name not in GENUINELY_BAD:
        assert_same_model(load_robot(name), example_robot_data.load(name).model)
        return
    with pytest.raises(InvalidRobot) as caught:
        load_robot(name)
    message = str(caught.value)
    assert (
        f"link {GENUINELY_BAD[name]!r}: <inertia> must satisfy the triangle inequality" in message
    )
    assert ".urdf'" in message
