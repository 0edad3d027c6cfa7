"""The adaptive, robust and nn-adaptive laws: regressor, projection, thesis scenarios, errors.

The scenario is the thesis's mass change (§5.1, ``studies/thesis.py``): the controllers
keep the nominal two-link model (m1 = 2, m2 = 3 kg) while the plant has m1 = 2.5 and
m2 = 1 kg from t = 0, on the 2-s quintic 0 -> 1 rad, 1 ms sampling with zero-order hold.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import fbl_pin as fp
from fbl_pin.controllers.adaptive import AdaptiveComputedTorque
from fbl_pin.controllers.nn_adaptive import NeuralAdaptiveController
from fbl_pin.controllers.parameter_bounds import (
    ParameterBounds,
    minimum_pseudo_inertia_eigenvalue,
)
from fbl_pin.controllers.robust import RobustComputedTorque
from fbl_pin.controllers.slotine_li import slotine_li_regressor, symbolic_slotine_li_torque
from fbl_pin.exceptions import InvalidArgument, InvalidRobot
from fbl_pin.symbolic import dynamic_parameters, symbolic_dynamics

CHANGED = (2.5, 1.0)  # studies.thesis.THESIS_CHANGED_MASSES
MASS_CHANGE = [fp.MassChange(0.0, CHANGED)]


def _error(results: fp.Results) -> np.ndarray:
    return np.abs(results.y_desired - results.y)


@pytest.mark.parametrize("robot_name", ["two_link", "ur5"])
def test_slotine_li_regressor_is_pinocchio_coriolis_matrix(robot_name):
    """Y_SL θ = M q̈_r + C(q, q̇) q̇_r + g with Pinocchio's C (Ṁ − 2C skew), numerically and on SX."""
    import casadi as ca

    robot = fp.load_robot(robot_name)
    theta = dynamic_parameters(robot.model)
    dynamics = symbolic_dynamics(robot.model)
    n = robot.nq
    symbols = [ca.SX.sym(name, n) for name in ("q", "v", "v_r", "a_r")]
    params = ca.SX.sym("theta", theta.size)
    torque = symbolic_slotine_li_torque(dynamics, *symbols, params)
    jacobian = ca.Function("Y", [*symbols, params], [ca.jacobian(torque, params)])
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, v_r, a_r = rng.uniform(-2.0, 2.0, (4, n))
        regressor = slotine_li_regressor(robot, q, v, v_r, a_r)
        mass = pin.crba(robot.model, robot.data, q)
        coriolis = pin.computeCoriolisMatrix(robot.model, robot.data, q, v)
        gravity = pin.computeGeneralizedGravity(robot.model, robot.data, q)
        expected = mass @ a_r + coriolis @ v_r + gravity
        scale = 1.0 + np.abs(expected).max()
        # Both sides are Pinocchio in double precision: agreement to rounding (~1e-14 relative).
        assert np.abs(regressor @ theta - expected).max() <= 1e-11 * scale
        symbolic = np.array(jacobian(q, v, v_r, a_r, theta))
        assert np.abs(symbolic - regressor).max() <= 1e-11 * (1.0 + np.abs(regressor).max())


def test_projection_keeps_consistent_and_repairs_inconsistent_parameters(two_link):
    nominal = dynamic_parameters(two_link.model)
    bounds = ParameterBounds.around(nominal).check(nominal)
    project = bounds.projection_function()
    # The nominal point masses are consistent (rank-1 pseudo-inertia): unchanged to rounding.
    assert np.abs(np.array(project(nominal)).ravel() - nominal).max() <= 1e-14
    rng = np.random.default_rng(0)
    for _ in range(20):
        raw = rng.uniform(bounds.lower, bounds.upper)  # almost surely inconsistent
        projected = np.array(project(raw)).ravel()
        # consistent to the rounding of an eigen-decomposition of entries ~10 (1e-13)
        assert minimum_pseudo_inertia_eigenvalue(projected) >= -1e-12
        assert np.all(projected[::10] >= bounds.lower[::10])  # masses stay positive
        # the lift only adds a PSD matrix to J: J's mass entry m can only grow
        assert np.all(projected[::10] >= np.clip(raw, bounds.lower, bounds.upper)[::10] - 1e-12)


