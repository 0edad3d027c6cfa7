"""Every fast path of the Python loop equals its reference path to <= 1e-12.

Fast paths (issue 14, goals 1 and 5):

- ``PinocchioPlant(step="auto")``: the held-torque RK4 step as one compiled call (four ABA
  evaluations of Pinocchio's algorithm on CasADi symbols + the RK4 arithmetic, generated
  C), with the plant's own inertias folded in, or as an input after a parameter change.
  Reference: ``PinocchioPlant(step="numeric")``, the previous RK4 over ``pin.aba`` kept as
  the reference implementation; and, for one step, ``rk4_step`` over ``pin.aba`` directly.
- ``ComputedTorque(evaluation="auto")``: the law compiled from its CasADi form.
  Reference: ``ComputedTorque(evaluation="numeric")``, one ``pin.rnea`` call.
- the loop's direct branch (sampled, no noise/limit/disturbance) and its identity output:
  compared through whole runs against the reference plant and controller.

Tolerance: both sides run the same IEEE double algorithm (Pinocchio's ABA/RNEA, templated
on double or on casadi::SX) with operations possibly reordered or constant-folded by the
code generator: each step differs by a few ulps (measured: 0 to 5e-16 rad on q). The
closed loops below are exponentially stable (CTC, ω_n = 10 rad/s), so the per-step
rounding does not grow over 2000 samples (measured max |Δq| 6e-17 rad, |Δτ| 1.4e-13 N m
on torques of order 10-100 N m); 1e-12 is the issue's bound, on q and v; torques, which
are larger by up to 1e2, are compared relative to their scale.
"""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest

import fbl_pin as fp
from fbl_pin.exceptions import InvalidArgument
from fbl_pin.sim.integrators import rk4_step
from fbl_pin.sim.plants.pinocchio import compiled_rk4_step
from fbl_pin.symbolic import dynamic_parameters

TOLERANCE = 1e-12


def _close(fast: fp.Results, reference: fp.Results) -> None:
    assert np.abs(fast.q - reference.q).max() <= TOLERANCE
    assert np.abs(fast.v - reference.v).max() <= TOLERANCE
    scale = max(1.0, float(np.abs(reference.tau).max()))
    assert np.abs(fast.tau - reference.tau).max() <= TOLERANCE * scale
    assert np.abs(fast.y - reference.y).max() <= TOLERANCE


def _quintic(robot: fp.Robot) -> fp.Quintic:
    return fp.Quintic(np.zeros(robot.nq), np.full(robot.nq, 0.5), 2.0)


@pytest.mark.parametrize("name", ["two_link", "ur5"])
def test_compiled_closed_loop_equals_numeric_reference(name: str) -> None:
    robot = fp.load_robot(name)
    fast_plant = fp.PinocchioPlant(robot)
    fast_law = fp.ComputedTorque(robot)
    fast = fp.simulate(fast_plant, fast_law, _quintic(robot))
    reference = fp.simulate(
        fp.PinocchioPlant(robot, step="numeric"),
        fp.ComputedTorque(robot, evaluation="numeric"),
        _quintic(robot),
    )
    assert fast_plant.compiled and fast_law.compiled  # the fast paths really ran
    _close(fast, reference)
    # and the default (a Robot given) takes them too
    _close(fp.simulate(robot, fast_law, _quintic(robot)), reference)


@pytest.mark.parametrize("fold", [True, False])
def test_one_compiled_step_equals_rk4_over_pin_aba(fold: bool) -> None:
    robot = fp.load_robot("ur5")
    rng = np.random.default_rng(3)
    q, v, tau = rng.normal(size=(3, robot.nq))
    step = compiled_rk4_step(robot, fold_parameters=fold)
    params = dynamic_parameters(robot.model)
    q_next, v_next, squares = (np.asarray(x).ravel() for x in step(q, v, tau, 1e-3, params))
    reference = rk4_step(
        lambda qs, vs, _: pin.aba(robot.model, robot.data, qs, vs, tau), q, v, 1e-3
    )
    assert np.abs(q_next - reference[0]).max() <= TOLERANCE
    assert np.abs(v_next - reference[1]).max() <= TOLERANCE
    # the divergence checks' squares: the same sums of squares, summed in another order
    # (relative rounding of a 6-term sum, ~1e-16)
    expected = [q_next @ q_next + v_next @ v_next, tau @ tau]
    np.testing.assert_allclose(squares, expected, rtol=1e-14, atol=0)


