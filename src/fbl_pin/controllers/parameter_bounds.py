"""Physically consistent bounds on inertial-parameter estimates, and the projection onto them.

An adaptive law's estimate θ̂ (10 parameters per body, the order of
:func:`~fbl_pin.symbolic.dynamic_parameters`) is projected after every update, in two
steps, both closed form and written on CasADi symbols so that the Python law, the compiled
loop and generated C project identically:

1. **Box:** each parameter is clipped to [lower, upper]. The mass's lower bound is
   positive, so the estimated mass stays positive. With a diagonal adaptation gain Γ this
   is the exact projection in the Γ⁻¹ metric of the Slotine-Li Lyapunov function (it never
   increases the parameter error when the true θ lies in the box).
2. **Pseudo-inertia:** each body's 4 x 4 pseudo-inertia
   J = [[½ tr(Ī) 1 − Ī, m c], [(m c)ᵀ, m]] (Ī the rotational inertia about the joint
   frame's origin) must be positive semidefinite for a physically realisable mass
   distribution (Wensing, Kim, Slotine 2017: it is then the second moment of a positive
   density). Its eigenvalues are computed by cyclic Jacobi sweeps (8 sweeps, unrolled: far
   beyond the 3-4 a 4 x 4 matrix needs to reach machine precision), and the negative ones
   are lifted to zero: J ← J + V max(−Λ, 0) Vᵀ, the nearest PSD matrix in the Frobenius
   norm. This adds a PSD matrix, so the mass (J₄₄) can only grow and stays positive; a
   J that is already PSD changes by rounding only (eigenvalues that are zero, as for point
   masses, come out of the sweeps as ±1e-16).

The order matters: the estimate is always physically consistent (step 2 comes last) and
its mass positive; the lift may carry a parameter past its box by the amount it lifts
(the next sample's box step clips it again), so the projection is not idempotent for
estimates far outside the consistent set. Near the consistent set (small adaptation steps)
the two steps rarely act at once.

Why not a box alone: the set of consistent parameters is a convex cone, and a box lies
inside it only if its 2¹⁰ corners do; for point masses (the thesis's arm) the nominal J has
rank 1, so no box of non-zero width around it is consistent. Step 2 makes any box safe.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_vector
from ..exceptions import InvalidArgument
from ..symbolic.dynamics import PARAMETERS_PER_BODY

#: Cyclic Jacobi sweeps of the 4 x 4 pseudo-inertia (see the module notes).
JACOBI_SWEEPS = 8


def pseudo_inertia(body: NDArray[np.float64] | ca.SX) -> list[list[Any]]:
    """The 4 x 4 pseudo-inertia of one body's ten parameters, as nested lists (rows)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (body[i] for i in range(PARAMETERS_PER_BODY))
    half_trace = 0.5 * (ixx + iyy + izz)
    return [
        [half_trace - ixx, -ixy, -ixz, hx],
        [-ixy, half_trace - iyy, -iyz, hy],
        [-ixz, -iyz, half_trace - izz, hz],
        [hx, hy, hz, m],
    ]


def _parameters(j: ca.SX) -> list[ca.SX]:
    """The ten parameters of a pseudo-inertia (the inverse of :func:`pseudo_inertia`)."""
    trace = j[0, 0] + j[1, 1] + j[2, 2]  # tr Σ = ½ tr Ī
    return [
        j[3, 3],
        j[0, 3],
        j[1, 3],
        j[2, 3],
        trace - j[0, 0],
        -j[0, 1],
        trace - j[1, 1],
        -j[0, 2],
        -j[1, 2],
        trace - j[2, 2],
    ]


def _psd_correction(j: ca.SX) -> ca.SX:
    """J + V max(−Λ, 0) Vᵀ for the symmetric 4 x 4 ``j`` (cyclic Jacobi, unrolled)."""
    a = j
    vectors = ca.SX.eye(4)
    for _ in range(JACOBI_SWEEPS):
        for p, r in combinations(range(4), 2):
            apr = a[p, r]
            rotate = apr != 0
            safe = ca.if_else(rotate, apr, 1.0)
            zeta = (a[r, r] - a[p, p]) / (2.0 * safe)
            t = ca.if_else(zeta >= 0, 1.0, -1.0) / (ca.fabs(zeta) + ca.sqrt(1.0 + zeta * zeta))
            t = ca.if_else(rotate, t, 0.0)
            c = 1.0 / ca.sqrt(1.0 + t * t)
            s = t * c
            rotation = ca.SX.eye(4)
            rotation[p, p], rotation[r, r] = c, c
            rotation[p, r], rotation[r, p] = s, -s
            a = rotation.T @ a @ rotation
            vectors = vectors @ rotation
    lift = ca.fmax(-ca.diag(a), 0.0)
    return j + vectors @ ca.diag(lift) @ vectors.T