def test_adaptive_thesis_mass_change_two_seconds(two_link, thesis_quintic):
    controller = fp.make_controller("adaptive", two_link)
    assert isinstance(controller, AdaptiveComputedTorque)
    results = fp.simulate(two_link, controller, thesis_quintic, events=MASS_CHANGE)
    last = _error(results)[results.time >= 1.5].max(axis=0)
    # The literature's figure (Spong's robust Slotine-Li design, thesis ch. 2): 2.28e-4 rad.
    assert np.all(last <= 2.3e-4), last
    # CTC with the nominal model under the same change, for scale: 100x worse.
    ctc = fp.simulate(
        two_link, fp.make_controller("ctc", two_link), thesis_quintic, events=MASS_CHANGE
    )
    assert np.all(_error(ctc)[ctc.time >= 1.5].max(axis=0) >= 50 * last)


def test_adaptive_estimates_move_toward_the_changed_masses(two_link):
    controller = fp.make_controller("adaptive", two_link)
    results = fp.simulate(
        two_link, controller, fp.back_and_forth([0, 0], [1, 1]), events=MASS_CHANGE
    )
    report = results.info
    trajectory = np.array(report["estimated_masses_trajectory"])
    assert trajectory.shape == (81, 2)  # every 100th of the 8001 samples
    print("estimated masses every 0.1 s [kg]:", trajectory.round(3).tolist())
    identifiability = report["identifiability"]
    # Body 1 turns about its own joint's origin: its mass alone produces no torque, so its
    # estimate cannot move toward 2.5 kg; it is reported, not hidden.
    assert "joint1.m" in identifiability["no_effect"]
    assert identifiability["identifiable_combinations"] == 6  # planar 2R: 6 base parameters
    # m1 moves only through the consistency lift, which can only add mass (measured 2.04).
    assert np.all((trajectory[:, 0] >= 2.0 - 1e-9) & (trajectory[:, 0] <= 2.1))
    # m2 moves from 3 kg toward 1 kg and stays on that side.
    m2 = trajectory[:, 1]
    assert m2[-1] < 2.5 and np.all(m2[10:] < 3.0)
    # The identifiable combinations that gravity excites converge to the changed plant's:
    # m1 c1x + l1 m2 (5 -> 3.5 kg m) and m2 c2x (4.5 -> 1.5 kg m), within 1 %.
    theta = controller.estimate
    assert theta[1] + 1.0 * theta[10] == pytest.approx(3.5, rel=0.01)
    assert theta[11] == pytest.approx(1.5, rel=0.01)


def test_adaptive_repeated_move_last_cycle(two_link):
    controller = fp.make_controller("adaptive", two_link)
    results = fp.simulate(
        two_link, controller, fp.back_and_forth([0, 0], [1, 1]), events=MASS_CHANGE
    )
    error = _error(results)
    first, last = error[results.time < 4.0].max(axis=0), error[results.time >= 4.0].max(axis=0)
    print("8-s move, max error first / last cycle [rad]:", first, last)
    # The target. Measured 3.4e-6 / 4.7e-6 rad: below exact-model CTC at the same
    # 1 ms zero-order hold (3.0e-5 / 5.8e-5), since the adaptation also absorbs the hold.
    assert np.all(last <= 1e-5), last
    assert np.all(last <= first / 3)  # it converges (measured: 1/8 and 1/4 of the first cycle)


def test_robust_stays_within_its_stated_bound(two_link, thesis_quintic):
    controller = RobustComputedTorque(two_link)
    # M of the two-link arm depends on q2 only: a grid over a turn covers any motion.
    q2 = np.linspace(-np.pi, np.pi, 721)
    bound = controller.error_bound(np.column_stack([np.zeros_like(q2), q2]))
    rng = np.random.default_rng(2026)
    # every mass on the way of the thesis change (2, 3) -> (2.5, 1) kg, and ±50 % masses
    path = [np.array([2.0, 3.0]) + f * (np.array(CHANGED) - [2.0, 3.0]) for f in (0.25, 0.5, 1)]
    masses = [*path, *(np.array([2.0, 3.0]) * rng.uniform(0.5, 1.5, (6, 2)))]
    law = fp.make_controller("robust", two_link)
    for pair in masses:
        results = fp.simulate_compiled(
            two_link, law, thesis_quintic, events=[fp.MassChange(0.0, tuple(pair))]
        )
        worst = _error(results).max(axis=0)
        assert np.all(worst <= bound), (pair, worst, bound)
    assert np.all(bound < 1.0)  # a bound, not a tautology: below a radian


