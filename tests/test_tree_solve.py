"""Forward dynamics by the tree's LTDL factorisation against Pinocchio's ABA and numpy.

``fbl_pin.symbolic.tree_solve.solve_tree_inertia`` solves M x = b along the kinematic
tree (Featherstone's M = Lᵀ D L); ``SymbolicDynamics.factorised_forward_dynamics`` uses it
on Pinocchio's CRBA and nonlinear effects. The specialised compiled loop takes it instead
of ABA where it has fewer instructions (``tests/test_compiled_fast.py``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import fbl_pin as fp
from fbl_pin.exceptions import InvalidArgument
from fbl_pin.symbolic import symbolic_dynamics
from fbl_pin.symbolic.tree_solve import solve_tree_inertia

#: Panda as example-robot-data gives it: seven joints in a chain, then the hand's two
#: fingers, both children of joint 7 (coordinate 6).
PANDA_PARENTS = (-1, 0, 1, 2, 3, 4, 5, 6, 6)


def _related(parents, i, j) -> bool:
    """Whether one of coordinates i and j is an ancestor of the other (or they are one)."""

    def chain(k):
        while k >= 0:
            yield k
            k = parents[k]

    return i in chain(j) or j in chain(i)


def _tree_inertia(parents, seed: int) -> np.ndarray:
    """A well-conditioned SPD matrix with the tree's pattern (zeros between branches)."""
    rng = np.random.default_rng(seed)
    n = len(parents)
    # Lᵀ D L with L on the tree's pattern: SPD, and exactly zero between branches.
    lower = np.eye(n)
    for i in range(n):
        for j in range(i):
            if _related(parents, i, j):
                lower[i, j] = rng.uniform(-0.5, 0.5)
    return lower.T @ np.diag(rng.uniform(0.5, 2.0, n)) @ lower


@pytest.mark.parametrize("parents", [PANDA_PARENTS, (-1, 0, 1, 2, 3, 4), (-1, -1, 1, 0)])
def test_tree_solve_equals_a_dense_solve(parents):
    for seed in range(5):
        inertia = _tree_inertia(parents, seed)
        rhs = np.random.default_rng(100 + seed).normal(size=len(parents))
        x = np.array(solve_tree_inertia(ca.DM(inertia), ca.DM(rhs), parents)).ravel()
        expected = np.linalg.solve(inertia, rhs)
        # both are backward stable; with cond(M) < 1e3 here, they agree to ~1e-13
        assert np.abs(x - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max())


def test_tree_solve_reads_only_the_trees_pattern():
    # Entries between Panda's fingers (siblings) and the upper triangle are never read: NaN
    # there leaves the solution finite and equal to the one with the true zeros.
    inertia = _tree_inertia(PANDA_PARENTS, 0)
    poisoned = inertia.copy()
    poisoned[8, 7] = np.nan
    poisoned[np.triu_indices(9, 1)] = np.nan
    rhs = np.arange(1.0, 10.0)
    x = np.array(solve_tree_inertia(ca.DM(poisoned), ca.DM(rhs), PANDA_PARENTS)).ravel()
    assert np.all(np.isfinite(x))
    assert np.abs(x - np.linalg.solve(inertia, rhs)).max() <= 1e-12 * np.abs(x).max()
    # and on symbols, the graph holds no operation on a sibling entry: the two fingers'
    # coupling is not an input of the solution at all
    m = ca.SX.sym("M", 9, 9)
    solution = solve_tree_inertia(m, ca.SX.sym("b", 9), PANDA_PARENTS)
    assert not ca.depends_on(solution, m[8, 7]) and not ca.depends_on(solution, m[7, 8])


@pytest.mark.kernel
def test_symbolic_dynamics_carry_the_kinematic_tree(panda, ur5):
    assert symbolic_dynamics(panda.model).parents == PANDA_PARENTS
    assert symbolic_dynamics(ur5.model).parents == (-1, 0, 1, 2, 3, 4)
    # two chains on the root, the second forking: joint order is Pinocchio's
    model = pin.Model()
    axis = pin.JointModelRZ()
    placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3]))
    first = model.addJoint(0, axis, placement, "a1")
    model.addJoint(first, axis, placement, "a2")
    second = model.addJoint(0, axis, placement, "b1")
    model.addJoint(second, axis, placement, "b2")
    model.addJoint(second, axis, placement, "b3")
    for joint in range(1, model.njoints):
        model.appendBodyToJoint(joint, pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.3), pin.SE3.Identity())
    assert symbolic_dynamics(model).parents == (-1, 0, -1, 2, 2)


@pytest.mark.kernel
@pytest.mark.parametrize("robot_name", ["two_link", "ur5", "panda", "kinova"])
def test_factorised_forward_dynamics_equals_pinocchios_aba(robot_name, request):
    robot = (
        request.getfixturevalue(robot_name)
        if robot_name != "kinova"
        else fp.load_robot("kinova")  # continuous joints: (cos, sin) in Pinocchio's q
    )
    model, data = robot.model, robot.model.createData()
    dynamics = symbolic_dynamics(model)
    n = model.nv
    q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
    params = ca.SX.sym("params", dynamics.params.shape[0])
    function = ca.Function(
        "fd", [q, v, tau, params], [dynamics.factorised_forward_dynamics(q, v, tau, params)]
    )
    rng = np.random.default_rng(0)
    for _ in range(10):
        angles, velocities, efforts = rng.uniform(-1, 1, (3, n))
        expected = pin.aba(model, data, robot.configuration(angles), velocities, efforts)
        got = np.array(function(angles, velocities, efforts, dynamics.params)).ravel()
        # two algorithms for one quantity in double precision: rounding, amplified by at
        # most cond(M) (<= 1611 on these states, kinova's: 4e-13); measured <= 4.1e-15
        assert np.abs(got - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max())


def test_tree_solve_refuses_mismatched_inputs():
    with pytest.raises(InvalidArgument, match=r"inertia must be 3 x 3 and rhs 3 x 1"):
        solve_tree_inertia(ca.DM.eye(2), ca.DM.ones(3), (-1, 0, 1))
    with pytest.raises(InvalidArgument, match=r"inertia must be 2 x 2 and rhs 2 x 1.*3 x 1"):
        solve_tree_inertia(ca.DM.eye(2), ca.DM.ones(3), (-1, 0))
    with pytest.raises(InvalidArgument, match=r"parent before it.*\[-1, 2, 0\]"):
        solve_tree_inertia(ca.DM.eye(3), ca.DM.ones(3), (-1, 2, 0))
