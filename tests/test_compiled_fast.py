"""The compiled loop specialised to fixed inertias equals the parameterised one.

``CompiledClosedLoop(..., fixed_params=True)`` folds the plant's and the controller's
inertial parameters into the generated C (CSE, ``-Os -march=native``, fused multiply-adds,
the plant's joint placements without rounding residues): the same arithmetic on the same
numbers except that products of constants are done once at generation time and a product
and a sum may round once, so the two loops differ by rounding only.
:func:`fbl_pin.simulate_compiled` takes it when no event changes the inertias and keeps the
parameterised loop (inertias as inputs) otherwise.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import fbl_pin as fp
from fbl_pin.exceptions import InvalidArgument
from fbl_pin.sim import CompiledClosedLoop
from fbl_pin.sim.compiled_loop import (
    FAST_LOOP_FLAGS,
    LOOP_FLAGS,
    _exact_placements,
    _forward_dynamics,
    _loops,
    _rk4_step,
)
from fbl_pin.symbolic import dynamic_parameters, symbolic_dynamics

pytestmark = pytest.mark.codegen

# Folding a constant product (m * c, say) rounds once instead of at every evaluation, and
# so does a fused multiply-add: a relative ~1e-16 per operation, which the stable tracking
# loop does not amplify (measured <= 2e-13 rad, rad/s and <= 1e-12 relative in the torque
# over 0.5 s on the three arms).
TOLERANCE = 1e-12


def _reference(n: int, samples: int = 500, dt: float = 1e-3) -> list[np.ndarray]:
    trajectory = fp.Quintic(np.zeros(n), np.full(n, 0.5), samples * dt)
    return list(trajectory.sample(np.arange(samples + 1) * dt))


def _assert_equal_runs(a, b) -> None:
    assert a.status == b.status == 0 and a.last == b.last
    for field in ("q", "v", "y"):
        assert np.abs(getattr(a, field) - getattr(b, field)).max() <= TOLERANCE, field
    assert np.abs(a.tau - b.tau).max() <= TOLERANCE * max(1.0, np.abs(b.tau).max())


@pytest.mark.parametrize("robot_name", ["two_link", "ur5", "panda", "kinova"])
def test_specialised_loop_equals_generic_loop(robot_name, request):
    # kinova: continuous joints, and CRBA + LTDL called at the stages (2090 instructions)
    robot = (
        fp.load_robot("kinova") if robot_name == "kinova" else request.getfixturevalue(robot_name)
    )
    controller = fp.ComputedTorque(robot)
    fixed = CompiledClosedLoop(controller, robot, fixed_params=True)
    generic = CompiledClosedLoop(controller, robot)
    assert fixed.flags == FAST_LOOP_FLAGS and generic.flags == LOOP_FLAGS
    # UR5's and kinova's specialised plants are CRBA + LTDL: two algorithms, one history
    assert generic.forward_dynamics_algorithm == "aba"
    factorised = robot_name in ("ur5", "kinova")
    assert fixed.forward_dynamics_algorithm == ("crba_ltdl" if factorised else "aba")
    assert fixed.library != generic.library
    n = robot.nq
    q0, v0 = np.full(n, 0.05), np.zeros(n)  # off the reference: the feedback acts
    a = fixed.run(q0, v0, *_reference(n), 1e-3, substeps=2)
    b = generic.run(q0, v0, *_reference(n), 1e-3, substeps=2)
    _assert_equal_runs(a, b)
    # the run moved: 0.5 rad on every joint, tracked from a 0.05 rad error
    assert np.abs(a.q[-1] - 0.5).max() < 0.05


def test_specialised_loop_refuses_other_inertias(two_link):
    loop = CompiledClosedLoop(fp.ComputedTorque(two_link), two_link, fixed_params=True)
    heavier = dynamic_parameters(two_link.with_masses([2.5, 1.0]).model)
    with pytest.raises(InvalidArgument, match="plant_params differ"):
        loop.run(np.zeros(2), np.zeros(2), *_reference(2), 1e-3, plant_params=heavier)
    with pytest.raises(InvalidArgument, match="controller_params differ"):
        loop.run(np.zeros(2), np.zeros(2), *_reference(2), 1e-3, controller_params=heavier)


def test_specialised_loop_is_keyed_by_the_inertias(two_link):
    """Another payload is another library, each equal to the generic loop on its plant."""
    controller = fp.ComputedTorque(two_link)
    heavier = two_link.with_masses([2.5, 1.0])
    nominal = CompiledClosedLoop(controller, two_link, fixed_params=True)
    other = CompiledClosedLoop(controller, heavier, fixed_params=True)
    assert nominal.library != other.library
    generic = CompiledClosedLoop(controller, two_link)
    run = other.run(np.zeros(2), np.zeros(2), *_reference(2), 1e-3, plant_params=None)
    expected = generic.run(
        np.zeros(2),
        np.zeros(2),
        *_reference(2),
        1e-3,
        plant_params=dynamic_parameters(heavier.model),
    )
    _assert_equal_runs(run, expected)
    # the model error of the heavier plant shows: not the nominal run
    nominal_run = nominal.run(np.zeros(2), np.zeros(2), *_reference(2), 1e-3)
    assert np.abs(run.q - nominal_run.q).max() > 1e-6


def test_simulate_compiled_specialises_without_mass_change(ur5):
    controller = fp.ComputedTorque(ur5)
    trajectory = fp.Quintic(np.zeros(6), np.full(6, 0.5), 0.5)
    fast = fp.simulate_compiled(ur5, controller, trajectory)
    assert [entry.loop.fixed_params for entry in _loops[controller]] == [True]
    generic = fp.simulate_compiled(ur5, controller, trajectory, specialise=False)
    assert sorted(entry.loop.fixed_params for entry in _loops[controller]) == [False, True]
    for field in ("q", "v", "y"):
        assert np.abs(getattr(fast, field) - getattr(generic, field)).max() <= TOLERANCE
    assert np.abs(fast.tau - generic.tau).max() <= TOLERANCE * np.abs(generic.tau).max()


@pytest.mark.parametrize("law", ["ctc", "adaptive"])
def test_mass_change_keeps_the_parameterised_loop(two_link, thesis_quintic, law):
    controller = fp.make_controller(law, two_link)
    events = [fp.MassChange(1.0, [2.5, 1.0])]  # two segments: the inertias are inputs
    compiled = fp.simulate_compiled(two_link, controller, thesis_quintic, events=events)
    assert [entry.loop.fixed_params for entry in _loops[controller]] == [False]
    python = fp.simulate(two_link, controller, thesis_quintic, events=events)
    # Pinocchio on SX in C vs numeric Pinocchio: rounding only (as tests/test_adaptive.py)
    assert np.abs(python.q - compiled.q).max() <= 1e-12
    assert np.abs(python.v - compiled.v).max() <= 1e-12
    assert np.abs(python.tau - compiled.tau).max() <= 1e-12 * np.abs(python.tau).max()
    # the change is felt: the run after it differs from one without it
    unchanged = fp.simulate_compiled(two_link, controller, thesis_quintic)
    assert np.abs(unchanged.q - compiled.q).max() > 1e-6


def test_stateful_law_specialised_equals_generic(two_link, thesis_quintic):
    controller = fp.make_controller("adaptive", two_link)
    fast = fp.simulate_compiled(two_link, controller, thesis_quintic)
    slow = fp.simulate_compiled(two_link, controller, thesis_quintic, specialise=False)
    for field in ("q", "v", "y"):
        assert np.abs(getattr(fast, field) - getattr(slow, field)).max() <= TOLERANCE
    assert np.abs(fast.tau - slow.tau).max() <= TOLERANCE * np.abs(slow.tau).max()
    # the estimates (the law's state) are the same too
    assert np.allclose(
        fast.info["controller_state"], slow.info["controller_state"], rtol=0, atol=TOLERANCE
    )


def test_specialise_must_be_a_bool(two_link, thesis_quintic):
    with pytest.raises(InvalidArgument, match="specialise must be True or False"):
        fp.simulate_compiled(
            two_link, fp.ComputedTorque(two_link), thesis_quintic, specialise="yes"
        )


def test_specialised_step_takes_the_cheaper_forward_dynamics(two_link, ur5, panda):
    # The specialised loop's forward dynamics are whichever of ABA and CRBA + LTDL has
    # fewer instructions with the inertias folded: UR5's diagonal link inertias make the
    # factorisation a quarter cheaper (measured 984 against 1344); two_link (2 joints: 62
    # against 88) and Panda (its two finger branches: 2485 against 2658; 2108 against
    # 2069 with them locked) stay ABA. The parameterised loop, the reference, is ABA.
    chosen = {}
    for robot in (two_link, ur5, panda):
        model = _exact_placements(robot.model)
        chosen[robot.name] = _forward_dynamics(model, dynamic_parameters(model))
        assert _forward_dynamics(model, None).name() == "aba"
    assert {name: f.name() for name, f in chosen.items()} == {
        "two_link": "aba",
        "ur5": "crba_ltdl",
        "panda": "aba",
    }
    assert chosen["ur5"].n_instructions() <= 0.75 * _aba_instructions(ur5.model)
    # UR5's step inlines it at the four RK4 stages (one SX graph); Panda's calls it
    assert _rk4_step(chosen["ur5"], True).is_a("SXFunction")
    assert not _rk4_step(chosen["panda"], True).is_a("SXFunction")


def _aba_instructions(model) -> int:
    """SX instructions of the model's ABA with its inertias folded, as the specialised step."""
    dynamics = symbolic_dynamics(model)
    q, v, tau = (ca.SX.sym(name, model.nq) for name in ("q", "v", "tau"))
    a = dynamics.aba(q, v, tau, ca.SX(ca.DM(dynamic_parameters(model))))
    return ca.Function("aba", [q, v, tau], [a], {"cse": True}).n_instructions()


