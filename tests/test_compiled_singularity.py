"""The compiled loop's singularity check (task-space FL's ``max_condition``) against the
Python engine's: the same SingularDecoupling at the same sample, with the same message,
state and condition number; the decision is numpy's even at the threshold; runs that meet
no singularity are unchanged."""

from __future__ import annotations

import sys

import casadi as ca
import numpy as np
import pytest

from fbl_pin import MassChange, Quintic, SingularDecoupling, TorqueDisturbance, simulate
from fbl_pin.controllers import FeedbackLinearization, SymbolicLaw
from fbl_pin.controllers.symbolic_law import LAW_INPUTS
from fbl_pin.lie import check_decoupling
from fbl_pin.sim import simulate_compiled
from fbl_pin.sim.compiled_loop import SINGULAR, CompiledClosedLoop

pytestmark = [pytest.mark.codegen, pytest.mark.kernel]

DT = 1e-3
Q0 = np.array([0.0, 0.6])

#: The two engines' states differ by the rounding of the generated vs numeric ABA, which
#: the law amplifies near the singularity (|v| ~ 50 rad/s there): relative, on the state.
STATE_TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def through_singularity(two_link):
    """The scenario of test_feedback_linearization: the tip driven beyond the 2.5 m reach."""
    start = two_link.frame_position(Q0, "tip")[[0, 2]]
    return Quintic(start, [2.6, 0.0], 2.0)


def task_fl(robot, max_condition=1e3):
    return FeedbackLinearization(robot, frame="tip", max_condition=max_condition)


def unchecked(controller):
    """The same law and output without the singularity check (the compiled loop then
    generates the torque-only law it generated before the check existed)."""
    return SymbolicLaw(
        controller.law,
        controller.output_function,
        controller.robot,
        controller.gains,
        controller.params,
        f"{controller.name}-unchecked",
    )


def python_singularity(robot, controller, trajectory, **options):
    """fbl_pin.simulate's SingularDecoupling and the sample it was raised at."""
    calls = 0
    compute = controller.compute

    def counting(*args):
        nonlocal calls
        calls += 1
        return compute(*args)

    controller.compute = counting  # the loop evaluates the law once per sample
    try:
        with pytest.raises(SingularDecoupling) as caught:
            simulate(robot, controller, trajectory, **options)
    finally:
        del controller.compute
    return calls - 1, caught.value


def compiled_run(robot, controller, trajectory, **options):
    loop = CompiledClosedLoop(controller, robot)
    reference = trajectory.sample(np.arange(round(trajectory.duration / DT) + 1) * DT)
    return loop.run(Q0, np.zeros(2), *reference, DT, **options)


def assert_same_error(compiled, python):
    assert str(compiled) == str(python)  # the message of check_decoupling, state and all
    np.testing.assert_allclose(
        compiled.state, python.state, rtol=0, atol=STATE_TOLERANCE * np.abs(python.state).max()
    )
    assert compiled.condition_number == pytest.approx(python.condition_number, rel=1e-9)


@pytest.mark.parametrize(
    ("max_condition", "why"),
    [(1e3, "crossed a singularity"), (30.0, r"condition number \d+ > 30")],
)
def test_compiled_raises_at_the_python_sample(two_link, through_singularity, max_condition, why):
    sample, python = python_singularity(
        two_link, task_fl(two_link, max_condition), through_singularity, q0=Q0
    )
    with pytest.raises(SingularDecoupling, match=why) as caught:
        simulate_compiled(two_link, task_fl(two_link, max_condition), through_singularity, q0=Q0)
    compiled = caught.value
    assert_same_error(compiled, python)
    if sys.version_info >= (3, 11):
        assert compiled.__notes__ == [
            f"compiled closed loop: at sample {sample}, t = {sample * DT:.6g} s"
        ]
    # CompiledClosedLoop.run reports it (e.g. for the robustness study's threads), no raise
    run = compiled_run(two_link, task_fl(two_link, max_condition), through_singularity)
    assert (run.status, run.last) == (SINGULAR, sample)
    assert isinstance(run.singularity, SingularDecoupling)
    assert_same_error(run.singularity, python)
    # the parameterised loop against simulate_compiled's specialised one (inertias folded,
    # fused multiply-adds): rounding, amplified as between the engines
    np.testing.assert_allclose(
        run.singularity.state,
        compiled.state,
        rtol=0,
        atol=STATE_TOLERANCE * np.abs(compiled.state).max(),
    )
    np.testing.assert_array_equal(
        run.singularity.state, np.concatenate([run.q[sample], run.v[sample]])
    )


