"""Lie derivatives of the arm and the feedback-linearizing controller (thesis §4.2-4.4)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from conftest import thesis_dynamics
from fbl_pin import (
    ComputedTorque,
    Gains,
    InvalidArgument,
    Quintic,
    SingularDecoupling,
    simulate,
)
from fbl_pin.controllers import FeedbackLinearization, SymbolicComputedTorque
from fbl_pin.lie import ControlAffineSystem, OutputLinearization, lie_derivative

pytestmark = pytest.mark.kernel


@pytest.fixture(scope="module")
def joint_linearization(two_link):
    system = ControlAffineSystem.from_robot(two_link)
    return OutputLinearization.of(system, system.joint_output())


def random_states(count: int, seed: int, n: int = 2):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (count, n)), rng.uniform(-2.0, 2.0, (count, n))


def test_two_link_lie_derivatives_are_thesis_4_56_to_4_58(joint_linearization):
    lin = joint_linearization
    assert lin.relative_degree == (2, 2)
    inspect = lin.inspect()
    params = lin.system.nominal_params
    for q, v in zip(*random_states(100, seed=11), strict=True):
        values = inspect(q=q, v=v, params=params)
        mass, coriolis, gravity = thesis_dynamics(q, v)
        # eq. 4.56: L_g h = 0 (structurally: the input reaches q only through q̈)
        assert np.all(np.asarray(values["Lg_h"]) == 0.0)
        # eq. 4.57: L_f h = q̇
        np.testing.assert_allclose(np.asarray(values["Lf_h"]).ravel(), v, atol=1e-15)
        # eq. 4.58: L_g L_f h = M⁻¹. The thesis prints three of its four entries with the
        # opposite sign (its (1,1) and (2,2) denominators are −det, its (2,1) numerator
        # −l2 + l1 cos q2 breaks the symmetry of M⁻¹); we check the inverse of eq. 4.6.
        np.testing.assert_allclose(
            np.asarray(values["Lg_Lf_h"]), np.linalg.inv(mass), rtol=1e-10, atol=1e-12
        )
        # eq. 4.59-4.61: L_f² h = −M⁻¹(V + G)
        np.testing.assert_allclose(
            np.asarray(values["Lf2_h"]).ravel(),
            -np.linalg.solve(mass, coriolis + gravity),
            rtol=1e-10,
            atol=1e-10,
        )


def test_lie_derivative_definition():
    x = ca.SX.sym("x", 2)
    h = x[0] ** 2 * x[1]
    field = ca.vertcat(x[1], -x[0])
    expected = 2 * x[0] * x[1] * x[1] + x[0] ** 2 * (-x[0])
    probe = ca.Function("probe", [x], [lie_derivative(h, field, x) - expected])
    assert float(probe([0.3, -1.7])) == pytest.approx(0.0, abs=1e-15)


def test_fl_torque_equals_ctc_torque(two_link):
    # With w = q̈_d + K_D ė + K_p e: u = M (w + M⁻¹ h) = M w + h, the CTC torque. The two
    # paths (symbolic solve vs numeric RNEA) agree to round-off on O(100) N m torques.
    fl, ctc = FeedbackLinearization(two_link), ComputedTorque(two_link)
    rng = np.random.default_rng(12)
    for _ in range(200):
        q, v, qd, vd, ad = rng.uniform(-2, 2, (5, 2))
        assert np.abs(fl.compute(q, v, qd, vd, ad) - ctc.compute(q, v, qd, vd, ad)).max() <= 1e-9


def test_fl_continuous_tracks_exactly(two_link, thesis_quintic):
    results = simulate(
        two_link, FeedbackLinearization(two_link), thesis_quintic, evaluation="continuous"
    )
    assert max(results.metrics.max_abs_error) <= 1e-6


def test_thesis_fl_law_error_is_the_missing_feedforward(two_link, thesis_quintic):
    # Without ÿ_d, ë + K_D ė + K_p e = q̈_d: the error follows q̈_d / K_p, whose peak for
    # the quintic 0 -> 1 rad in 2 s is (10/√3)/t_f² / 100 = 0.0144 rad (thesis: ≤ 0.015).
    results = simulate(two_link, FeedbackLinearization(two_link, feedforward=False), thesis_quintic)
    peak = np.array(results.metrics.max_abs_error)
    np.testing.assert_allclose(peak, 10 / np.sqrt(3) / 4 / 100, rtol=0.1)


def test_linearized_dynamics_hold_after_each_sample(two_link, thesis_quintic):
    # Right after each sample the plant's acceleration ABA(q_k, v_k, τ_k) equals the
    # outer-loop command w_k: the inner loop linearizes exactly (round-off ~1e-12).
    fl = FeedbackLinearization(two_link)
    results = simulate(two_link, fl, thesis_quintic)
    gains = fl.gains
    for k in range(0, len(results.time), 50):
        q, v = results.q[k], results.v[k]
        w = (
            results.ddy_desired[k]
            + gains.kv * (results.dy_desired[k] - v)
            + gains.kp * (results.y_desired[k] - q)
        )
        np.testing.assert_allclose(two_link.forward_dynamics(q, v, results.tau[k]), w, atol=1e-6)


def test_task_space_fl_follows_a_line_and_a_circle(two_link):
    from fbl_pin import Circle

    q0 = np.array([0.3, 1.2])
    start = two_link.frame_position(q0, "tip")[[0, 2]]
    line = Quintic(start, start + np.array([0.5, -0.4]), 2.0)
    fl = FeedbackLinearization(two_link, frame="tip")
    results = simulate(two_link, fl, line, q0=q0, evaluation="continuous")
    assert max(results.metrics.max_abs_error) <= 1e-4
    tip = np.array([two_link.frame_position(q, "tip")[[0, 2]] for q in results.q[::100]])
    np.testing.assert_allclose(tip, results.y[::100], atol=1e-12)  # y is the tip (x, z)
    circle = Circle(start - [0.3, 0.0], 0.3, 2.0)
    around = simulate(two_link, fl, circle, q0=q0, evaluation="continuous")
    # The circle starts on the tip but at full speed: a short transient, then tracking.
    assert max(around.metrics_between(1.0).max_abs_error) <= 1e-4


def test_task_space_fl_raises_at_the_stretched_arm(two_link):
    q0 = np.array([0.0, 0.6])
    start = two_link.frame_position(q0, "tip")[[0, 2]]
    through_singularity = Quintic(start, [2.6, 0.0], 2.0)  # beyond the 2.5 m reach
    # Default threshold: the sampled motion steps over the thin band where cond A > 1e3,
    # and the flip of det A's sign reports the crossing.
    with pytest.raises(SingularDecoupling, match="crossed a singularity") as caught:
        simulate(two_link, FeedbackLinearization(two_link, frame="tip"), through_singularity, q0=q0)
    assert abs(caught.value.state[1]) < 0.1  # q2 near 0: the stretched arm
    # A tighter threshold stops it on the way in, before the crossing.
    strict = FeedbackLinearization(two_link, frame="tip", max_condition=30.0)
    with pytest.raises(SingularDecoupling, match="condition number") as caught:
        simulate(two_link, strict, through_singularity, q0=q0)
    assert caught.value.condition_number > 30.0
    assert 0.0 < caught.value.state[1] < 0.05


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_joint_fl_on_example_robot_data_arms(name, request):
    robot = request.getfixturevalue(name)
    middle = (robot.model.lowerPositionLimit + robot.model.upperPositionLimit) / 2
    span = np.minimum(robot.model.upperPositionLimit - robot.model.lowerPositionLimit, 2.0)
    quintic = Quintic(middle - 0.1 * span, middle + 0.1 * span, 2.0)
    results = simulate(robot, FeedbackLinearization(robot), quintic, evaluation="continuous")
    assert max(results.metrics.max_abs_error) <= 1e-4


def test_symbolic_ctc_equals_numeric_ctc(ur5):
    symbolic, numeric = SymbolicComputedTorque(ur5), ComputedTorque(ur5)
    rng = np.random.default_rng(13)
    for _ in range(100):
        q, v, qd, vd, ad = rng.uniform(-2, 2, (5, 6))
        np.testing.assert_allclose(
            symbolic.compute(q, v, qd, vd, ad),
            numeric.compute(q, v, qd, vd, ad),
            rtol=1e-10,
            atol=1e-10,
        )


def test_fl_bad_input(two_link, ur5):
    with pytest.raises(InvalidArgument, match="as many outputs as joints"):
        FeedbackLinearization(ur5, frame="tool0", axes=[0, 1, 2])
    with pytest.raises(InvalidArgument, match="unknown frame 'hand'; valid frames are"):
        FeedbackLinearization(two_link, frame="hand")
    with pytest.raises(InvalidArgument, match="axes must be distinct"):
        FeedbackLinearization(two_link, frame="tip", axes=[0, 0])
    with pytest.raises(InvalidArgument, match="give q0"):
        simulate(
            two_link,
            FeedbackLinearization(two_link, frame="tip"),
            Quintic([2.0, 0.5], [2.0, 0.6], 1.0),
        )
    with pytest.raises(InvalidArgument, match="wrong dimension"):
        FeedbackLinearization(two_link, Gains.from_natural_frequency(3))
