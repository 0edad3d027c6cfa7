"""Feature layouts and per-joint input selection of the neural controllers (thesis §3.5)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import casadi
import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidArgument

InputSelection = Literal["thesis", "all"]


def _check_joints(n_joints: int) -> int:
    if not isinstance(n_joints, int) or isinstance(n_joints, bool) or n_joints < 1:
        raise InvalidArgument(f"n_joints must be a positive integer; got {n_joints!r}")
    return n_joints


def joint_feature_names(
    n_joints: int, blocks: tuple[str, ...] = ("q", "dq", "ddq")
) -> tuple[str, ...]:
    """Names of a feature vector made of per-joint blocks, e.g. ``q1 q2 dq1 dq2 ddq1 ddq2``.

    Parameters
    ----------
    n_joints : int
        Number of joints ``n``.
    blocks : tuple of str, optional
        Block prefixes in feature order. The NCTC layout is ``("q", "dq", "ddq")``
        (positions [rad], velocities [rad/s], accelerations [rad/s²]); the NFL layout of
        thesis §4.5 is ``("q", "dq", "v")``.

    Returns
    -------
    tuple of str
        ``len(blocks) * n_joints`` names, joints numbered from 1 as in the thesis.
    """
    _check_joints(n_joints)
    return tuple(f"{block}{joint + 1}" for block in blocks for joint in range(n_joints))


def nctc_input_indices(
    n_joints: int, selection: InputSelection = "thesis"
) -> tuple[tuple[int, ...], ...]:
    """Features seen by each joint's sub-network, for the layout ``[q (n), q̇ (n), q̈ (n)]``.

    With ``selection="thesis"`` every joint's network sees all positions and all
    accelerations, and every velocity except the last joint's own velocity q̇_n in the
    last joint's network. For ``n = 2`` this is exactly the thesis (eq. 3.21-3.22): link 1
    sees ``q1 q2 q̇1 q̇2 q̈1 q̈2``, link 2 sees ``q1 q2 q̇1 q̈1 q̈2``.

    Why this generalisation: in ``τ_i = Σ_j M_ij q̈_j + Σ_jk Γ_ijk q̇_j q̇_k + g_i`` the
    velocity q̇_i enters τ_i only through ``Γ_iik + Γ_iki = ∂M_ii/∂q_k``. For a serial chain
    of revolute joints ``M_ii`` depends only on the joints outboard of ``i``, so it is
    constant for the last joint and q̇_n drops out of τ_n, which is what the thesis uses.
    Every other velocity does appear in general: for a planar 3-link arm τ_2 contains
    ``-m3 l2 l3 sin(q3) (2 (q̇1 + q̇2) q̇3 + q̇3²)``, so a rule that also drops q̇_3 from
    joint 2 would remove a real dependency. Use ``selection="all"`` for arms where this
    structure does not hold (prismatic joints, coupled transmissions, friction in q̇_n).

    Parameters
    ----------
    n_joints : int
        Number of joints ``n``.
    selection : {"thesis", "all"}, optional
        "thesis" as above; "all" gives every network all ``3 n`` features.

    Returns
    -------
    tuple of tuple of int
        One sorted index tuple per joint, into the ``3 n`` features.
    """
    n = _check_joints(n_joints)
    everything = tuple(range(3 * n))
    if selection == "all":
        return tuple(everything for _ in range(n))
    if selection != "thesis":
        raise InvalidArgument(f"selection must be 'thesis' or 'all'; got {selection!r}")
    last_velocity = n + (n - 1)
    return tuple(
        everything if joint < n - 1 else tuple(i for i in everything if i != last_velocity)
        for joint in range(n)
    )


def check_continuous(
    continuous: Sequence[bool] | NDArray[np.bool_] | None, n_joints: int
) -> NDArray[np.intp]:
    """Indices of the continuous joints' angles in a joint vector (none when ``None``).

    Parameters
    ----------
    continuous : sequence of bool, optional
        Which of the ``n_joints`` joints are continuous
        (:attr:`fbl_pin.Robot.continuous_joints`).
    n_joints : int
        Number of joints the network drives.

    Raises
    ------
    InvalidArgument
        If ``continuous`` does not have one entry per joint.

    **Features of a continuous joint.** Its position feature ``q_i`` is the angle wrapped
    to (−π, π] (``atan2(sin q_i, cos q_i)``), and its error in the commanded acceleration
    is the wrapped difference (:meth:`fbl_pin.Robot.joint_error`). Why the wrapped angle
    rather than (cos, sin): the layouts above (n positions, one per joint, and the per-joint
    input selection of the thesis) stay as they are, a network trained on an arm with
    continuous joints has the same number of inputs, and the dynamics are 2π-periodic in the
    angle, so the wrap loses nothing but the unbounded range the network has not seen. The
    one discontinuity, at ±π, is where the two sides describe the same pose; a network is
    smooth there only if its training data covered both sides.
    """
    if continuous is None:
        return np.zeros(0, dtype=np.intp)
    mask = np.asarray(continuous, dtype=bool)
    if mask.shape != (_check_joints(n_joints),):
        raise InvalidArgument(
            f"continuous must say for each of the {n_joints} joints whether it is continuous "
            f"(Robot.continuous_joints); got {len(mask.ravel())} entries"
        )
    return np.flatnonzero(mask)


def wrap_positions(q: NDArray[np.float64], positions: NDArray[np.intp]) -> NDArray[np.float64]:
    """``q`` with the angles at ``positions`` wrapped to (−π, π] (``q`` itself if none)."""
    if positions.size == 0:
        return q
    wrapped = np.array(q, dtype=float)
    angles = wrapped[..., positions]
    wrapped[..., positions] = np.arctan2(np.sin(angles), np.cos(angles))
    return wrapped


def wrap_positions_sx(q: casadi.SX, positions: NDArray[np.intp]) -> casadi.SX:
    """:func:`wrap_positions` on CasADi symbols."""
    if positions.size == 0:
        return q
    chosen = set(int(i) for i in positions)
    return casadi.vertcat(
        *[
            casadi.atan2(casadi.sin(q[i]), casadi.cos(q[i])) if i in chosen else q[i]
            for i in range(q.shape[0])
        ]
    )
