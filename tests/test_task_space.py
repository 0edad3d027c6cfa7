"""Task-space feedback linearization of a frame: redundant arms, orientation and pose.

The must-shows of issue 11 part 2 (numbers printed with ``-s``):

- Panda's hand goes once round a circle 10 cm across (radius 5 cm) in 2 s within 1e-4 m
  while the null-space posture task keeps the joints bounded: the excursion is printed and
  bounded, and the self-motion returns to the posture, where with damping only it drifts.
  The fingers are *locked* at 2 cm open (``pinocchio.buildReducedModel``; their mass is
  lumped into the hand), as a gripper's own actuators hold them. Modelled as free joints
  they do not move the hand, so the task leaves them unactuated: the dynamically
  consistent inverse lets the hand slide along them, 13 cm on a 10 cm-radius circle,
  beyond their 4 cm stroke (the dynamics have no joint stops).
- UR5 tracks a 6-D pose trajectory within 1e-4 m and 1e-4 rad.
- Kinova's tip (Jaco2, 6 joints of which 3 continuous) tracks a circle within 1e-4 m.
- All three in the Python loop and in the compiled engine.

Tolerances: the laws linearize exactly (model = plant), so what is left is the zero-order
hold at 1 ms. At ω_n = 20 rad/s the joint-space ZOH error on these arms is 1e-5 … 1.7e-4
rad for 0.3 rad moves (issue 11); the task motions here are of a few cm, and the measured
errors are a few 1e-6 m: 1e-4 is the issue's bound with that margin.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from fbl_pin import (
    Gains,
    InvalidArgument,
    Quintic,
    Robot,
    SingularDecoupling,
    load_robot,
    simulate,
)
from fbl_pin.controllers import make_controller
from fbl_pin.controllers.task_space import NumericTaskSpaceControl, TaskSpaceControl
from fbl_pin.rotations import check_rotation, exp3_sx, log3_sx
from fbl_pin.sim.compiled_loop import simulate_compiled
from fbl_pin.task_kinematics import FrameKinematics
from fbl_pin.task_trajectory import OrientationTrajectory, PoseTrajectory, RestToRestCircle
from fbl_pin.toolchain.build import compile_c
from fbl_pin.toolchain.c_source import generate_c

pytestmark = pytest.mark.kernel

#: Panda's "ready" posture [rad] with the fingers 2 cm open [m].
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
#: The same for the arm with locked fingers (7 joints).
ARM_READY = PANDA_READY[:7]
#: A UR5 posture away from its singularities [rad].
UR5_START = np.array([0.3, -1.2, 1.5, -1.9, -1.4, 0.2])
#: A posture of example-robot-data's kinova (Jaco2 j2s6s200: 6 joints, joints 1, 4 and 6
#: continuous, so nq = 9, nv = 6), one angle per joint [rad], inside the limits of
#: joints 2, 3, 5; the tip's position Jacobian has singular values 0.51, 0.37, 0.17 there.
KINOVA_HOME = np.array([0.0, 2.9, 1.3, -2.07, 1.4, 0.0])
GAINS_20 = 20.0  # ω_n [rad/s] of the task loop, as the joint-space catalogue check
ENGINES = ["python", "compiled"]


def _run(engine: str, plant, controller, reference, q0, duration=None):
    run = simulate if engine == "python" else simulate_compiled
    return run(plant, controller, reference, duration or reference.duration, dt=1e-3, q0=q0)


def _position_error(results) -> float:
    """Largest distance between the frame and its reference [m]."""
    return float(np.linalg.norm(results.y[:, :3] - results.y_desired[:, :3], axis=1).max())


@pytest.fixture(scope="module")
def panda_arm(panda):
    """Panda with its fingers locked 2 cm open: a 7-joint arm, redundant for a position."""
    model = panda.model
    fingers = [model.getJointId(f"panda_finger_joint{k}") for k in (1, 2)]
    reduced = pin.buildReducedModel(model, fingers, PANDA_READY)
    return Robot(reduced, "panda_locked_fingers", "panda, fingers locked at 2 cm")


@pytest.fixture(scope="module")
def panda_circle(panda_arm):
    hand = panda_arm.frame_position(ARM_READY, "panda_hand")
    radius = 0.05  # a circle 10 cm across, in the horizontal plane, starting at the hand
    return RestToRestCircle(hand - [radius, 0.0, 0.0], radius, 2.0)


@pytest.fixture(scope="module")
def panda_law(panda_arm):
    return TaskSpaceControl(
        panda_arm,
        Gains.from_natural_frequency(3, GAINS_20),
        frame="panda_hand",
        output="position",
        posture=ARM_READY,
    )


def test_frame_kinematics_match_pinocchio(panda):
    """J (LOCAL_WORLD_ALIGNED) and J̇ v (classical acceleration at a = 0) from the kernel's
    frame placements equal Pinocchio's numeric ones to rounding (1e-12)."""
    model, data = panda.model, panda.model.createData()
    q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nv)
    kinematics = FrameKinematics.of(panda, "panda_hand", q, v)
    function = ca.Function(
        "k",
        [q, v],
        [
            kinematics.rotation,
            kinematics.position,
            kinematics.jacobian,
            kinematics.velocity_product,
        ],
    )
    fid = model.getFrameId("panda_hand")
    rng = np.random.default_rng(3)
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for _ in range(5):
        qn, vn = pin.randomConfiguration(model), rng.uniform(-2.0, 2.0, model.nv)
        rotation, position, jacobian, product = (np.asarray(x) for x in function(qn, vn))
        pin.forwardKinematics(model, data, qn, vn, np.zeros(model.nv))
        placement = pin.updateFramePlacement(model, data, fid)
        np.testing.assert_allclose(rotation, placement.rotation, atol=1e-12)
        np.testing.assert_allclose(position.ravel(), placement.translation, atol=1e-12)
        expected = pin.computeFrameJacobian(model, data, qn, fid, frame)
        np.testing.assert_allclose(jacobian, expected, atol=1e-12)
        pin.forwardKinematics(model, data, qn, vn, np.zeros(model.nv))
        acceleration = pin.getFrameClassicalAcceleration(model, data, fid, frame)
        np.testing.assert_allclose(product.ravel(), acceleration.vector, atol=1e-11)