def test_nn_adaptive_beats_nominal_ctc_tenfold(two_link, thesis_quintic):
    controller = fp.make_controller("nn-adaptive", two_link)
    assert isinstance(controller, NeuralAdaptiveController)
    assert not np.any(controller.weights)  # no offline training: the weights start at zero
    results = fp.simulate(two_link, controller, thesis_quintic, events=MASS_CHANGE)
    ctc = fp.simulate(
        two_link, fp.make_controller("ctc", two_link), thesis_quintic, events=MASS_CHANGE
    )
    mine = _error(results)[results.time >= 1.5].max(axis=0)
    nominal = _error(ctc)[ctc.time >= 1.5].max(axis=0)
    assert np.all(mine * 10 <= nominal), (mine, nominal)


@pytest.mark.codegen
@pytest.mark.parametrize("law", ["adaptive", "robust", "nn-adaptive"])
def test_compiled_loop_equals_python_loop(two_link, thesis_quintic, law):
    controller = fp.make_controller(law, two_link)
    change = [fp.MassChange(1.0, CHANGED)]  # a change mid-run: two segments of C loop
    python = fp.simulate(two_link, controller, thesis_quintic, events=change)
    compiled = fp.simulate_compiled(two_link, controller, thesis_quintic, events=change)
    # The C loop evaluates the same law (Pinocchio on SX vs numeric Pinocchio): rounding.
    assert np.abs(python.q - compiled.q).max() <= 1e-12
    assert np.abs(python.v - compiled.v).max() <= 1e-12
    assert np.abs(python.tau - compiled.tau).max() <= 1e-12 * np.abs(python.tau).max()
    if law == "adaptive":  # the compiled run's estimates reach the controller's report
        estimates = np.array(compiled.info["estimated_masses_trajectory"])
        expected = np.array(python.info["estimated_masses_trajectory"])
        assert estimates.shape == expected.shape == (21, 2)
        assert np.abs(estimates - expected).max() <= 1e-12
        assert np.array_equal(compiled.info["controller_state"], controller.estimate)


@pytest.mark.codegen
@pytest.mark.parametrize("law", ["adaptive", "robust", "nn-adaptive"])
def test_generated_c_equals_python_law_with_state_over_2000_steps(two_link, tmp_path, law):
    from example_program import example_torques
    from fbl_pin.codegen import compile_c, export_law

    source, header = export_law(two_link, law, tmp_path, example=True)
    text = header.read_text()
    if law != "robust":
        assert "state_next" in text and "State layout" in text  # the state ports are documented
    executable = compile_c(
        [tmp_path / "example_main.c", source], tmp_path / "example", shared=False, flags=("-O2",)
    )
    controller = fp.make_controller(law, two_link)
    run = fp.simulate(
        two_link, controller, fp.Quintic([0, 0], [1, 1], 2.0), events=MASS_CHANGE, duration=1.999
    )
    rows = np.column_stack([run.q, run.v, run.y_desired, run.dy_desired, run.ddy_desired])
    assert rows.shape[0] == 2000
    tau = example_torques(executable, rows, tmp_path, timeout=120.0)
    # The C example carries the state over the 2000 samples, as the Python law did.
    assert np.abs(tau - run.tau).max() <= 1e-12 * np.abs(run.tau).max()