def test_exact_placements_remove_only_rounding_residues(panda, ur5):
    exact = _exact_placements(panda.model)
    changes = []
    for joint in range(panda.model.njoints):
        before, after = panda.model.jointPlacements[joint], exact.jointPlacements[joint]
        assert np.array_equal(before.translation, after.translation)
        if not np.array_equal(before.rotation, after.rotation):
            changes.append(np.abs(before.rotation - after.rotation).max())
            # a quarter-turn rotation: a signed permutation matrix, exactly
            assert set(np.abs(after.rotation).ravel()) == {0.0, 1.0}
            assert np.array_equal(np.abs(after.rotation).sum(axis=0), np.ones(3))
    # Panda's URDF rounds π/2 in the rpy of joints 2-7: their rotations were 2.2e-16 (an
    # ulp of 1) off the quarter turns, below the resolution of the URDF's digits
    assert len(changes) == 6
    assert max(changes) <= 2 * np.finfo(float).eps
    # the model's dynamics are the same to rounding: ABA on seeded states
    rng = np.random.default_rng(0)
    data, exact_data = panda.model.createData(), exact.createData()
    for _ in range(5):
        q, v, tau = rng.uniform(-1, 1, (3, panda.nq))
        a = pin.aba(panda.model, data, q, v, tau)
        b = pin.aba(exact, exact_data, q, v, tau)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max())
    # and the folded ABA is a fifth smaller (measured 3174 -> 2485 instructions)
    assert _aba_instructions(exact) <= 0.8 * _aba_instructions(panda.model)
    # UR5's rotations by 1.570796325 rad (4.9e-12 off the quarter turn) are its model, and
    # so are SO-101's general rotations with entries of 1e-15: both kept
    assert _exact_placements(ur5.model) is ur5.model
    so101 = fp.load_robot("so101")
    assert _exact_placements(so101.model) is so101.model
