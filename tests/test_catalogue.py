"""Every fixed-base arm of example-robot-data: it loads, CTC and FL track it, its C compiles.

The 24 arms of issue 11, continuous joints (kinova, bravo7, double_pendulum_continuous) and
the desk-mounted SO-100/101 included. On each, computed torque (numeric Pinocchio) and
feedback linearization (Lie derivatives of the symbolic kernel, CasADi's virtual machine)
track a 1-s quintic of +0.3 per joint (rad; m for the prismatic fingers of panda and
baxter, whose joint limits the simulation does not model) from the neutral configuration,
with ω_n = 20 rad/s (K_p = 400, K_v = 40): continuously evaluated, sampled at 1 ms under
the plain zero-order hold, and sampled at 1 ms with the mid-sample option
(``make_controller(..., sampling="mid-sample")``, controllers/mid_sample.py). ``-s`` prints
each arm's max error with and without the option.

Then the continuous-joint wrap on kinova, the floating-base refusal, and ``fbl-pin robots``.

Budget: the robots are loaded without their meshes (``geometry=False``: the same model,
see tests/test_robot.py; example-robot-data's loaders spend up to ~20 s per arm on
meshes), and the 24 generated C files are compiled into two shared libraries at once, on
two threads, at -O1 (the strict flags -Werror -pedantic are always on).
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import fbl_pin as fp
from fbl_pin.catalogue import robot_catalogue
from fbl_pin.cli import main
from fbl_pin.codegen import generate_law
from fbl_pin.controllers import FeedbackLinearization
from fbl_pin.controllers.slotine_li import identifiability
from fbl_pin.symbolic import dynamic_parameters, symbolic_dynamics
from fbl_pin.toolchain.build import compile_c
from references import WrappedReference

#: The fixed-base arms of example-robot-data (issue 11).
CATALOGUE = (
    "asr_twodof", "baxter", "bravo7_gripper", "bravo7_no_ee", "finger_edu", "kinova",
    "panda", "panda_collision", "double_pendulum", "double_pendulum_continuous",
    "double_pendulum_simple", "so100", "so101", "talos_arm", "ur3", "ur3_gripper",
    "ur3_limited", "ur5", "ur5_gripper", "ur5_limited", "ur10", "ur10_limited", "xarm7", "z1",
)  # fmt: skip
CONTINUOUS = ("bravo7_gripper", "bravo7_no_ee", "kinova", "double_pendulum_continuous")
STEP, DURATION, OMEGA = 0.3, 1.0, 20.0
#: Exact model, torque re-evaluated at every RK4 stage: what is left is RK4's error on a
#: smooth closed loop (measured 1e-11 on kinova), far below the issue's 1e-6.
CONTINUOUS_BOUND = 1e-6
#: Sampled at 1 ms, zero-order hold: the held torque's error, of order (dt/2)·|q⃛|·… and
#: measured 1e-5 … 1.7e-4 rad on the arms that loaded before; the issue's bar.
SAMPLED_BOUND = 3e-4


#: The SO-100 is the one arm over the bar at 1 ms under the plain hold: 4.1e-4 rad on its
#: wrist roll (joint 6 carries 20 g, so a held torque's error accelerates it most). It is
#: the zero-order hold's error: it halves when the sample time halves (measured 4.09e-4,
#: 2.05e-4, 1.03e-4 at 1, 0.5, 0.25 ms), so its plain hold is checked at 0.5 ms, and its
#: first order in dt is checked.
ZOH_AT_HALF_MS = ("so100",)
#: With the mid-sample option (fbl_pin.MidSamplePrediction) the held torque is the law at
#: the state and reference predicted for the middle of the sample, which cancels the hold's
#: first-order term: every arm is within the bar at 1 ms (measured 4.1e-7 … 1.1e-5 rad, SO-100
#: the largest). What is left is second order in dt: SO-100's error falls by 4 when dt
#: halves (measured 1.111e-5, 2.777e-6, 6.94e-7 rad at 1, 0.5, 0.25 ms: ratio 4.00).
MID_SAMPLE = "mid-sample"


@pytest.fixture(scope="module")
def arms() -> dict[str, fp.Robot]:
    return {name: fp.load_robot(name, geometry=False) for name in CATALOGUE}


def track(robot: fp.Robot, controller: fp.Controller, evaluation: str, dt: float = 1e-3) -> float:
    trajectory = fp.Quintic(np.zeros(robot.nq), np.full(robot.nq, STEP), DURATION)
    results = fp.simulate(robot, controller, trajectory, evaluation=evaluation, dt=dt)  # type: ignore[arg-type]
    return float(np.max(results.metrics.max_abs_error))


@pytest.mark.parametrize("name", CATALOGUE)
def test_ctc_and_fl_track_every_arm(arms, name):
    robot = arms[name]
    assert robot.nq == robot.nv >= 2
    assert robot.has_continuous_joints == (name in CONTINUOUS)
    # bravo7_gripper's fingers are massless: M would be singular, so they are locked
    assert robot.locked_joints == (
        ("bravo_finger1_joint", "bravo_finger2_joint") if name == "bravo7_gripper" else ()
    )
    gains = fp.Gains.from_natural_frequency(robot.nq, OMEGA)
    for law, controller in (
        ("ctc", fp.ComputedTorque(robot, gains)),
        ("fl", FeedbackLinearization(robot, gains, compiled=False)),
    ):
        assert track(robot, controller, "continuous") <= CONTINUOUS_BOUND, law
        # The same law, evaluated at the predicted mid-sample state and reference (the
        # registry's option; its prediction uses the controller's model, here exact).
        mid = fp.make_controller(law, robot, gains, compiled=False, sampling=MID_SAMPLE)
        assert isinstance(mid, fp.MidSamplePrediction) and mid.sample_time == 1e-3
        plain_1ms, mid_1ms = track(robot, controller, "sampled"), track(robot, mid, "sampled")
        # printed with -s: the per-arm table of the report
        print(f"\n{name:<28} {law:<3} 1 ms: ZOH {plain_1ms:.3e}  mid-sample {mid_1ms:.3e} rad")
        assert mid_1ms <= SAMPLED_BOUND, law  # the bar, on every arm
        if name not in ZOH_AT_HALF_MS:
            assert plain_1ms <= SAMPLED_BOUND, law
            continue
        at_half_ms = track(robot, controller, "sampled", 5e-4)
        assert at_half_ms <= SAMPLED_BOUND, law
        # the plain hold's error is first order in dt (2.00 measured; 2 % for the O(dt²)
        # remainder), the mid-sample one second order (4.00 measured; 5 % for O(dt³))
        assert plain_1ms / at_half_ms == pytest.approx(2.0, rel=0.02), law
        mid_half = fp.make_controller(
            law, robot, gains, compiled=False, sampling=MID_SAMPLE, dt=5e-4
        )
        mid_half_ms = track(robot, mid_half, "sampled", 5e-4)
        assert mid_1ms / mid_half_ms == pytest.approx(4.0, rel=0.05), law
        print(f"{name:<28} {law:<3} 0.5 ms: ZOH {at_half_ms:.3e}  mid-sample {mid_half_ms:.3e} rad")


def random_columns(function: ca.Function, params: np.ndarray, count: int, seed: int) -> list:
    """Random values per input port, one column per state (for Function.map)."""
    rng = np.random.default_rng(seed)
    ranges = {"q": 4.0, "v": 2.0, "y_d": 4.0, "dy_d": 2.0, "ddy_d": 5.0}
    columns = []
    for i, port in enumerate(function.name_in()):
        n = function.nnz_in(i)
        if port in ranges:
            columns.append(rng.uniform(-ranges[port], ranges[port], (n, count)))
        elif port == "kp":
            columns.append(rng.uniform(1.0, 400.0, (n, count)))
        elif port == "kv":
            columns.append(rng.uniform(1.0, 40.0, (n, count)))
        else:  # params: each body's inertia scaled by 0.5 .. 1.5
            columns.append(
                params[:, None] * np.repeat(rng.uniform(0.5, 1.5, (n // 10, count)), 10, 0)
            )
    return columns


def test_generated_fl_of_every_arm_compiles_strictly_and_matches_python(arms, tmp_path: Path):
    generated = {name: generate_law(arms[name], "fl", name=f"{name}_fl") for name in CATALOGUE}
    # the continuous arms also with q as Pinocchio's configuration (nq entries)
    by_configuration = {
        name: generate_law(arms[name], "fl", name=f"{name}_fl_pin", configuration="pinocchio")
        for name in CONTINUOUS
    }
    sources = [generated[name].code.write(tmp_path)[0] for name in CATALOGUE]
    sources += [by_configuration[name].code.write(tmp_path)[0] for name in CONTINUOUS]
    halves = [sources[0::2], sources[1::2]]
    libraries = [tmp_path / "catalogue_a.so", tmp_path / "catalogue_b.so"]
    # compile_c always adds -std=c99 -Wall -Wextra -Werror -pedantic: a warning fails it
    with ThreadPoolExecutor(2) as pool:
        jobs = [
            pool.submit(compile_c, half, library, flags=("-O1",))
            for half, library in zip(halves, libraries, strict=True)
        ]
        for job in jobs:
            job.result()
    for index, name in enumerate(CATALOGUE):
        law = generated[name].function
        compiled = ca.external(f"{name}_fl", str(libraries[index % 2]))
        columns = random_columns(law, dynamic_parameters(arms[name].model), 200, seed=index)
        expected = np.array(law.map(200)(*columns))
        got = np.array(compiled.map(200)(*columns))
        # The same expression compiled without -ffast-math or FMA contraction: the same
        # operations in the same order, so equal to rounding; 1e-12 is the bar.
        assert np.max(np.abs(got - expected)) <= 1e-12, name
        if name in CONTINUOUS:
            # The same law taking Pinocchio's q: it reads each (cos θ, sin θ) as
            # atan2(sin θ, cos θ), θ to rounding up to whole turns, which cos, sin and the
            # wrapped error do not see; so the same bar.
            index = len(CATALOGUE) + CONTINUOUS.index(name)
            by_q = ca.external(f"{name}_fl_pin", str(libraries[index % 2]))
            robot = arms[name]
            configurations = np.column_stack([robot.configuration(q) for q in columns[0].T])
            got = np.array(by_q.map(200)(configurations, *columns[1:]))
            assert robot.configuration_size == by_q.nnz_in(0) > robot.nv, name
            assert np.max(np.abs(got - expected)) <= 1e-12, name
    header = generated["kinova"].code.header
    assert "nv = 6 entries, one per joint" in header and "configuration has nq = 9" in header
    assert (
        "Continuous joints ('j2s6s200_joint_1', 'j2s6s200_joint_4', 'j2s6s200_joint_6')" in header
    )


def test_symbolic_dynamics_of_a_continuous_arm_equal_pinocchio(arms):
    # The kernel's Functions take Pinocchio's configuration (nq = 9 on kinova); the ones
    # fbl_pin uses take the 6 angles, through (cos, sin). Against numeric Pinocchio at the
    # same configuration: same algorithm, different operation order (measured 1e-14).
    robot = arms["kinova"]
    dynamics = symbolic_dynamics(robot.model)
    assert (dynamics.nq, dynamics.nv, dynamics.rnea.size1_in(0)) == (9, 6, 6)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, v, a = rng.uniform(-6.0, 6.0, (3, 6))
        tau = np.array(dynamics.rnea(q, v, a, dynamics.params)).ravel()
        expected = robot.inverse_dynamics(q, v, a)
        assert np.max(np.abs(tau - expected)) <= 1e-11 * max(1.0, np.max(np.abs(expected)))


# -- the continuous-joint wrap on kinova --------------------------------------------------------
def test_a_reference_crossing_pi_gives_no_jump_in_error_or_torque(arms):
    robot = arms["kinova"]
    start = np.array([3.0, 0.5, 0.5, -3.0, 0.5, 3.0])
    goal = start + np.array([0.3, 0.3, 0.3, -0.3, 0.3, 0.3])  # joints 1, 4, 6 cross ±π
    smooth = fp.Quintic(start, goal, DURATION)
    wrapped = WrappedReference(robot, smooth)
    gains = fp.Gains.from_natural_frequency(6, OMEGA)
    time = np.arange(1001) * 1e-3
    raw = wrapped.sample(time).position
    jumps = np.abs(np.diff(raw, axis=0))
    assert np.all(jumps.max(axis=0)[[0, 3, 5]] > 6.0)  # the given reference jumps by 2π

    for controller in (
        fp.ComputedTorque(robot, gains),
        FeedbackLinearization(robot, gains, compiled=False),
    ):
        run = fp.simulate(robot, controller, wrapped, q0=start)
        reference = fp.simulate(robot, controller, smooth, q0=start)
        # the error the controller acts on: pinocchio.difference, no 2π anywhere
        error = robot.joint_error(raw, run.q)
        assert np.max(np.abs(np.diff(error, axis=0))) <= 1e-2, controller.name
        # and the results' error (references stored on the state's turn)
        np.testing.assert_allclose(run.error, error, atol=1e-12)
        # the wrapped reference drives the arm as the unwrapped one does, to rounding
        np.testing.assert_allclose(run.q, reference.q, atol=1e-9)
        # torque: the largest step across a wrap sample is no larger than away from it
        # (a naive y_d − q would add K_p · 2π = 2513 rad/s² of commanded acceleration)
        steps = np.abs(np.diff(run.tau, axis=0)).max(axis=1)
        across = np.zeros(steps.size, dtype=bool)
        for joint in (0, 3, 5):
            k = int(np.argmax(jumps[:, joint]))
            across[max(k - 2, 0) : k + 3] = True
        assert steps[across].max() <= 1.5 * steps[~across].max(), controller.name


def test_every_joint_law_sees_a_whole_turn_as_no_error(arms):
    # One sample, 0.01 rad short of π on joint 1, the reference 0.01 rad past it and
    # given as −π + 0.01: the torque is that of the unwrapped reference (to rounding).
    robot = arms["kinova"]
    gains = fp.Gains.from_natural_frequency(6, OMEGA)
    q = np.array([np.pi - 0.01, 0.5, 0.5, -np.pi + 0.01, 0.5, np.pi - 0.01])
    v, dy_d, ddy_d = np.full(6, 0.1), np.full(6, 0.2), np.full(6, 0.3)
    y_d = q + np.array([0.02, 0.01, 0.01, -0.02, 0.01, 0.02])
    given = robot.wrapped(y_d)
    assert np.abs(given - y_d).max() > 6.0  # three joints given a whole turn away
    laws = [
        fp.PD(robot, gains, gravity_compensation=True),
        fp.ComputedTorque(robot, gains),
        FeedbackLinearization(robot, gains, compiled=False),
    ]
    laws += [law.symbolic() for law in laws[:2]]  # the CasADi forms of PD and CTC
    for law in laws:
        expected = law.compute(q, v, y_d, dy_d, ddy_d)
        # the wrapped error differs from y_d − q by rounding of atan2(sin, cos): 1e-15 rad
        # times K_p = 400 and M (below 2 kg m²)
        np.testing.assert_allclose(law.compute(q, v, given, dy_d, ddy_d), expected, atol=1e-10)
    # The stateful joint law that takes continuous joints (adaptive and robust refuse
    # them: their regressor is in joint angles), numeric and CasADi: two samples from
    # fresh weights, so the second torque also goes through the learned features.
    for make in (
        lambda: fp.NeuralAdaptiveController(robot, gains, dt=1e-3),
        lambda: fp.NeuralAdaptiveController(robot, gains, dt=1e-3).symbolic(),
    ):
        turned, unturned = make(), make()
        for _ in range(2):
            expected = unturned.compute(q, v, y_d, dy_d, ddy_d)
            np.testing.assert_allclose(
                turned.compute(q, v, given, dy_d, ddy_d), expected, atol=1e-10
            )
    for law_name in ("adaptive", "robust"):
        with pytest.raises(fp.InvalidRobot, match="continuous"):
            fp.make_controller(law_name, robot, dt=1e-3)
    with pytest.raises(fp.InvalidRobot, match="continuous"):
        identifiability(robot)


def test_mujoco_plant_follows_a_continuous_joint_through_pi(arms):
    # MuJoCo's hinge qpos is the angle itself; the same CTC through ±π on both engines.
    robot = fp.load_robot("kinova")  # MuJoCo compiles the URDF
    start = np.array([3.0, 0.5, 0.5, -3.0, 0.5, 3.0])
    smooth = fp.Quintic(start, start + 0.3, DURATION)
    controller = fp.ComputedTorque(robot, fp.Gains.from_natural_frequency(6, OMEGA))
    plant = fp.MuJoCoPlant(
        robot, damping=np.zeros(6), frictionloss=np.zeros(6), armature=np.zeros(6)
    )
    mujoco = fp.simulate(plant, controller, WrappedReference(robot, smooth), q0=start)
    pinocchio = fp.simulate(robot, controller, WrappedReference(robot, smooth), q0=start)
    # the same physics (RK4 on both, dt = 1 ms): the runs agree far inside the error itself
    assert np.max(np.abs(mujoco.q - pinocchio.q)) <= 1e-6
    assert np.max(np.abs(mujoco.error)) <= SAMPLED_BOUND


# -- bad input and the catalogue listing --------------------------------------------------------
def test_floating_base_robot_is_refused_saying_so():
    for name in ("talos", "solo12"):
        with pytest.raises(fp.InvalidRobot, match="has a floating base"):
            fp.load_robot(name, geometry=False)
    # a UR5 given a free-flyer root: the robot and the symbolic dynamics refuse it
    urdf = fp.load_robot("ur5", geometry=False).urdf
    floating = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    with pytest.raises(fp.InvalidRobot, match=r"floating base .*its root joint is a free-flyer"):
        fp.Robot(floating, "ur5_flying", "test")
    with pytest.raises(fp.InvalidRobot, match=r"JointModelFreeFlyer .*floating base"):
        symbolic_dynamics(floating)


def test_fbl_pin_robots_lists_the_catalogue(capsys):
    assert main(["robots", "--json"]) == 0
    entries = {e["name"]: e for e in map(json.loads, capsys.readouterr().out.splitlines())}
    assert entries["two_link"]["origin"] == "built-in" and entries["two_link"]["supported"]
    for name in CATALOGUE:
        assert entries[name]["supported"], (name, entries[name]["reason"])
    kinova = entries["kinova"]
    # nq counts joint angles as Robot.nq does; Pinocchio's configuration has (cos, sin)
    # for each of the 3 continuous joints
    assert (kinova["nq"], kinova["configuration_size"]) == (6, 9)
    assert kinova["nq"] == fp.load_robot("kinova", geometry=False).nq
    assert kinova["joint_types"] == {"continuous": 3, "revolute": 3}
    talos = entries["talos"]
    assert not talos["supported"] and "floating base" in talos["reason"]
    assert "free-flyer" in talos["joint_types"]
    assert not entries["allegro_left_hand"]["supported"]  # its fingertips' inertias
    assert "triangle inequality" in entries["allegro_left_hand"]["reason"]
    assert not entries["cassie"]["supported"] and "URDF" in entries["cassie"]["reason"]
    # the table: one line per robot and the count
    assert main(["robots", "--origin", "example-robot-data", "--supported"]) == 0
    lines = capsys.readouterr().out.splitlines()
    supported = [entry for entry in robot_catalogue("example-robot-data") if entry.supported]
    assert lines[-1] == f"{len(supported)} of {len(supported)} robots supported"
    kinova_line = next(line for line in lines if line.startswith("kinova "))
    assert lines[0].split()[2:4] == ["nq", "pinocchio_nq"]
    assert "3 continuous, 3 revolute" in kinova_line and kinova_line.split()[2:4] == ["6", "9"]
    assert not any(line.startswith("talos ") for line in lines)


def test_compiled_loop_and_animation_of_a_continuous_arm(tmp_path: Path):
    # The compiled engine (generated C of the plant's RK4 step and of the law) on kinova,
    # through ±π, against the Python loop: the same expressions, so rounding only
    # (measured 1e-16 rad on q, 3e-14 N m on tau).
    from fbl_pin.sim import simulate_compiled
    from fbl_pin.viz import export_html
    from fbl_pin.viz._geometry import configurations, frame_origins

    robot = fp.load_robot("kinova")  # with its meshes, for the animation
    start = np.array([3.0, 0.5, 0.5, -3.0, 0.5, 3.0])
    wrapped = WrappedReference(robot, fp.Quintic(start, start + 0.3, DURATION))
    gains = fp.Gains.from_natural_frequency(6, OMEGA)
    compiled = simulate_compiled(robot, FeedbackLinearization(robot, gains), wrapped, q0=start)
    python = fp.simulate(
        robot, FeedbackLinearization(robot, gains, compiled=False), wrapped, q0=start
    )
    assert np.max(np.abs(compiled.q - python.q)) <= 1e-12
    np.testing.assert_allclose(compiled.error, python.error, atol=1e-12)
    assert np.max(np.abs(compiled.error)) <= SAMPLED_BOUND
    # the animation poses the arm at Pinocchio's configuration of the angles
    origins = frame_origins(robot, configurations(robot, compiled.q[::100]))
    tip = robot.frame_names()[-1]
    for row, q in zip(origins, compiled.q[::100], strict=True):
        np.testing.assert_allclose(
            row[robot.frame_id(tip)], robot.frame_position(q, tip), atol=1e-15
        )
    page = export_html(
        robot, compiled.time, compiled.q, tmp_path / "kinova.html", compiled.y_desired
    )
    assert page.stat().st_size > 100_000  # meshcat's script and kinova's meshes, inlined


def test_neural_laws_see_a_continuous_joint_by_its_wrapped_angle():
    # NCTC and NFL on the continuous double pendulum: the network's position features of a
    # continuous joint are its angle wrapped to (−π, π] (fbl_pin.neural.inputs), its error
    # the wrapped difference, so a whole turn of the state or of the reference changes
    # nothing. Tiny networks (500 samples, 5 LM iterations): only the wiring is tested.
    robot = fp.load_robot("double_pendulum_continuous", geometry=False)
    nctc = fp.train_nctc(robot, seed=0, samples=500, iterations=5)[0]
    nfl = fp.train_nfl(robot, seed=0, samples=500, iterations=5)[0]
    q, v, y_d = np.array([3.0, -3.0]), np.array([0.1, 0.2]), np.array([3.1, -3.1])
    turn = 2 * np.pi
    for law, network in (("nctc", nctc), ("nfl", nfl)):
        controller = fp.make_controller(law, robot, network=network)
        for form in (controller, controller.symbolic()):
            tau = form.compute(q, v, y_d, v, v)
            # atan2(sin, cos) of a turned angle: rounding of 1e-15 rad through the network
            np.testing.assert_allclose(form.compute(q + turn, v, y_d, v, v), tau, atol=1e-12)
            np.testing.assert_allclose(form.compute(q, v, y_d - turn, v, v), tau, atol=1e-12)
    with pytest.raises(fp.InvalidArgument, match="continuous must say for each of the 2 joints"):
        fp.NeuralComputedTorque(nctc, continuous=[True])
    with pytest.raises(fp.InvalidArgument, match="'nctc-online' does not support continuous"):
        fp.make_controller("nctc-online", robot, network=nctc)
    literal = fp.train_literal_nfl(robot, seed=0, samples=500, iterations=5)[0]
    with pytest.raises(fp.InvalidArgument, match="'nfl-literal' does not support continuous"):
        fp.make_controller("nfl-literal", robot, network=literal)