def test_compiled_check_with_noise_events_substeps(two_link, through_singularity):
    # velocity noise (the error carries the measured state), a mass change before the
    # singularity (two segments of the compiled run), a disturbance, substeps, saturation
    options = {
        "q0": Q0,
        "velocity_noise": 0.01,
        "seed": 5,
        "events": [MassChange(1.0, [2.5, 1.0]), TorqueDisturbance(0.5, 0.6, [5.0, -2.0])],
        "substeps": 2,
        "torque_limit": [2000.0, 2000.0],
    }
    for max_condition in (1e3, 30.0):
        sample, python = python_singularity(
            two_link, task_fl(two_link, max_condition), through_singularity, **options
        )
        assert sample > 1000  # after the mass change
        with pytest.raises(SingularDecoupling) as caught:
            simulate_compiled(
                two_link, task_fl(two_link, max_condition), through_singularity, **options
            )
        assert_same_error(caught.value, python)
        if sys.version_info >= (3, 11):
            assert f"at sample {sample}," in caught.value.__notes__[0]


def test_threshold_is_decided_by_numpy(two_link, through_singularity):
    # The compiled run's own condition number where cond > 30 stops it ...
    first = compiled_run(two_link, task_fl(two_link, 30.0), through_singularity)
    assert first.status == SINGULAR and first.singularity is not None
    sample, condition = first.last, first.singularity.condition_number
    # ... as the threshold: numpy's cond equals it, which passes (cond <= max_condition);
    # the C loop hands the sample to numpy, then resumes there, and stops at the crossing.
    at = compiled_run(two_link, task_fl(two_link, condition), through_singularity)
    assert at.status == SINGULAR and at.last > sample
    assert at.singularity is not None and "crossed a singularity" in str(at.singularity)
    # one ulp below, numpy's check fails at that very sample
    below = compiled_run(
        two_link, task_fl(two_link, np.nextafter(condition, 0.0)), through_singularity
    )
    assert (below.status, below.last) == (SINGULAR, sample)
    assert below.singularity is not None
    assert below.singularity.condition_number == condition
    # the interrupted-and-resumed run is the run without the check, to the bit
    free = compiled_run(two_link, unchecked(task_fl(two_link)), through_singularity)
    assert free.status == 2 and free.last > at.last  # it runs on into divergence
    stop = at.last
    for field in ("q", "v"):
        np.testing.assert_array_equal(
            getattr(at, field)[: stop + 1], getattr(free, field)[: stop + 1]
        )
    for field in ("tau", "y"):
        np.testing.assert_array_equal(getattr(at, field)[:stop], getattr(free, field)[:stop])


def test_det_sign_carried_in(two_link, through_singularity):
    # A run continuing another starts from its sign of det A: the opposite sign at sample
    # 0 is a crossing, as for the Python law whose previous sample had that sign.
    controller = task_fl(two_link)
    start = compiled_run(two_link, controller, through_singularity, det_sign=0.0)
    matrix = controller.law(Q0, np.zeros(2), *[np.zeros(2)] * 5, controller.params)[1]
    sign = float(np.sign(np.linalg.det(np.asarray(matrix))))
    assert sign != 0.0
    continued = compiled_run(two_link, controller, through_singularity, det_sign=-sign)
    assert (continued.status, continued.last) == (SINGULAR, 0)
    assert "crossed a singularity" in str(continued.singularity)
    assert compiled_run(two_link, controller, through_singularity, det_sign=sign).last == start.last