@dataclass(frozen=True)
class ParameterBounds:
    """Box bounds on the inertial parameters, checked against the nominal ones.

    Attributes
    ----------
    lower, upper : numpy.ndarray, shape (10 nbodies,)
        Bounds of each parameter (SI units: kg, kg m, kg m²).
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    @classmethod
    def around(
        cls, nominal: ArrayLike, relative: float = 1.0, min_mass_fraction: float = 0.05
    ) -> ParameterBounds:
        """Bounds of ±``relative`` of each body's scale around the nominal parameters.

        Per body, the mass may range over [max(1 − relative, min_mass_fraction) m,
        (1 + relative) m], each first moment over ± relative · ``max(|m c|, m · 0.01 m)``,
        each inertia entry over ± relative · ``max(largest |Ī| entry, m · (0.01 m)²)``:
        parameters that are zero at the nominal (off-diagonal inertia, out-of-plane
        moments) may still move.

        Raises
        ------
        InvalidArgument
            If a body's nominal mass is not positive (no box with a positive lower mass
            contains it: pass bounds explicitly) or ``relative`` is not positive.
        """
        theta = check_vector("nominal", nominal)
        if theta.size % PARAMETERS_PER_BODY or theta.size == 0:
            raise InvalidArgument(
                f"nominal has {theta.size} entries; expected 10 per body (a positive multiple)"
            )
        if not (np.isfinite(relative) and relative > 0):
            raise InvalidArgument(f"relative must be positive; got {relative!r}")
        lower, upper = theta.copy(), theta.copy()
        for b in range(theta.size // PARAMETERS_PER_BODY):
            block = slice(PARAMETERS_PER_BODY * b, PARAMETERS_PER_BODY * (b + 1))
            body = theta[block]
            mass = body[0]
            if not mass > 0:
                raise InvalidArgument(
                    f"body {b + 1} has nominal mass {mass} kg; the adaptive laws need a "
                    "positive mass per body (pass bounds= explicitly with a positive lower "
                    "mass and a model whose masses lie inside)"
                )
            moment = relative * max(np.abs(body[1:4]).max(), 0.01 * mass)
            inertia = relative * max(np.abs(body[4:]).max(), 1e-4 * mass)
            width = np.array([0.0, *[moment] * 3, *[inertia] * 6])
            lower[block] = body - width
            upper[block] = body + width
            lower[block.start] = max(1.0 - relative, min_mass_fraction) * mass
            upper[block.start] = (1.0 + relative) * mass
        return cls(lower, upper)

    def check(self, nominal: NDArray[np.float64]) -> ParameterBounds:
        """``self`` after checking it against the nominal parameters.

        Raises
        ------
        InvalidArgument
            If the sizes differ, a bound is not finite, lower > upper, a lower mass bound
            is not positive, or the nominal parameters lie outside the box.
        """
        n = nominal.size
        lower = check_vector("bounds.lower", self.lower, n)
        upper = check_vector("bounds.upper", self.upper, n)
        if np.any(lower > upper):
            index = int(np.flatnonzero(lower > upper)[0])
            raise InvalidArgument(
                f"bounds.lower[{index}] = {lower[index]} exceeds bounds.upper[{index}] = "
                f"{upper[index]}"
            )
        masses = lower[::PARAMETERS_PER_BODY]
        if np.any(masses <= 0):
            body = int(np.flatnonzero(masses <= 0)[0]) + 1
            raise InvalidArgument(
                f"bounds.lower allows a non-positive mass for body {body} "
                f"({masses[body - 1]} kg); the lower mass bound must be positive"
            )
        outside = np.flatnonzero((nominal < lower) | (nominal > upper))
        if outside.size:
            i = int(outside[0])
            raise InvalidArgument(
                f"the bounds exclude the nominal parameters: parameter {i} (body "
                f"{i // PARAMETERS_PER_BODY + 1}) is {nominal[i]}, outside "
                f"[{lower[i]}, {upper[i]}]; widen the bounds to contain the model"
            )
        return ParameterBounds(lower, upper)

    def projection(self, theta: ca.SX) -> ca.SX:
        """The projected estimate (box, then consistent pseudo-inertia) as an SX expression."""
        boxed = ca.fmin(ca.fmax(theta, ca.DM(self.lower)), ca.DM(self.upper))
        bodies = []
        for b in range(self.lower.size // PARAMETERS_PER_BODY):
            body = boxed[PARAMETERS_PER_BODY * b : PARAMETERS_PER_BODY * (b + 1)]
            j = ca.SX(4, 4)
            for row, values in enumerate(pseudo_inertia(body)):
                for column, value in enumerate(values):
                    j[row, column] = value
            bodies.append(ca.vertcat(*_parameters(_psd_correction(j))))
        return ca.vertcat(*bodies)

    def projection_function(self) -> ca.Function:
        """``project(theta) -> theta_projected`` as a named CasADi Function."""
        theta = ca.SX.sym("theta", self.lower.size)
        return ca.Function(
            "project", [theta], [self.projection(theta)], ["theta"], ["theta_projected"]
        )


def minimum_pseudo_inertia_eigenvalue(theta: NDArray[np.float64]) -> float:
    """Smallest eigenvalue over the bodies' pseudo-inertias (≥ 0: physically consistent)."""
    values = []
    for b in range(theta.size // PARAMETERS_PER_BODY):
        body = theta[PARAMETERS_PER_BODY * b : PARAMETERS_PER_BODY * (b + 1)]
        values.append(np.linalg.eigvalsh(np.array(pseudo_inertia(body), dtype=float)).min())
    return float(min(values))