def test_robustness_sweep_ranks_the_new_laws(two_link):
    """The Monte Carlo reads the registry: the three laws run there without any change."""
    from fbl_pin.studies.robustness import SWEEPABLE_LAWS, mass_error_sweep

    assert {"adaptive", "robust", "nn-adaptive"} <= set(SWEEPABLE_LAWS)
    names = ("adaptive", "robust", "nn-adaptive", "ctc")
    controllers = {name: fp.make_controller(name, two_link) for name in names}
    study = mass_error_sweep(two_link, controllers, runs=3, grid_points=0, progress=False, seed=1)
    ranking = {row["controller"]: row for row in study.table()}
    assert set(ranking) == set(names)
    assert all(row["diverged"] == 0 for row in ranking.values())
    # Under ±50 % mass errors all three beat computed torque with the nominal model (which
    # has 0.05-0.1 rad there); the adaptive law by far (measured 8e-5 rad, rank 1).
    for name in ("adaptive", "robust", "nn-adaptive"):
        assert ranking[name]["rank"] < ranking["ctc"]["rank"]
        assert 2 * ranking[name]["max"] < ranking["ctc"]["max"]
    assert ranking["adaptive"]["rank"] == 1


def test_bad_input_is_refused(two_link):
    size = dynamic_parameters(two_link.model).size
    with pytest.raises(InvalidArgument, match="symmetric"):
        AdaptiveComputedTorque(
            two_link, adaptation_gain=np.eye(size) + np.triu(np.ones((size, size)), 1)
        )
    with pytest.raises(InvalidArgument, match="positive definite"):
        AdaptiveComputedTorque(two_link, adaptation_gain=-np.eye(size))
    nominal = dynamic_parameters(two_link.model)
    with pytest.raises(InvalidArgument, match="exclude the nominal"):
        AdaptiveComputedTorque(two_link, bounds=ParameterBounds(nominal + 0.1, nominal + 1.0))
    with pytest.raises(InvalidArgument, match="non-positive mass"):
        AdaptiveComputedTorque(two_link, bounds=ParameterBounds(nominal - 3.0, nominal + 1.0))
    with_armature = two_link.copy()
    with_armature.model.armature[:] = 0.1
    for law in ("adaptive", "robust"):
        with pytest.raises(InvalidRobot, match="armature"):
            fp.make_controller(law, with_armature)
    with pytest.raises(InvalidArgument, match="uncertainty"):
        RobustComputedTorque(two_link, uncertainty=1.5)
    controller = AdaptiveComputedTorque(two_link)
    with pytest.raises(InvalidArgument, match="outside"):
        controller.reset(nominal * 10)


def test_reset_restores_the_nominal_estimate(two_link, thesis_quintic):
    controller = fp.make_controller("adaptive", two_link)
    fp.simulate(two_link, controller, thesis_quintic, events=MASS_CHANGE)
    nominal = dynamic_parameters(two_link.model)
    assert np.abs(controller.estimate - nominal).max() > 0.1  # it adapted
    controller.reset()
    assert np.array_equal(controller.estimate, nominal)
    law = controller.symbolic()
    law.compute(np.zeros(2), np.ones(2), np.ones(2), np.zeros(2), np.zeros(2))
    assert not np.array_equal(law.state, law.initial_state)
    law.reset()
    assert np.array_equal(law.state, law.initial_state)


def test_the_laws_carry_over_to_ur5(ur5):
    """Six joints, light wrists: each law stays stable and beats nominal CTC after +20 %."""
    q0 = np.full(ur5.nq, 0.3)
    reference = fp.Quintic(q0, q0 + 0.5, 2.0)
    change = [fp.MassChange(1.0, ur5.masses * 1.2)]
    worst = {}
    for law in ("ctc", "adaptive", "robust", "nn-adaptive"):
        results = fp.simulate(ur5, fp.make_controller(law, ur5), reference, events=change)
        worst[law] = _error(results).max()
    print("UR5, +20 % masses at 1 s, max |e| [rad]:", worst)
    # measured: ctc 8.1e-2, adaptive 8.1e-4, robust 1.6e-2, nn-adaptive 1.5e-2
    assert worst["adaptive"] * 30 <= worst["ctc"]
    assert worst["robust"] * 3 <= worst["ctc"] and worst["nn-adaptive"] * 3 <= worst["ctc"]
