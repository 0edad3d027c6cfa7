"""Symbolic dynamics: Pinocchio's algorithms on CasADi symbols, for any Pinocchio model.

The PyPI ``pin`` wheel has no ``pinocchio.casadi``; fbl_pin compiles, once per
installation, a small C++ kernel that instantiates Pinocchio on ``casadi::SX`` and hands
named ``casadi.Function`` objects to Python (see :mod:`fbl_pin.symbolic.kernel_build`
and :mod:`fbl_pin.symbolic.kernel_run`).

Examples
--------
>>> import pinocchio
>>> from fbl_pin.symbolic import symbolic_dynamics
>>> model = pinocchio.buildSampleModelManipulator()
>>> dynamics = symbolic_dynamics(model)  # doctest: +SKIP
>>> zero = [0.0] * model.nv
>>> tau = dynamics.rnea(zero, zero, zero, dynamics.params)  # gravity effort  # doctest: +SKIP
"""

from .dynamics import SymbolicDynamics, dynamic_parameters, symbolic_dynamics
from .kernel_build import FUNCTION_NAMES, Toolchain, build_kernel, find_toolchain
from .kernel_run import run_kernel

__all__ = [
    "FUNCTION_NAMES",
    "SymbolicDynamics",
    "Toolchain",
    "build_kernel",
    "dynamic_parameters",
    "find_toolchain",
    "run_kernel",
    "symbolic_dynamics",
]
