"""Solving with a joint-space inertia matrix along the kinematic tree (Featherstone's LTDL).

A joint-space inertia matrix M of a kinematic tree has M[i, j] = 0 unless one of joints i
and j is an ancestor of the other. Featherstone's LTDL factorisation, M = Lᵀ D L with L
unit lower triangular (*Rigid Body Dynamics Algorithms*, 2008, §6.5), keeps exactly that
pattern: L[i, j] is non-zero only where joint j is an ancestor of joint i, so it fills in
nothing and a branch (Panda's two fingers, say) costs nothing in its sibling. It needs the
joints numbered so that a parent comes before its children, as Pinocchio numbers them.

This module is linear algebra only: M and the right-hand side come from Pinocchio's
algorithms (:class:`~fbl_pin.symbolic.SymbolicDynamics`). It works on CasADi symbols and
on numbers alike, one scalar operation per entry, so that on symbols the expression graph
has the tree's sparsity and nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

import casadi

from ..exceptions import InvalidArgument

#: CasADi symbols or numbers: the solution is of the inputs' kind.
Matrix = TypeVar("Matrix", casadi.SX, casadi.DM)


def solve_tree_inertia(inertia: Matrix, rhs: Matrix, parents: Sequence[int]) -> Matrix:
    """Solve ``inertia @ x = rhs`` by the LTDL factorisation along the tree ``parents``.

    Parameters
    ----------
    inertia : casadi.SX or casadi.DM, shape (n, n)
        A symmetric positive-definite joint-space inertia matrix [kg m², or kg for a
        prismatic joint]; only its lower triangle is read, and only where one joint is an
        ancestor of the other.
    rhs : casadi.SX or casadi.DM, shape (n,)
        Right-hand side, an effort [N m or N] (for forward dynamics, τ − h(q, v)).
    parents : sequence of int
        Parent coordinate of each coordinate (Featherstone's λ, counted from 0), ``-1`` for
        one on the root, each parent before its child
        (:attr:`fbl_pin.symbolic.SymbolicDynamics.parents`).

    Returns
    -------
    casadi.SX or casadi.DM, shape (n,)
        ``x`` (for forward dynamics, the accelerations [rad/s² or m/s²]).

    Raises
    ------
    InvalidArgument
        If the shapes disagree or a parent does not come before its child.
    """
    n = len(parents)
    if inertia.shape != (n, n) or rhs.shape != (n, 1):
        raise InvalidArgument(
            f"inertia must be {n} x {n} and rhs {n} x 1 for {n} coordinates (one per entry "
            f"of parents); got {inertia.shape[0]} x {inertia.shape[1]} and "
            f"{rhs.shape[0]} x {rhs.shape[1]}"
        )
    if any(not -1 <= parent < child for child, parent in enumerate(parents)):
        raise InvalidArgument(
            f"parents must give each coordinate a parent before it (or -1 for the root), as "
            f"Pinocchio numbers joints; got {list(parents)}"
        )

    def ancestors(coordinate: int) -> list[int]:
        chain: list[int] = []
        parent = parents[coordinate]
        while parent >= 0:
            chain.append(parent)
            parent = parents[parent]
        return chain

    chains: list[list[int]] = [ancestors(coordinate) for coordinate in range(n)]
    # Lower triangle, on the tree's pattern only: after the loop, the diagonal holds D and
    # entry (i, j), j an ancestor of i, holds L[i, j].
    factor: dict[tuple[int, int], Matrix] = {
        (row, column): inertia[row, column] for row in range(n) for column in [row] + chains[row]
    }
    # One division per coordinate: its pivot's reciprocal, by which the rest multiply.
    reciprocal: dict[int, Matrix] = {}
    for k in reversed(range(n)):
        reciprocal[k] = 1 / factor[k, k]
        for i in chains[k]:
            ratio = factor[k, i] * reciprocal[k]
            for j in [i] + chains[i]:
                factor[i, j] = factor[i, j] - ratio * factor[k, j]
            factor[k, i] = ratio
    x = [rhs[i] for i in range(n)]
    for i in reversed(range(n)):  # Lᵀ y = rhs, from the leaves to the root
        for j in chains[i]:
            x[j] = x[j] - factor[i, j] * x[i]
    x = [x[i] * reciprocal[i] for i in range(n)]  # D z = y
    for i in range(n):  # L x = z, from the root to the leaves
        for j in reversed(chains[i]):  # the parent's x, ready last, subtracted last
            x[i] = x[i] - factor[i, j] * x[j]
    return casadi.vertcat(*x)