def test_non_finite_decoupling_matrix(two_link, through_singularity):
    # Massless links: M⁻¹, hence A, is not finite; both engines refuse at the first sample.
    controller = task_fl(two_link)
    massless = np.zeros_like(controller.params)
    law = SymbolicLaw(
        controller.law,
        controller.output_function,
        controller.robot,
        controller.gains,
        massless,
        "massless",
        max_condition=1e3,
    )
    reference = through_singularity.sample(0.0)
    with pytest.raises(SingularDecoupling) as python:
        law.compute(Q0, np.zeros(2), reference.position, reference.velocity, reference.acceleration)
    run = compiled_run(two_link, controller, through_singularity, controller_params=massless)
    assert (run.status, run.last) == (SINGULAR, 0)
    assert run.singularity is not None
    assert run.singularity.condition_number == np.inf == python.value.condition_number
    assert str(run.singularity) == str(python.value)


def test_regular_task_space_runs_are_unchanged(two_link):
    # A run that meets no singularity: the checked compiled loop gives the unchecked one's
    # histories (the torque-only law of the loop before the check) to the bit, and the
    # Python engine's to rounding. To the bit on the parameterised loop (-O2, no fused
    # multiply-adds); the specialised loop may fuse the two laws' products differently, so
    # it equals them to rounding.
    q0 = np.array([0.3, 0.6])
    for options in (
        {},
        {
            "events": [MassChange(0.4, [2.5, 1.0]), TorqueDisturbance(0.5, 0.6, [5.0, -2.0])],
            "substeps": 3,
            "velocity_noise": 0.01,
            "seed": 7,
            "torque_limit": [300.0, 100.0],
        },
    ):
        controller = task_fl(two_link)
        start = controller.output(q0)
        trajectory = Quintic(start, start + np.array([0.2, -0.1]), 1.0)
        checked, free = (
            simulate_compiled(two_link, law, trajectory, q0=q0, specialise=False, **options)
            for law in (controller, unchecked(controller))
        )
        fast = simulate_compiled(two_link, controller, trajectory, q0=q0, **options)
        python = simulate(two_link, task_fl(two_link), trajectory, q0=q0, **options)
        for field in ("q", "v", "tau", "y"):
            np.testing.assert_array_equal(getattr(checked, field), getattr(free, field))
            assert np.max(np.abs(getattr(checked, field) - getattr(python, field))) <= 1e-10
            assert np.max(np.abs(getattr(checked, field) - getattr(fast, field))) <= 1e-10


def test_larger_sparse_decoupling_matrix(two_link, through_singularity):
    # A 3 x 3 decoupling output with structural zeros, blockdiag(A, 1) of task-space FL
    # (the C loop's Jacobi SVD rather than its 2 x 2 closed form), in a law of one's own.
    # SymbolicLaw.compute reads only dense nq x nq matrices, so its check is replayed
    # here, sample by sample, on the compiled run's states.
    controller = task_fl(two_link)
    symbols = controller.law.sx_in()
    tau, matrix = controller.law.call(symbols)
    larger = ca.diagcat(matrix, ca.SX(1.0))
    assert larger.nnz() < 9
    function = ca.Function("larger", symbols, [tau, larger], LAW_INPUTS, ["tau", "decoupling"])
    reference = through_singularity.sample(np.arange(2001) * DT)
    for max_condition in (1e3, 30.0):
        law = SymbolicLaw(
            function,
            controller.output_function,
            two_link,
            controller.gains,
            controller.params,
            "fl-task-3x3",
            max_condition=max_condition,
        )
        run = compiled_run(two_link, law, through_singularity)
        assert run.status == SINGULAR and run.singularity is not None
        sign = 0.0
        for k in range(run.last):
            inputs = (run.q[k], run.v[k], *(array[k] for array in reference))
            a = np.asarray(function(*inputs, law.gains.kp, law.gains.kv, law.params)[1])
            sign = check_decoupling(a, np.zeros(4), max_condition, sign)
        k = run.last
        inputs = (run.q[k], run.v[k], *(array[k] for array in reference))
        a = np.asarray(function(*inputs, law.gains.kp, law.gains.kv, law.params)[1])
        with pytest.raises(SingularDecoupling) as caught:
            check_decoupling(a, np.concatenate([run.q[k], run.v[k]]), max_condition, sign)
        assert str(run.singularity) == str(caught.value)
        assert run.singularity.condition_number == caught.value.condition_number