def test_events_noise_limit_substeps_equal_reference() -> None:
    """Mass change (the generic step after it), payload, disturbance, noise, limit, substeps."""
    robot = fp.load_robot("two_link")
    payload = robot.with_payload(0.5, robot.frame_names()[-1])
    options = dict(
        events=[
            fp.MassChange(0.5, [2.5, 1.0]),
            fp.PlantChange(1.0, payload),
            fp.MassChange(1.5, [2.0, 3.0]),  # back to the own inertias: the folded step
            fp.TorqueDisturbance(0.2, 0.4, [1.0, -2.0]),
        ],
        velocity_noise=1e-3,
        seed=7,
        torque_limit=[400.0, 400.0],
    )
    law = fp.ComputedTorque(robot)
    numeric_law = fp.ComputedTorque(robot, evaluation="numeric")
    for substeps in (1, 3):
        plant = fp.PinocchioPlant(robot, substeps=substeps)
        fast = fp.simulate(plant, law, _quintic(robot), **options)
        reference = fp.simulate(
            fp.PinocchioPlant(robot, substeps=substeps, step="numeric"),
            numeric_law,
            _quintic(robot),
            **options,
        )
        assert plant.compiled
        _close(fast, reference)
    # the mass change really changed the motion (the events are not ignored)
    quiet = fp.simulate(robot, law, _quintic(robot))
    assert np.abs(quiet.q - fast.q).max() > 1e-4


def test_continuous_joint_arm_equals_reference() -> None:
    robot = fp.load_robot("kinova")
    assert robot.has_continuous_joints
    start = np.full(robot.nq, 0.1)
    quintic = fp.Quintic(start, start + 0.3, 1.0)
    plant, law = fp.PinocchioPlant(robot), fp.ComputedTorque(robot)
    fast = fp.simulate(plant, law, quintic)
    reference = fp.simulate(
        fp.PinocchioPlant(robot, step="numeric"),
        fp.ComputedTorque(robot, evaluation="numeric"),
        quintic,
    )
    assert plant.compiled and law.compiled
    _close(fast, reference)


@pytest.mark.parametrize("integrator, evaluation", [("rk4", "continuous"), ("rk45", "sampled")])
def test_numeric_only_options_still_equal(integrator: str, evaluation: str) -> None:
    """Continuous evaluation and RK45 keep the numeric plant; the compiled law equals pin's."""
    robot = fp.load_robot("two_link")
    quintic = fp.Quintic(np.zeros(2), np.ones(2), 0.3)
    runs = [
        fp.simulate(
            fp.PinocchioPlant(robot, integrator=integrator, step=step),
            fp.ComputedTorque(robot, evaluation=law),
            quintic,
            evaluation=evaluation,  # type: ignore[arg-type]
        )
        for step, law in (("auto", "auto"), ("numeric", "numeric"))
    ]
    _close(*runs)


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda", "kinova"])
def test_compiled_ctc_equals_pin_rnea(name: str) -> None:
    robot = fp.load_robot(name)
    law, reference = fp.ComputedTorque(robot), fp.ComputedTorque(robot, evaluation="numeric")
    rng = np.random.default_rng(11)
    for _ in range(20):
        q, v, qd, vd, ad = rng.normal(size=(5, robot.nq))
        tau, tau_ref = law.compute(q, v, qd, vd, ad), reference.compute(q, v, qd, vd, ad)
        assert np.abs(tau - tau_ref).max() <= TOLERANCE * max(1.0, np.abs(tau_ref).max())
    assert law.compiled
    # the returned torque is the caller's: the next call does not overwrite it
    first = law.compute(q, v, qd, vd, ad)
    kept = first.copy()
    law.compute(q + 1, v, qd, vd, ad)
    assert np.array_equal(first, kept)


def test_used_fast_objects_pickle_and_rebind() -> None:
    """Sweeps ship plants and laws to worker processes: the bound C is rebuilt there."""
    robot = fp.load_robot("two_link")
    plant, law = fp.PinocchioPlant(robot), fp.ComputedTorque(robot)
    first = fp.simulate(plant, law, _quintic(robot))
    plant2, law2 = pickle.loads(pickle.dumps((plant, law)))
    again = fp.simulate(plant2, law2, _quintic(robot))
    assert plant2.compiled and law2.compiled
    assert np.array_equal(first.q, again.q)  # the same compiled code: bitwise


def test_bad_choices_are_refused() -> None:
    robot = fp.load_robot("two_link")
    with pytest.raises(InvalidArgument, match="step must be one of"):
        fp.PinocchioPlant(robot, step="fast")
    with pytest.raises(InvalidArgument, match="evaluation must be"):
        fp.ComputedTorque(robot, evaluation="fast")