def test_symbolic_exp_and_log_are_pinocchios():
    r = ca.SX.sym("r", 3)
    exp3, log3 = ca.Function("e", [r], [exp3_sx(r)]), ca.Function("l", [r], [log3_sx(exp3_sx(r))])
    rng = np.random.default_rng(5)
    for vector in [*rng.uniform(-1.5, 1.5, (5, 3)), np.zeros(3), np.array([1e-6, 0.0, -2e-6])]:
        np.testing.assert_allclose(np.asarray(exp3(vector)), pin.exp3(vector), atol=1e-15)
        np.testing.assert_allclose(np.asarray(log3(vector)).ravel(), vector, atol=1e-14)


def test_symbolic_log_is_pinocchios_from_zero_to_a_half_turn(tmp_path):
    # log3 of exp3(θ a) on random unit axes, from the series branch (θ = 1e-8) to a
    # hair short of π, where |vee(R)| = sin θ vanishes and the axis comes from R + Rᵀ.
    # R itself is rounded to 1e-16; the log's derivative near π is about 1/sin θ only
    # across the axis through the skew part, which this form avoids: both logs agree to
    # a few 1e-16 per entry (measured 2e-15 at worst over 200 axes): 1e-14.
    # The same expression as generated C (strict flags), loaded back: rounding only.
    rotation = ca.SX.sym("R", 3, 3)
    log3 = ca.Function("log3_test", [rotation], [log3_sx(rotation)], ["R"], ["r"])
    source, _ = generate_c(log3).write(tmp_path)
    library = compile_c([source], tmp_path / "log3_test.so", flags=("-O1",))
    compiled = ca.external("log3_test", str(library))
    rng = np.random.default_rng(11)
    for angle in (1e-8, 1e-3, 1.0, np.pi - 1e-3, np.pi - 1e-4, np.pi - 1e-6):
        for axis in rng.normal(size=(20, 3)):
            rotation_matrix = pin.exp3(angle * axis / np.linalg.norm(axis))
            expected = pin.log3(rotation_matrix)
            for form in (log3, compiled):
                np.testing.assert_allclose(
                    np.asarray(form(rotation_matrix)).ravel(), expected, atol=1e-14
                )


