"""Closed-loop simulation: the foundation issue's numbers, events, divergence, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from fbl_pin import (
    PD,
    ComputedTorque,
    Gains,
    InvalidArgument,
    MassChange,
    PlantChange,
    Quintic,
    SimulationDiverged,
    TorqueDisturbance,
    simulate,
)


def test_ctc_continuous_is_exact(two_link, thesis_quintic):
    # Exact model, controller at every RK4 stage: ë + K_v ė + K_p e = 0 holds exactly with
    # e(0) = 0, so only RK4 truncation (O(dt^4) per unit time) and round-off remain.
    results = simulate(two_link, ComputedTorque(two_link), thesis_quintic, evaluation="continuous")
    assert max(results.metrics.max_abs_error) <= 1e-6


def test_ctc_sampled_error_is_set_by_sampling(two_link, thesis_quintic):
    # With zero-order hold the torque lags by up to one sample: the error is O(dt) and
    # falls as the gains rise (the loop rejects the hold's disturbance more strongly).
    default = simulate(two_link, ComputedTorque(two_link), thesis_quintic)
    fast = simulate(
        two_link, ComputedTorque(two_link, Gains.from_natural_frequency(2, 50.0)), thesis_quintic
    )
    half_dt = simulate(two_link, ComputedTorque(two_link), thesis_quintic, dt=5e-4)
    worst, worst_fast, worst_half = (max(r.metrics.max_abs_error) for r in (default, fast, half_dt))
    assert 1e-6 < worst < 2e-4  # measured 1.10e-4 (joint 2): thesis "1e-5 to 1e-6" order
    assert worst_fast <= 1e-5  # measured 4.8e-6 at ω_n = 50 rad/s
    assert 1.8 < worst / worst_half < 2.2  # first order in dt


def test_pd_alone_is_clearly_worse(two_link, thesis_quintic):
    ctc = simulate(two_link, ComputedTorque(two_link), thesis_quintic)
    pd = simulate(two_link, PD(two_link), thesis_quintic)
    pd_gravity = simulate(two_link, PD(two_link, gravity_compensation=True), thesis_quintic)
    # Measured: PD 1.47 rad, PD + gravity 0.39 rad against CTC 1.1e-4 rad.
    assert min(pd.metrics.max_abs_error) > 0.5
    assert max(pd_gravity.metrics.max_abs_error) > 1e3 * max(ctc.metrics.max_abs_error)


def test_thesis_mass_change_with_nominal_ctc(two_link, thesis_quintic):
    exact = simulate(two_link, ComputedTorque(two_link), thesis_quintic)
    changed = simulate(
        two_link, ComputedTorque(two_link), thesis_quintic, events=[MassChange(0.0, [2.5, 1.0])]
    )
    peak, exact_peak = (
        np.array(changed.metrics.max_abs_error),
        np.array(exact.metrics.max_abs_error),
    )
    # Orders of magnitude over the exact model, but bounded: the outer PD loop keeps the
    # model error's effect at (M̂ − M)q̈ / K_p ~ 0.1 rad (thesis: 0.027 and 0.09 rad).
    assert np.all(peak > 100 * exact_peak)
    assert np.all(peak < 0.2)
    assert 0.01 < peak[0] < 0.06 and 0.05 < peak[1] < 0.15
    # Link 2 peaks mid-move (thesis: 0.6 s) and settles near 0.065 rad (thesis: 0.065).
    assert 0.4 < changed.metrics.peak_time[1] < 0.8
    assert abs(changed.metrics.final_error[1] - 0.065) < 0.01


def test_mass_change_at_a_set_time_only_acts_afterwards(two_link, thesis_quintic):
    exact = simulate(two_link, ComputedTorque(two_link), thesis_quintic)
    late = simulate(
        two_link, ComputedTorque(two_link), thesis_quintic, events=[MassChange(1.0, [2.5, 1.0])]
    )
    before = late.time < 1.0
    np.testing.assert_array_equal(late.q[before], exact.q[before])
    assert max(late.metrics_between(1.0).max_abs_error) > 100 * max(exact.metrics.max_abs_error)


def test_payload_event_equals_mass_change(two_link, thesis_quintic):
    via_payload = simulate(
        two_link,
        ComputedTorque(two_link),
        thesis_quintic,
        events=[PlantChange(0.5, two_link.with_payload(1.0, "tip"))],
    )
    via_masses = simulate(
        two_link, ComputedTorque(two_link), thesis_quintic, events=[MassChange(0.5, [2.0, 4.0])]
    )
    np.testing.assert_allclose(via_payload.q, via_masses.q, atol=1e-12)


def test_rk45_agrees_with_rk4(two_link, thesis_quintic):
    # Both integrate the same ZOH closed loop; RK4 at h = 1 ms has local error ~1e-13 here.
    duration = 0.5
    rk4 = simulate(two_link, ComputedTorque(two_link), thesis_quintic, duration)
    rk45 = simulate(two_link, ComputedTorque(two_link), thesis_quintic, duration, integrator="rk45")
    np.testing.assert_allclose(rk45.q, rk4.q, atol=1e-9)


def test_substeps_refine_the_integration(two_link, thesis_quintic):
    # RK4's global error goes as h⁴: with a 10 ms sample, 4 substeps cut the error against
    # a 16-substep reference by ~4⁴ = 256 (more than 50 asserted); it is tiny but not zero.
    runs = {
        m: simulate(two_link, ComputedTorque(two_link), thesis_quintic, 0.5, dt=1e-2, substeps=m)
        for m in (1, 4, 16)
    }
    one, four = (np.abs(runs[m].q - runs[16].q).max() for m in (1, 4))
    assert 0.0 < one < 1e-6
    assert four < one / 50


def test_torque_disturbance_is_rejected(two_link, thesis_quintic):
    # A 10 N m step on joint 1 during 0.5 s: CTC sees it as an acceleration error
    # δ = M⁻¹ τ_d, and its critically damped PD loop (ω_n = 10 rad/s, 96 % settled after
    # 0.5 s) holds the deviation near δ / K_p.
    tau_d = np.array([10.0, 0.0])
    disturbed = simulate(
        two_link,
        ComputedTorque(two_link),
        thesis_quintic,
        events=[TorqueDisturbance(0.5, 1.0, tau_d)],
    )
    error = np.abs(disturbed.error)
    assert error[disturbed.time < 0.5].max() < 1e-4
    at_end = disturbed.q[disturbed.time == 1.0][0]
    expected = np.abs(np.linalg.solve(two_link.mass_matrix(at_end), tau_d)) / 100.0
    peak = error[(disturbed.time > 0.5) & (disturbed.time <= 1.0)].max(axis=0)
    np.testing.assert_allclose(peak, expected, rtol=0.2)


def test_velocity_noise_is_seeded(two_link, thesis_quintic):
    runs = [
        simulate(
            two_link, ComputedTorque(two_link), thesis_quintic, 0.5, velocity_noise=0.01, seed=seed
        )
        for seed in (7, 7, 8)
    ]
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    assert not np.array_equal(runs[0].q, runs[2].q)
    with pytest.raises(InvalidArgument, match="explicit seed"):
        simulate(two_link, ComputedTorque(two_link), thesis_quintic, velocity_noise=0.01)


def test_torque_limit_saturates(two_link, thesis_quintic):
    results = simulate(
        two_link,
        PD(two_link, Gains.from_values(2, 1e4, 200)),
        thesis_quintic,
        0.5,
        torque_limit=[50.0, 30.0],
    )
    assert np.all(np.abs(results.tau) <= [50.0, 30.0])
    assert np.isclose(np.abs(results.tau[:, 0]).max(), 50.0)


def test_divergence_reports_time_and_state(two_link, thesis_quintic):
    # Huge gains with a 10 ms sample: the discrete loop is unstable (K_v·dt ≫ 2).
    unstable = ComputedTorque(two_link, Gains.from_values(2, 1e6, 1e4))
    with pytest.raises(SimulationDiverged, match="diverged at t = ") as caught:
        simulate(two_link, unstable, thesis_quintic, dt=1e-2)
    assert 0.0 < caught.value.time < 2.0
    assert caught.value.q.shape == (2,) and caught.value.v.shape == (2,)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_ctc_on_example_robot_data_arms(name, request):
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(4)
    middle = (robot.model.lowerPositionLimit + robot.model.upperPositionLimit) / 2
    span = np.minimum(robot.model.upperPositionLimit - robot.model.lowerPositionLimit, 2.0)
    start = middle - 0.1 * span
    goal = start + 0.2 * span * rng.uniform(0.5, 1.0, robot.nq)
    quintic = Quintic(start, goal, 2.0)
    continuous = simulate(robot, ComputedTorque(robot), quintic, evaluation="continuous")
    assert max(continuous.metrics.max_abs_error) <= 1e-6
    # Sampled with ZOH, the error is the sampling's (as on the two-link arm): measured
    # 2.9e-5 (UR5) and 1.9e-4 (Panda) at ω_n = 10 rad/s, 7.9e-6 and 5.3e-5 at ω_n = 20.
    default = simulate(robot, ComputedTorque(robot), quintic)
    stiffer = simulate(
        robot, ComputedTorque(robot, Gains.from_natural_frequency(robot.nq, 20.0)), quintic
    )
    assert max(default.metrics.max_abs_error) <= 3e-4
    assert max(stiffer.metrics.max_abs_error) <= 1e-4


def test_bad_simulation_input(two_link, thesis_quintic, ur5):
    ctc = ComputedTorque(two_link)
    with pytest.raises(InvalidArgument, match="dt must be positive"):
        simulate(two_link, ctc, thesis_quintic, dt=0.0)
    with pytest.raises(InvalidArgument, match="duration must be positive"):
        simulate(two_link, ctc, thesis_quintic, duration=-1.0)
    with pytest.raises(InvalidArgument, match="multiple of dt"):
        simulate(two_link, ctc, thesis_quintic, duration=1.0005, dt=1e-3)
    with pytest.raises(InvalidArgument, match="q0 has the wrong size; expected 2 instead of 3"):
        simulate(two_link, ctc, thesis_quintic, q0=[0, 0, 0])
    with pytest.raises(InvalidArgument, match="drives 6 joints"):
        simulate(two_link, ComputedTorque(ur5), thesis_quintic)
    with pytest.raises(InvalidArgument, match="trajectory has dimension 3"):
        simulate(two_link, ctc, Quintic([0, 0, 0], [1, 1, 1], 1.0))
    with pytest.raises(InvalidArgument, match="evaluation must be"):
        simulate(two_link, ctc, thesis_quintic, evaluation="magic")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgument, match="substeps must be a positive integer"):
        simulate(two_link, ctc, thesis_quintic, substeps=0)


def test_bad_gains():
    with pytest.raises(InvalidArgument, match="kp must be finite"):
        Gains.from_values(2, [np.nan, 1.0], 1.0)
    with pytest.raises(InvalidArgument, match="kv must be non-negative"):
        Gains.from_values(2, 1.0, -1.0)
    with pytest.raises(InvalidArgument, match="natural_frequency must be positive"):
        Gains.from_natural_frequency(2, 0.0)
    with pytest.raises(InvalidArgument, match="wrong size; expected 2 instead of 3"):
        Gains.from_natural_frequency(2, [1.0, 2.0, 3.0])


def test_gains_follow_thesis_3_26(two_link):
    gains = Gains.from_natural_frequency(2)
    np.testing.assert_array_equal(gains.kp, [100.0, 100.0])
    np.testing.assert_array_equal(gains.kv, [20.0, 20.0])
    with pytest.raises(InvalidArgument, match="wrong dimension; expected 2 instead of 3"):
        ComputedTorque(two_link, Gains.from_natural_frequency(3))