@pytest.mark.parametrize("output", ["position", "orientation", "pose"])
def test_numeric_and_casadi_laws_give_the_same_torque(panda, output):
    """The two forms of the law (numeric Pinocchio, generated C) agree to 1e-9 relative."""
    m = 6 if output == "pose" else 3
    options = {"frame": "panda_hand", "output": output, "posture": PANDA_READY}
    numeric = NumericTaskSpaceControl(panda, **options)
    compiled = TaskSpaceControl(panda, **options)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = PANDA_READY + rng.uniform(-0.2, 0.2, 9)
        v = rng.uniform(-1.0, 1.0, 9)
        y, dy, ddy = (rng.uniform(-0.3, 0.3, m) + numeric.output(q) * (k == 0) for k in range(3))
        expected = numeric.compute(q, v, y, dy, ddy)
        got = compiled.compute(q, v, y, dy, ddy)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
        np.testing.assert_allclose(compiled.output(q), numeric.output(q), atol=1e-12)


def test_the_posture_task_does_not_disturb_the_task(panda):
    """J M⁻¹ (τ(a₀) − τ(a₀ = 0)) = 0: the posture acts in the dynamically consistent null
    space only (to rounding of the 3 x 3 solve, 1e-9 of the torque's scale)."""
    rng = np.random.default_rng(11)
    q, v = PANDA_READY + rng.uniform(-0.3, 0.3, 9), rng.uniform(-1.0, 1.0, 9)
    far = PANDA_READY + 0.5
    with_posture = NumericTaskSpaceControl(panda, frame="panda_hand", posture=far)
    without = NumericTaskSpaceControl(
        panda, frame="panda_hand", posture_gains=Gains.from_values(9, np.zeros(9), np.zeros(9))
    )
    reference = (with_posture.output(q), np.zeros(3), np.zeros(3))
    difference = with_posture.compute(q, v, *reference) - without.compute(q, v, *reference)
    assert np.abs(difference).max() > 1.0  # the posture task does push [N m]
    model, data = panda.model, panda.model.createData()
    jacobian = pin.computeFrameJacobian(
        model, data, q, model.getFrameId("panda_hand"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )[:3]
    task_acceleration = jacobian @ pin.computeMinverse(model, data, q) @ difference
    assert np.abs(task_acceleration).max() < 1e-9 * np.abs(difference).max()


@pytest.mark.parametrize("engine", ENGINES)
def test_panda_hand_follows_a_circle_with_a_bounded_posture(
    panda_arm, panda_circle, panda_law, engine
):
    # 2 s round the circle, then 1 s at rest on the start point.
    results = _run(engine, panda_arm, panda_law, panda_circle, ARM_READY, duration=3.0)
    error = _position_error(results)
    excursion = np.abs(results.q - ARM_READY).max(axis=0)
    final = np.abs(results.q[-1] - ARM_READY).max()
    print(
        f"\nPanda circle ({engine}): max error {error:.2e} m; joint excursion [rad] "
        f"{np.array2string(excursion, precision=3)}; final |q - q_post| {final:.1e} rad"
    )
    assert error <= 1e-4
    # Bounded: every joint stays inside its limits, within 0.8 rad of the ready posture
    # (the wrist swings most: the hand's orientation is free, and the dynamically
    # consistent inverse moves the light distal joints), and the self-motion settles back
    # on the posture once the hand stops: the posture loop (ω_n = 5 rad/s, critically
    # damped) leaves (1 + 5 t) e^(-5 t) = 4 % of a deviation after t = 1 s of rest; the
    # 2e-2 rad left at the end of the circle (measured) becomes ~1e-3, asserted <= 2e-3.
    assert excursion.max() <= 0.8
    lower, upper = panda_arm.model.lowerPositionLimit, panda_arm.model.upperPositionLimit
    assert np.all(results.q >= lower) and np.all(results.q <= upper)
    assert final <= 2e-3


def test_without_the_posture_task_the_joints_drift(panda_arm, panda_circle, panda_law):
    """The posture task matters: with its stiffness off (damping only) the self-motion
    leaves the joints away from the ready posture after the circle; with it they return."""
    damped_only = TaskSpaceControl(
        panda_arm,
        Gains.from_natural_frequency(3, GAINS_20),
        frame="panda_hand",
        posture_gains=Gains.from_values(7, np.zeros(7), np.full(7, 10.0)),
    )
    free = simulate(panda_arm, damped_only, panda_circle, 2.0, q0=ARM_READY)
    held = simulate(panda_arm, panda_law, panda_circle, 2.0, q0=ARM_READY)
    drift_free = np.abs(free.q[-1] - ARM_READY).max()
    drift_held = np.abs(held.q[-1] - ARM_READY).max()
    print(f"\nfinal joint drift: damping only {drift_free:.3e} rad, posture {drift_held:.3e} rad")
    assert _position_error(free) <= 1e-4  # the task is tracked either way
    assert drift_held < 0.2 * drift_free


@pytest.fixture(scope="module")
def ur5_pose(ur5):
    model, data = ur5.model, ur5.model.createData()
    pin.framesForwardKinematics(model, data, UR5_START)
    start = data.oMf[model.getFrameId("tool0")]
    position = Quintic(start.translation, start.translation + np.array([0.05, -0.04, 0.06]), 2.0)
    goal = pin.exp3(np.array([0.15, -0.1, 0.2])) @ start.rotation
    return PoseTrajectory(position, OrientationTrajectory(start.rotation, goal, 2.0))


@pytest.mark.parametrize("engine", ENGINES)
def test_ur5_tracks_a_pose_trajectory(ur5, ur5_pose, engine):
    controller = make_controller(
        "fl-task", ur5, Gains.from_natural_frequency(6, GAINS_20), frame="tool0", output="pose"
    )
    results = _run(engine, ur5, controller, ur5_pose, UR5_START)
    position_error = _position_error(results)
    # The orientation error is the angle of R_d Rᵀ, from the joints (not from the encoding).
    model, data = ur5.model, ur5.model.createData()
    fid = model.getFrameId("tool0")
    angles = []
    for q, r_d in zip(results.q, results.y_desired[:, 3:], strict=True):
        pin.framesForwardKinematics(model, data, q)
        angles.append(np.linalg.norm(pin.log3(pin.exp3(r_d) @ data.oMf[fid].rotation.T)))
    orientation_error = max(angles)
    print(f"\nUR5 pose ({engine}): {position_error:.2e} m, {orientation_error:.2e} rad")
    assert position_error <= 1e-4
    assert orientation_error <= 1e-4


@pytest.mark.parametrize("engine", ENGINES)
def test_kinova_tip_tracks_a_circle(engine):
    """Kinova has continuous joints (nq = 9, nv = 6): this passes once they load (issue 11
    part 1, branch 'arms'); q0 and the posture are given per joint as angles (size nv).
    The tip (the model's last frame, a finger tip) goes round a 10 cm circle in 2 s."""
    kinova = load_robot("kinova")
    frame = kinova.frame_names()[-1]
    controller = make_controller(
        "fl-task",
        kinova,
        Gains.from_natural_frequency(3, GAINS_20),
        frame=frame,
        output="position",
        posture=KINOVA_HOME,
    )
    start = controller.output(KINOVA_HOME)
    circle = RestToRestCircle(start - [0.0, 0.05, 0.0], 0.05, 2.0, start_angle=np.pi / 2)
    results = _run(engine, kinova, controller, circle, KINOVA_HOME)
    error = _position_error(results)
    print(f"\nKinova circle ({engine}): {error:.2e} m")
    assert error <= 1e-4


def test_near_a_singularity_the_default_refuses_and_dls_is_bounded(ur5):
    """UR5 stretched out (shoulder and elbow aligned, q = 0) is a singularity of the pose.

    The exact law raises SingularDecoupling; damped least squares with λ² = 1e-3 gives a
    finite torque there, bounded by |Jᵀ| |w| / λ² (here a few hundred N m at most)."""
    q, v = np.zeros(6), np.zeros(6)
    exact = NumericTaskSpaceControl(ur5, frame="tool0", output="pose")
    y = exact.output(q) + np.array([0.01, 0, 0, 0, 0, 0])
    with pytest.raises(SingularDecoupling):
        exact.compute(q, v, y, np.zeros(6), np.zeros(6))
    with pytest.raises(SingularDecoupling):
        TaskSpaceControl(ur5, frame="tool0", output="pose").compute(
            q, v, y, np.zeros(6), np.zeros(6)
        )
    for damped in (
        NumericTaskSpaceControl(ur5, frame="tool0", output="pose", damping=1e-3),
        TaskSpaceControl(ur5, frame="tool0", output="pose", damping=1e-3),
    ):
        tau = damped.compute(q, v, y, np.zeros(6), np.zeros(6))
        assert np.all(np.isfinite(tau)) and np.abs(tau).max() < 1e3


def test_bad_input_is_refused_with_the_librarys_errors(panda):
    with pytest.raises(InvalidArgument, match="posture"):
        make_controller("fl-task", panda, output="position", posture=np.zeros(5))
    with pytest.raises(InvalidArgument, match="output must be one of"):
        make_controller("fl-task", panda, output="velocity")
    with pytest.raises(InvalidArgument, match="applies to 'fl-task'"):
        make_controller("ctc", panda, posture=PANDA_READY)
    with pytest.raises(InvalidArgument, match="unknown frame"):
        make_controller("fl-task", panda, frame="nose", output="pose")
    shear = np.eye(3)
    shear[0, 1] = 0.1
    with pytest.raises(InvalidArgument, match="not a rotation matrix"):
        OrientationTrajectory(shear, np.eye(3), 1.0)
    with pytest.raises(InvalidArgument, match="reflection"):
        check_rotation("goal", np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidArgument, match="3 x 3"):
        OrientationTrajectory(np.eye(3), np.eye(2), 1.0)
    two_link = load_robot("two_link")
    with pytest.raises(InvalidArgument, match="only 2 joints"):
        make_controller("fl-task", two_link, output="pose")


def test_the_command_line_runs_a_pose_task(capsys, tmp_path):
    """``fbl-pin simulate --controller fl-task --output pose --posture ...`` on UR5: a quintic
    of the pose from its start to +3 cm in x and +0.1 rad about world z; the metrics
    file has one row per pose component, each within the 1e-4 bound."""
    import json

    from fbl_pin.cli import main

    model, data = load_robot("ur5").model, None
    data = model.createData()
    pin.framesForwardKinematics(model, data, UR5_START)
    start = data.oMf[model.getFrameId("tool0")]
    goal = np.concatenate(
        [
            start.translation + np.array([0.03, 0.0, 0.0]),
            pin.log3(pin.exp3(np.array([0.0, 0.0, 0.1])) @ start.rotation),
        ]
    )
    argv = [
        "simulate",
        "--robot=ur5",
        "--controller=fl-task",
        "--frame=tool0",
        "--output=pose",
        "--posture=" + ",".join(map(str, UR5_START)),
        "--q0=" + ",".join(map(str, UR5_START)),
        "--goal=" + ",".join(map(str, goal)),
        "--natural-frequency=20",
        "--duration=1",
        f"--out={tmp_path}",
    ]
    assert main(argv) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    errors = metrics["max_abs_error"]
    assert len(errors) == 6 and max(errors) <= 1e-4
    assert "tool0 rz [rad]" in capsys.readouterr().out
    # A posture option with a joint-space law is refused, naming both options.
    assert main(["simulate", "--controller=ctc", "--posture=0,0"]) == 2
    assert "--posture cannot be combined with --controller ctc" in capsys.readouterr().err


def test_the_registry_picks_the_task_space_form(panda, two_link):
    """fl-task: square FL on arms of <= 3 joints (as before), the operational-space law on
    more joints; --no-compiled gives its numeric-Pinocchio form, with the same CasADi law."""
    from fbl_pin.controllers import FeedbackLinearization

    assert isinstance(make_controller("fl-task", two_link), FeedbackLinearization)
    default = make_controller("fl-task", panda)
    assert isinstance(default, TaskSpaceControl) and default.output_dimension == 3
    assert default.frame == panda.frame_names()[-1] and default.compiled
    numeric = make_controller("fl-task", panda, compiled=False, output="pose")
    assert isinstance(numeric, NumericTaskSpaceControl) and numeric.output_dimension == 6
    assert numeric.symbolic().output_labels[3:] == tuple(
        f"{panda.frame_names()[-1]} r{axis} [rad]" for axis in "xyz"
    )
