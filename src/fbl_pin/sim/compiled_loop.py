"""Compiled closed-loop simulation: the whole sampled-data run in one call of generated C.

The fast path of :func:`fbl_pin.simulate` for the laws with a CasADi form, on the Pinocchio
plant. The controller's CasADi law, the controlled output and one RK4 step of the plant
(Pinocchio's dynamics on CasADi symbols) are generated as C (:mod:`fbl_pin.toolchain`),
next to the small C loop of ``compiled_loop.c`` over the samples; the library is compiled once
(cached per content) and called once per run, through ``ctypes`` (which releases the GIL:
runs can go to threads).

The controller's inertial parameters and the plant's are *inputs*, as are the gains, the
sample time and the number of RK4 substeps: a Monte Carlo over mass errors, a sweep of
gains or of sample times reuses one compiled library (:class:`CompiledClosedLoop`).
A run with one set of inertias throughout (no mass change) takes a second library
specialised to them (``fixed_params=True``): the inertias are constants CasADi folds into
the expressions (UR5's ABA: 2204 -> 1344 SX instructions, its CTC law 1233 -> 684),
common subexpressions are merged, the plant's quarter-turn joint rotations lose their
rounding residues (Panda's ABA: 3174 -> 2485 instructions), the forward dynamics are
ABA or CRBA with the tree's LTDL factorisation, whichever is cheaper for the arm (UR5's:
984 instructions, its whole RK4 step one graph of 3822), and the C is compiled at ``-Os
-march=native`` with fused multiply-adds (this machine only; exported C,
:mod:`fbl_pin.codegen`, stays portable). Its cache key holds the inertias and the CPU. It
equals the parameterised loop to rounding (<= 1e-12).

What it reproduces from :func:`~fbl_pin.simulate` (``evaluation="sampled"``,
``integrator="rk4"``): zero-order hold, ``substeps``, mass changes and plant changes at any
sample (the plant's parameters switch between segments of the run), torque disturbances,
velocity measurement noise (same seed, same numbers), torque saturation, the divergence
checks and their :class:`~fbl_pin.exceptions.SimulationDiverged`.

What it does not support: ``evaluation="continuous"``, ``integrator="rk45"``, plant
changes that alter anything but the inertias (kinematics, armature, gravity are fixed by
the model the C was generated from), and controllers without a CasADi form (a user's own
:class:`~fbl_pin.Controller` that does not implement ``symbolic()``).

The singularity check of task-space FL (``max_condition``; a law whose Function outputs
``decoupling``) is done as :meth:`~fbl_pin.controllers.SymbolicLaw.compute` does it, at
every sample before the torque is used: the C loop evaluates the decoupling matrix A with
the torque, its 2-norm condition number (closed form for 2 x 2, one-sided Jacobi SVD
otherwise; both within ~10 eps cond A of LAPACK's SVD) and the sign of det A (LU, as
numpy's ``det``). Every sample where the decision could go either way -- A not finite,
cond A within a relative 1e-6 of ``max_condition`` or above it, cond A too large for the
sign of det A to be certain, |det A| small enough for numpy's to underflow, or the sign
flipped -- comes back to Python, which decides with the Python engine's own
:func:`~fbl_pin.lie.check_decoupling` (numpy's ``cond`` and ``det``) on the matrix and the
measured state: it raises the same :class:`~fbl_pin.SingularDecoupling`, or the C loop
resumes at that sample, bit-identical to an uninterrupted run. The decision is hence
numpy's at every sample, even at the threshold; the other samples cost ~20 ns each.
"""

from __future__ import annotations

import ctypes
import itertools
import sys
import threading
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._validation import check_positive, check_vector
from ..controllers.base import Controller
from ..controllers.registry import law_names
from ..controllers.stateful_law import (
    STATEFUL_LAW_INPUTS,
    StatefulLaw,
    StateHistory,
    is_stateful,
)
from ..controllers.symbolic_law import LAW_INPUTS, SymbolicLaw, symbolic_form
from ..exceptions import InvalidArgument, SingularDecoupling
from ..lie import check_decoupling
from ..results import Results
from ..robot import Robot
from ..symbolic import dynamic_parameters, symbolic_dynamics
from ..toolchain import c_identifier, generate_c_library
from ..toolchain.build import cached_library, host_cpu_identity
from ..trajectory import Trajectory
from .divergence import DEFAULT_DIVERGENCE_LIMIT, diverged
from .events import Event
from .integrators import rk4_step
from .loop import as_plant
from .plant import Plant
from .plants.pinocchio import PinocchioPlant
from .setup import RunSetup, prepare_run, run_info

#: Optimisation of the parameterised closed-loop library (no -march=native: portable, and
#: see the symbolic-kernel notes on it).
LOOP_FLAGS = ("-O2",)
#: Optimisation of the specialised loop (``fixed_params``): built and loaded on this
#: machine only (never exported: :mod:`fbl_pin.codegen` keeps portable flags), so it may use
#: this CPU's instructions; its cache key carries the CPU (:func:`~fbl_pin.toolchain.build.
#: host_cpu_identity`). ``-ffp-contract=fast`` lets the compiler fuse a product and a sum
#: into one multiply-add (one rounding instead of two; with the parameters folded, the
#: loop equals the parameterised one to rounding already): UR5 0.94 -> 0.89 µs/sample,
#: Panda 1.96 -> 1.72, the histories within 6e-17 of the parameterised loop's (15
#: interleaved rounds). ``-Os`` rather than ``-O3``: the generated code is long and
#: straight, and the smaller one runs faster (UR5 0.89 against 0.90 µs/sample, Panda 1.72
#: against 1.75; without fused multiply-adds, 60 interleaved rounds: UR5 0.97-0.99 against
#: 1.01-1.04, Panda 2.04-2.05 against 2.09, ``-Os`` fastest in 51-56 of the rounds on UR5).
FAST_LOOP_FLAGS = ("-Os", "-march=native", "-ffp-contract=fast")

_STATUS = {
    1: "the controller returned a non-finite torque",
    2: "the state is non-finite or out of range",
    3: "a generated function reported an error",
}

#: Status of a run stopped by the singularity check (:attr:`ClosedLoopRun.singularity`).
SINGULAR = 4


class ClosedLoopRun(NamedTuple):
    """Histories of one compiled run, at the sampling instants 0, dt, ..., samples·dt.

    Attributes
    ----------
    q, v : numpy.ndarray, shape (samples + 1, nq)
        Joint positions [rad] and velocities [rad/s] of the plant.
    tau : numpy.ndarray, shape (samples + 1, nq)
        Torque commanded at each sample (after saturation) [N m].
    y : numpy.ndarray, shape (samples + 1, ny)
        Controlled output.
    status : int
        0 if the run completed; 1 non-finite torque, 2 state out of range, 3 a generated
        function failed, 4 (:data:`SINGULAR`) singular decoupling matrix, at sample
        ``last``.
    last : int
        Index of the last sample reached (``samples`` when complete). On status 2 and 4
        the rows ``last`` of ``q`` and ``v`` hold the offending state (the rows after it,
        and on status 4 the rows ``last`` of ``tau`` and ``y``, are not meaningful).
    det_sign : float
        Sign of det A at sample ``last`` (at the sample before on status 4), to pass to the
        next run that continues this one; 0 when the law's decoupling matrix is not
        checked.
    singularity : SingularDecoupling or None
        On status 4, the error :func:`~fbl_pin.lie.check_decoupling` raised there (the
        Python engine's message, measured state and condition number).
    state : numpy.ndarray, shape (samples + 1, state_size), or None
        For a stateful law (:class:`~fbl_pin.controllers.StatefulLaw`), its state at each
        sample, before that sample's update (row k is the state the torque of row k used);
        ``None`` for the other laws.
    """

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    tau: NDArray[np.float64]
    y: NDArray[np.float64]
    status: int
    last: int
    det_sign: float = 0.0
    singularity: SingularDecoupling | None = None
    state: NDArray[np.float64] | None = None


def _symbolic_law(controller: Controller) -> SymbolicLaw:
    try:
        return symbolic_form(controller)
    except InvalidArgument:
        raise InvalidArgument(
            "the compiled simulation needs a law with a CasADi form "
            f"({', '.join(law_names(casadi_form=True))}); controller {controller.name!r} "
            f"({type(controller).__name__}) has none: use fbl_pin.simulate"
        ) from None


#: Largest forward dynamics (SX instructions) the RK4 step inlines four times; a larger one
#: is generated once and called at the four stages: the same operations (bit-identical
#: results), a quarter of the code. Measured: UR5's and Panda's ABAs inlined exceed a core's
#: 64 KB L1i cache (Panda's specialised loop 5.1 -> 2.1-3.3 us/sample when called, the
#: parameterised one 11 -> 7.9; UR5's parameterised, 2204 instructions, 4.9 -> 2.6-3.8);
#: two_link's ABA (62 instructions with the inertias folded, 142 as inputs) and UR5's
#: specialised forward dynamics stay inlined (its CRBA + LTDL, 984 instructions,
#: :func:`_forward_dynamics`: 0.74 called against 0.69 us/sample inlined, 20 interleaved
#: rounds; its folded ABA, 1344: 0.89 against 0.82). The limit lies between the sizes
#: measured: nothing between 1344 and 2204 instructions was timed.
_INLINED_DYNAMICS = 1500


#: A joint placement's rotation this close to a quarter-turn one (a signed permutation
#: matrix), entry by entry, is that rotation rounded (:func:`_exact_placements`): 4 ulps.
_ROUNDING_RESIDUE = 4 * float(np.finfo(float).eps)


def _exact_placements(model: pin.Model) -> pin.Model:
    """``model`` with its quarter-turn joint rotations made exact.

    A URDF's ``rpy="1.5707963267948966 0 0"`` is π/2 rounded, and Pinocchio's rotation
    then holds 2.2e-16 (or 6e-17) where the quarter turn has 0, and 1 - 1e-16 where it has
    1: constants CasADi cannot fold, which make each product with the rotation dense.
    A rotation within :data:`_ROUNDING_RESIDUE` of a signed permutation matrix, entry by
    entry, is replaced by it: a change below the resolution of the URDF's own digits.
    Other rotations stay as they are, whatever their small entries: a rotation by
    1.570796325 rad (UR5's URDF, 4.9e-12 from the quarter turn) is the model, and so are
    the entries of a general rotation. Panda's 6 quarter-turn joint frames hold its 12
    residues; its ABA shrinks from 3174 to 2485 instructions with them exact.

    Returns
    -------
    pinocchio.Model
        A copy with the quarter-turn rotations exact, or ``model`` itself if it has none
        to change.
    """
    exact: pin.Model | None = None
    for joint in range(model.njoints):
        placement = model.jointPlacements[joint]
        quarter_turns = np.round(placement.rotation)
        is_signed_permutation = np.all(np.abs(quarter_turns).sum(axis=0) == 1) and np.all(
            np.abs(quarter_turns).sum(axis=1) == 1
        )
        residue = np.abs(placement.rotation - quarter_turns).max()
        if is_signed_permutation and 0 < residue <= _ROUNDING_RESIDUE:
            exact = model.copy() if exact is None else exact
            exact.jointPlacements[joint] = pin.SE3(quarter_turns, placement.translation)
    return model if exact is None else exact


def _forward_dynamics(model: pin.Model, fixed_params: NDArray[np.float64] | None) -> ca.Function:
    """The plant's forward dynamics as the loop's step evaluates them.

    With the inertias as inputs (the parameterised loop, the reference), Pinocchio's ABA.
    With them folded (``fixed_params``), the one of :func:`_specialised_candidates` with
    fewer SX instructions: two exact algorithms for the same accelerations, which agree to
    rounding. Which is cheaper depends on the arm: folded constants make the
    factorisation's inputs sparse where an arm's inertias are (UR5: 984 instructions
    against ABA's 1344, and a dependent chain of 282 cycles against 426; most six- and
    seven-joint arms of the catalogue likewise), while two_link, Panda (its two finger
    branches: 2485 against 2658) and the large trees keep ABA. Timed on Panda, the
    instruction count is the right criterion: 1.72 µs/sample with CRBA + LTDL against
    1.46 with ABA, though its dependent chain is the shorter (benchmarks/README.md).
    """
    if fixed_params is None:
        dynamics = symbolic_dynamics(model)
        q, v, tau, params = _dynamics_symbols(model)
        acceleration = dynamics.aba(q, v, tau, params)
        return ca.Function("aba", [q, v, tau, params], [acceleration], *_DYNAMICS_PORTS)
    candidates = _specialised_candidates(model, fixed_params)
    return min(candidates, key=lambda function: function.n_instructions())


#: Ports of the forward dynamics Functions.
_DYNAMICS_PORTS = (["q", "v", "tau", "params"], ["a"])


def _dynamics_symbols(model: pin.Model) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Symbols ``q``, ``v``, ``tau`` (one per joint) and ``params`` of a model's dynamics."""
    n = model.nv  # the angles: a continuous joint's is one
    q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
    return q, v, tau, ca.SX.sym("params", dynamic_parameters(model).shape[0])


def _specialised_candidates(
    model: pin.Model, fixed_params: NDArray[np.float64]
) -> tuple[ca.Function, ca.Function]:
    """The forward dynamics with the inertias folded, by two exact algorithms.

    Pinocchio's ABA (``aba``), and Pinocchio's CRBA and nonlinear effects solved by the
    tree's LTDL factorisation (``crba_ltdl``,
    :meth:`~fbl_pin.symbolic.SymbolicDynamics.factorised_forward_dynamics`), common
    subexpressions merged. Their ``params`` port is unused.
    """
    dynamics = symbolic_dynamics(model)
    q, v, tau, params = _dynamics_symbols(model)
    used = ca.SX(ca.DM(fixed_params))
    aba = dynamics.aba(q, v, tau, used)
    factorised = dynamics.factorised_forward_dynamics(q, v, tau, used)
    options = _function_options(True)
    return (
        ca.Function("aba", [q, v, tau, params], [aba], *_DYNAMICS_PORTS, options),
        ca.Function("crba_ltdl", [q, v, tau, params], [factorised], *_DYNAMICS_PORTS, options),
    )


def _rk4_step(dynamics: ca.Function, specialised: bool) -> ca.Function:
    """One RK4 step of the plant under a held torque: the Python plant's formula.

    The Python plant's own compiled step keeps ABA
    (``fbl_pin.sim.plants.pinocchio.compiled_rk4_step``): the two agree to rounding.

    ``dynamics`` is the plant's forward dynamics (:func:`_forward_dynamics`). Specialised
    (the inertial parameters constants of the expression graph, CasADi folding them:
    UR5's ABA shrinks from 2204 SX instructions to 1344, and its cheaper algorithm has
    984) the step merges common subexpressions; its ``params`` port stays, unused, so
    that the C loop calls every step alike.
    """
    n, n_params = dynamics.size1_in("q"), dynamics.size1_in("params")
    ports = (["q", "v", "tau", "params", "h"], ["q_next", "v_next"])
    if dynamics.n_instructions() <= _INLINED_DYNAMICS:  # SX: the call is inlined
        q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
        params, h = ca.SX.sym("params", n_params), ca.SX.sym("h")
        q_next, v_next = rk4_step(lambda qs, vs, _: dynamics(qs, vs, tau, params), q, v, h)
        return ca.Function(
            "plant",
            [q, v, tau, params, h],
            [q_next, v_next],
            *ports,
            _function_options(specialised),
        )
    qm, vm, taum = ca.MX.sym("q", n), ca.MX.sym("v", n), ca.MX.sym("tau", n)
    pm, hm = ca.MX.sym("params", n_params), ca.MX.sym("h")
    q_next, v_next = rk4_step(lambda qs, vs, _: dynamics(qs, vs, taum, pm), qm, vm, hm)
    return ca.Function("plant", [qm, vm, taum, pm, hm], [q_next, v_next], *ports)


def _function_options(specialised: bool) -> dict[str, Any]:
    """CasADi options of the generated Functions: common subexpressions merged when specialised."""
    return {"cse": True} if specialised else {}


def _with_fixed_params(
    law: ca.Function, symbols: list[ca.SX], params: NDArray[np.float64] | None
) -> list[ca.SX]:
    """The law's outputs on ``symbols``, with its ``params`` port bound to constants."""
    if params is None:
        return law.call(symbols)
    arguments = list(symbols)
    arguments[LAW_INPUTS.index("params")] = ca.SX(ca.DM(params))
    return law.call(arguments)


#: The C loop around the generated law, output and plant step (``@NAME@``, ``@NQ@``, ...
#: are filled in per controller and plant).
_LOOP_C = (Path(__file__).with_name("compiled_loop.c")).read_text()

_LOOP_H = """int @NAME@_run(casadi_int samples, casadi_real dt, casadi_int substeps,
    const casadi_real* x0, const casadi_real* y_d, const casadi_real* dy_d,
    const casadi_real* ddy_d, const casadi_real* kp, const casadi_real* kv,
    const casadi_real* controller_params, const casadi_real* plant_params,
    const casadi_real* limit, const casadi_real* disturbance, const casadi_real* noise,
    casadi_real bound, casadi_real* q, casadi_real* v, casadi_real* tau, casadi_real* y,
    casadi_int* last, casadi_real max_condition, casadi_int confirmed, casadi_real* sign,
    casadi_real* matrix, casadi_real* condition, const casadi_real* state0,
    casadi_real* state);
"""

_pointer = ctypes.c_void_p
_ARGTYPES: list[Any] = [
    ctypes.c_longlong,
    ctypes.c_double,
    ctypes.c_longlong,
    *[_pointer] * 11,
    ctypes.c_double,
    *[_pointer] * 5,
    ctypes.c_double,
    ctypes.c_longlong,
    *[_pointer] * 5,
]


class CompiledClosedLoop:
    """A controller and a plant model compiled into one closed-loop C function.

    Parameters
    ----------
    controller : SymbolicLaw or ComputedTorque
        The law (its ``law`` Function; numeric computed torque is converted to the same law
        on Pinocchio's RNEA). Its gains and params are the defaults of :meth:`run`.
    plant : Robot
        The plant's model; its inertias are the default plant parameters and only they
        may differ between runs.
    law : casadi.Function, optional
        Another Function with the ports of :data:`~fbl_pin.controllers.LAW_INPUTS` to use
        instead of the controller's (e.g. :func:`fbl_pin.codegen.law_function`'s closed
        form of joint-space FL).
    flags : sequence of str, optional
        Compiler flags (optimisation); :data:`LOOP_FLAGS`, or :data:`FAST_LOOP_FLAGS` when
        ``fixed_params``.
    fixed_params : bool
        Specialise the loop to the plant's and the controller's inertial parameters of
        today (the plant model's, ``controller.params``): they become constants that CasADi
        folds into the generated code, common subexpressions are merged, the plant's
        quarter-turn joint rotations are made exact (their rounding residues dropped:
        ``_exact_placements``), the forward dynamics are the cheaper of two exact
        algorithms for the arm (``_forward_dynamics``; UR5's: 984 SX instructions against
        ABA's 2204 with the inertias as inputs) and the library is built with
        :data:`FAST_LOOP_FLAGS`.
        :meth:`run` then refuses other ``plant_params`` or ``controller_params`` (a Monte
        Carlo over masses or a mass-change event needs the parameterised loop). The cache
        key of the library includes the parameters (they are in the generated code).

    Attributes
    ----------
    forward_dynamics_algorithm : str
        The plant's forward dynamics in the step: ``"aba"`` (Pinocchio's ABA; always in
        the parameterised loop) or ``"crba_ltdl"`` (Pinocchio's CRBA and nonlinear effects,
        the tree's LTDL factorisation).
    functions : dict of str to casadi.Function
        The generated Functions: ``"law"``, ``"output"`` and ``"plant"`` (its RK4 step).
    library : pathlib.Path
        The compiled library (cached by content).

    Raises
    ------
    InvalidArgument
        If the controller has no CasADi law or does not fit the plant.
    CompilationError
        If no C compiler is found or it fails.
    """

    def __init__(
        self,
        controller: Controller,
        plant: Robot,
        *,
        law: ca.Function | None = None,
        flags: Sequence[str] | None = None,
        fixed_params: bool = False,
    ):
        symbolic = _symbolic_law(controller)
        if symbolic.nq != plant.nq:
            raise InvalidArgument(
                f"controller {symbolic.name!r} drives {symbolic.nq} joints; "
                f"plant {plant.name!r} has {plant.nq}"
            )
        law = symbolic.law if law is None else law
        # A stateful law (adaptive estimates, tuned weights) has one more port each way;
        # the C loop carries its state from sample to sample.
        stateful = is_stateful(law)
        if stateful and not isinstance(symbolic, StatefulLaw):
            raise InvalidArgument(
                f"law {law.name()!r} has a state port but controller {symbolic.name!r} is "
                "not a StatefulLaw (it has no initial state)"
            )
        if tuple(law.name_in()) != LAW_INPUTS and not stateful:
            raise InvalidArgument(
                f"law {law.name()!r} has ports {law.name_in()}; expected {LAW_INPUTS} "
                f"(or {STATEFUL_LAW_INPUTS} for a stateful law)"
            )
        symbols = law.sx_in()
        self.fixed_params = bool(fixed_params)
        self.plant_params = dynamic_parameters(plant.model)
        controller_constants = np.array(symbolic.params, dtype=float) if fixed_params else None
        if controller_constants is not None and controller_constants.shape != (
            law.nnz_in(LAW_INPUTS.index("params")),
        ):
            raise InvalidArgument(
                f"law {law.name()!r} takes {law.nnz_in(LAW_INPUTS.index('params'))} params; "
                f"controller {symbolic.name!r} has {controller_constants.size}"
            )
        self._fixed_controller_params = controller_constants
        outputs = _with_fixed_params(law, symbols, controller_constants)
        options = _function_options(self.fixed_params)
        self.state_size = int(law.nnz_in(len(LAW_INPUTS))) if stateful else 0
        self.initial_state = (
            np.array(symbolic.initial_state)
            if isinstance(symbolic, StatefulLaw) and stateful
            else np.zeros(0)
        )
        # The singularity check of SymbolicLaw.compute: with max_condition and a
        # "decoupling" output, the law also returns A (tau's code is the same either way).
        self.max_condition: float | None = None
        self.decoupling_size = 0
        if symbolic.max_condition is not None and "decoupling" in law.name_out():
            decoupling = outputs[law.name_out().index("decoupling")]
            if decoupling.shape[0] != decoupling.shape[1]:
                raise InvalidArgument(
                    f"law {law.name()!r}: the decoupling matrix has shape {decoupling.shape}; "
                    "the singularity check needs a square one"
                )
            self.max_condition = float(symbolic.max_condition)
            self.decoupling_size = int(decoupling.shape[0])
            law_c = ca.Function(  # dense: the C check reads all n² entries, column-major
                "law",
                symbols,
                [outputs[0], ca.densify(decoupling)],
                list(LAW_INPUTS),
                ["tau", "decoupling"],
                options,
            )
        elif stateful:
            law_c = ca.Function(
                "law",
                symbols,
                [outputs[0], outputs[1]],
                list(STATEFUL_LAW_INPUTS),
                ["tau", "state_next"],
                options,
            )
        else:
            law_c = ca.Function("law", symbols, [outputs[0]], list(LAW_INPUTS), ["tau"], options)
        self.controller, self.plant = symbolic, plant
        self.nq, self.ny = plant.nq, symbolic.output_dimension
        self.signature = plant.kinematic_signature()
        dynamics = (
            _forward_dynamics(_exact_placements(plant.model), self.plant_params)
            if fixed_params
            else _forward_dynamics(plant.model, None)
        )
        self.forward_dynamics_algorithm: str = dynamics.name()
        suffix = "_fixed" if self.fixed_params else ""
        name = f"fbl_loop_{c_identifier(f'{plant.name}_{symbolic.name}')}{suffix}"
        functions = [
            (f"{name}_law", law_c),
            (f"{name}_output", symbolic.output_function),
            (f"{name}_plant", _rk4_step(dynamics, self.fixed_params)),
        ]
        if flags is None:
            flags = FAST_LOOP_FLAGS if self.fixed_params else LOOP_FLAGS
        # The specialised loop's parameters are in its serialized Functions already; they
        # are keyed explicitly too, with the CPU that -march=native compiles for.
        specialisation: list[str | bytes] = []
        if self.fixed_params:
            assert controller_constants is not None
            specialisation = [
                "fixed_params",
                self.plant_params.tobytes(),
                controller_constants.tobytes(),
            ]
        if "-march=native" in flags:
            specialisation += ["cpu", host_cpu_identity()]
        sizes = {
            "SZ_ARG": max(f.sz_arg() for _, f in functions),
            "SZ_RES": max(f.sz_res() for _, f in functions),
            "SZ_IW": max(f.sz_iw() for _, f in functions) + 1,
            "SZ_W": max(f.sz_w() for _, f in functions) + 1,
            "NQ": self.nq,
            "NY": self.ny,
            "CHECK": int(self.max_condition is not None),
            "ND": max(self.decoupling_size, 1),
            "STATEFUL": int(stateful),
            "NS": max(self.state_size, 1),
            "NAME": name,
        }

        def fill(template: str) -> str:
            for key, value in sizes.items():
                template = template.replace(f"@{key}@", str(value))
            return template

        description = [f"Closed loop of {symbolic.name!r} on {plant.name!r} (fbl_pin)."]
        source, header = fill(_LOOP_C), fill(_LOOP_H)
        self.name = name
        # Cached per law and plant by what the C is generated from (the serialized
        # Functions and the loop's C): a later process loads the library without
        # generating C or running a compiler.
        self.library: Path = cached_library(
            [name, *description, source, header, *specialisation]
            + [part for label, function in functions for part in (label, function.serialize())],
            lambda: generate_c_library(
                name,
                functions,
                description=description,
                extra_source=source,
                extra_header=header,
            ),
            flags=flags,
        )
        self.flags = tuple(flags)
        #: The generated Functions: ``"law"``, ``"output"`` and ``"plant"`` (its RK4 step).
        self.functions: dict[str, ca.Function] = {
            label.removeprefix(f"{name}_"): function for label, function in functions
        }
        self._function = ctypes.CDLL(str(self.library))[f"{name}_run"]
        self._function.argtypes = _ARGTYPES
        self._function.restype = ctypes.c_int

    def run(
        self,
        q0: ArrayLike,
        v0: ArrayLike,
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
        dt: float,
        *,
        plant_params: ArrayLike | None = None,
        controller_params: ArrayLike | None = None,
        kp: ArrayLike | None = None,
        kv: ArrayLike | None = None,
        substeps: int = 1,
        torque_limit: ArrayLike | None = None,
        disturbance: NDArray[np.float64] | None = None,
        noise: NDArray[np.float64] | None = None,
        divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
        det_sign: float = 0.0,
        state0: ArrayLike | None = None,
    ) -> ClosedLoopRun:
        """Run the closed loop over ``len(y_desired) - 1`` sample periods.

        Parameters
        ----------
        q0, v0 : array_like, shape (nq,)
            Initial state [rad, rad/s].
        y_desired, dy_desired, ddy_desired : numpy.ndarray, shape (samples + 1, ny)
            Reference at the sampling instants.
        dt : float
            Sample time [s].
        plant_params, controller_params : array_like, shape (10 nbodies,), optional
            Inertial parameters of the plant and of the controller's model (see
            :func:`fbl_pin.symbolic.dynamic_parameters`); the models' own by default.
        kp, kv : array_like, shape (ny,), optional
            Gains [1/s², 1/s]; the controller's by default.
        substeps : int
            RK4 steps per sample.
        torque_limit : array_like, shape (nq,), optional
            Symmetric saturation [N m].
        disturbance : numpy.ndarray, shape (samples, nq), optional
            Torque added to the plant's input over each period [N m].
        noise : numpy.ndarray, shape (samples + 1, nq), optional
            Added to the measured velocity at each sample [rad/s].
        divergence_limit : float
            Bound of ‖[q; q̇]‖ [rad, rad/s].
        det_sign : float
            Sign of det A at the sample before the first, for the singularity check of a
            run that continues another (its :attr:`ClosedLoopRun.det_sign`); 0 for none.
        state0 : array_like, shape (state_size,), optional
            Initial state of a stateful law (the controller's initial state by default;
            the last row of a previous run's :attr:`ClosedLoopRun.state` to continue it).

        Returns
        -------
        ClosedLoopRun
            The histories and a status (the run stops where it diverged, or where the
            decoupling matrix is singular: status 4 with the error in ``singularity``).

        Raises
        ------
        InvalidArgument
            For inconsistent sizes, non-positive times, or, on a loop built with
            ``fixed_params``, plant or controller params other than those it was
            specialised to.
        """
        reference = [
            np.ascontiguousarray(a, dtype=float) for a in (y_desired, dy_desired, ddy_desired)
        ]
        samples = reference[0].shape[0] - 1
        for label, array in zip(("y_desired", "dy_desired", "ddy_desired"), reference, strict=True):
            if array.shape != (samples + 1, self.ny):
                raise InvalidArgument(
                    f"{label} has shape {array.shape}; expected ({samples + 1}, {self.ny})"
                )
        if samples < 1:
            raise InvalidArgument("the reference needs at least 2 samples")
        if not isinstance(substeps, int) or substeps < 1:
            raise InvalidArgument(f"substeps must be a positive integer; got {substeps!r}")
        n = self.nq
        x0 = np.concatenate([check_vector("q0", q0, n), check_vector("v0", v0, n)])
        gains = self.controller.gains
        kp_ = check_vector("kp", gains.kp if kp is None else kp, self.ny)
        kv_ = check_vector("kv", gains.kv if kv is None else kv, self.ny)
        size = self.plant_params.shape[0]
        p_plant = check_vector(
            "plant_params", self.plant_params if plant_params is None else plant_params, size
        )
        p_control = check_vector(
            "controller_params",
            self.controller.params if controller_params is None else controller_params,
            self.controller.params.shape[0],
        )
        if self.fixed_params:
            self._check_fixed("plant_params", p_plant, self.plant_params)
            assert self._fixed_controller_params is not None
            self._check_fixed("controller_params", p_control, self._fixed_controller_params)
        limit = None if torque_limit is None else check_vector("torque_limit", torque_limit, n)
        disturbance_ = _rows("disturbance", disturbance, samples, n)
        noise_ = _rows("noise", noise, samples + 1, n)
        period = check_positive("dt", dt)
        bound = check_positive("divergence_limit", divergence_limit) ** 2
        q, v, tau = (np.empty((samples + 1, n)) for _ in range(3))
        y = np.empty((samples + 1, self.ny))
        size_d = self.decoupling_size
        max_condition = np.inf if self.max_condition is None else self.max_condition
        matrix = np.zeros(max(size_d, 1) ** 2)
        sign, condition = np.array([float(det_sign)]), np.zeros(1)
        last = ctypes.c_longlong(0)
        if self.state_size:
            first_state = check_vector(
                "state0", self.initial_state if state0 is None else state0, self.state_size
            )
            state: NDArray[np.float64] | None = np.empty((samples + 1, self.state_size))
        else:
            if state0 is not None and np.size(state0):
                raise InvalidArgument(f"law {self.controller.name!r} has no state; drop state0")
            first_state, state = None, None

        def pointer(array: NDArray[np.float64] | None, start: int) -> int | None:
            return None if array is None else array[start:].ctypes.data

        # From sample `start` on; again from a sample whose matrix numpy's check passed.
        start, confirmed = 0, False
        while True:
            status = self._function(
                samples - start,
                period,
                substeps,
                x0.ctypes.data,
                *(array[start:].ctypes.data for array in reference),
                kp_.ctypes.data,
                kv_.ctypes.data,
                p_control.ctypes.data,
                p_plant.ctypes.data,
                None if limit is None else limit.ctypes.data,
                pointer(disturbance_, start),
                pointer(noise_, start),
                bound,
                *(array[start:].ctypes.data for array in (q, v, tau, y)),
                ctypes.byref(last),
                max_condition,
                int(confirmed),
                sign.ctypes.data,
                matrix.ctypes.data,
                condition.ctypes.data,
                None if first_state is None else first_state.ctypes.data,
                None if state is None else state.ctypes.data,
            )
            k = start + int(last.value)
            if status != SINGULAR:
                return ClosedLoopRun(q, v, tau, y, int(status), k, float(sign[0]), None, state)
            measured = v[k] if noise_ is None else v[k] + noise_[k]
            state = np.concatenate([q[k], measured])
            try:
                sign[0] = check_decoupling(
                    matrix.reshape(size_d, size_d, order="F").copy(),
                    state,
                    max_condition,
                    float(sign[0]),
                )
            except SingularDecoupling as error:
                return ClosedLoopRun(q, v, tau, y, SINGULAR, k, float(sign[0]), error)
            # numpy's check passes: resume at sample k, whose state the C loop stored.
            start, confirmed = k, True
            x0 = np.concatenate([q[k], v[k]])

    def _check_fixed(
        self, label: str, given: NDArray[np.float64], fixed: NDArray[np.float64]
    ) -> None:
        if not np.array_equal(given, fixed):
            raise InvalidArgument(
                f"{label} differ from those this loop was specialised to (fixed_params=True "
                f"bakes them into the C); build CompiledClosedLoop(..., fixed_params=False) "
                "to vary them"
            )


def _rows(name: str, array: NDArray | None, rows: int, columns: int) -> NDArray | None:
    if array is None:
        return None
    array = np.ascontiguousarray(array, dtype=float)
    if array.shape != (rows, columns):
        raise InvalidArgument(f"{name} has shape {array.shape}; expected ({rows}, {columns})")
    return array


@dataclass
class _Entry:
    # plant kinematics, controller.symbolic_version(), and for a specialised loop the
    # plant's inertial parameters
    signature: tuple[bytes, object, bytes | None]
    loop: CompiledClosedLoop


_loops: weakref.WeakKeyDictionary[Controller, list[_Entry]] = weakref.WeakKeyDictionary()
_loops_lock = threading.Lock()


def compiled_closed_loop(
    controller: Controller, plant: Robot, *, fixed_params: bool = False
) -> CompiledClosedLoop:
    """The :class:`CompiledClosedLoop` of ``controller`` on ``plant``, built once.

    It is kept while the controller lives; any plant with the same kinematics reuses the
    parameterised loop, and one with the same kinematics and inertias the specialised one
    (``fixed_params``, see :class:`CompiledClosedLoop`).
    """
    # The controller's params are those of its law when the loop was built, for both
    # loops alike (as its default gains): only the plant's need a key.
    constants = dynamic_parameters(plant.model).tobytes() if fixed_params else None
    signature = (plant.kinematic_signature(), controller.symbolic_version(), constants)
    with _loops_lock:
        for entry in _loops.get(controller, []):
            if entry.signature == signature:
                return entry.loop
    loop = CompiledClosedLoop(controller, plant, fixed_params=fixed_params)
    with _loops_lock:
        _loops.setdefault(controller, []).append(_Entry(signature, loop))
    return loop


def simulate_compiled(
    plant: Robot | Plant,
    controller: Controller,
    trajectory: Trajectory,
    duration: float | None = None,
    *,
    dt: float | None = None,
    substeps: int | None = None,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    events: Sequence[Event] = (),
    velocity_noise: float = 0.0,
    torque_limit: ArrayLike | str | None = None,
    seed: int | None = None,
    divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
    specialise: bool = True,
) -> Results:
    """:func:`fbl_pin.simulate` (sampled, RK4) as one call of compiled C per run.

    The arguments and the result are those of :func:`~fbl_pin.simulate`; see the module
    notes for what is not supported. The first call for a controller generates and
    compiles (or loads from the cache) the closed loop; later calls with the same
    controller object only run it. The plant is a robot or its
    :class:`~fbl_pin.PinocchioPlant` (RK4): the generated step is Pinocchio's dynamics,
    so another engine's plant is refused.

    When no event changes the plant's inertias, the run uses the loop specialised to them
    and to the controller's params (``fixed_params`` of ``CompiledClosedLoop``:
    constants folded into the C, built with ``FAST_LOOP_FLAGS``; one library per
    law, robot and inertias, cached on disk like the other). A mass change runs the
    parameterised loop, whose inertias are inputs.

    Parameters
    ----------
    specialise : bool
        Use the specialised loop when the inertias are constant (default); ``False``
        always uses the parameterised one (no build per new set of inertias, e.g. when
        calling this function over many payloads: a Monte Carlo should rather call
        ``CompiledClosedLoop.run`` with ``plant_params``).

    The other arguments are those of :func:`~fbl_pin.simulate`.

    Returns
    -------
    Results
        The same histories as :func:`~fbl_pin.simulate` (to rounding: the generated
        forward dynamics and the numeric ABA differ by ~1e-15 per step).

    Raises
    ------
    InvalidArgument
        For inconsistent sizes, non-positive times, an unsupported controller, a plant
        that is not Pinocchio's with RK4, or an event that changes the plant's kinematics.
    SimulationDiverged
        If the torque or the state becomes non-finite or the state leaves the limit.
    SingularDecoupling
        If the controller checks its decoupling matrix (task-space FL's ``max_condition``)
        and it is near-singular, or its determinant changed sign: the error of
        :func:`fbl_pin.simulate` at the same sample, with the same message, measured state
        and condition number (and, on Python 3.11+, a note giving the sample and time).
    CompilationError
        If no C compiler is found or it fails.
    """
    if not isinstance(specialise, bool):
        raise InvalidArgument(f"specialise must be True or False; got {specialise!r}")
    if isinstance(plant, Plant) and not isinstance(plant, PinocchioPlant):
        raise InvalidArgument(
            f"the compiled loop integrates Pinocchio's dynamics in generated C; it cannot "
            f"drive the {plant.engine} plant: use fbl_pin.simulate for it"
        )
    engine = as_plant(plant, dt=dt, substeps=substeps)
    if engine.integrator != "rk4":
        raise InvalidArgument(
            f"the compiled loop integrates with RK4; the plant uses {engine.integrator!r}"
        )
    robot = engine.robot
    setup = prepare_run(
        engine,
        controller,
        trajectory,
        duration,
        q0=q0,
        v0=v0,
        events=events,
        velocity_noise=velocity_noise,
        torque_limit=torque_limit,
        seed=seed,
        divergence_limit=divergence_limit,
    )
    samples = setup.samples
    reference = trajectory.sample(setup.time)
    # Segments of constant plant: a change at sample k applies from the step k -> k + 1.
    changes = sorted(
        ((index, changed) for index, changed in setup.plants.items() if index < samples),
        key=lambda change: change[0],
    )
    bounds = [0, *(index for index, _ in changes if index > 0), samples]
    params = {0: dynamic_parameters(robot.model)}
    first = robot  # the plant of the first segment
    signature = robot.kinematic_signature()
    for index, changed in changes:
        if changed.kinematic_signature() != signature:
            raise InvalidArgument(
                f"an event at sample {index} changes more than the plant's inertias; the "
                "compiled simulation cannot follow it: use fbl_pin.simulate"
            )
        params[index] = dynamic_parameters(changed.model)
        if index == 0:
            first = changed
    # One plant throughout: the loop specialised to its inertias (constants in the C);
    # inertias that change during the run are inputs of the parameterised loop.
    constant = all(np.array_equal(p, params[0]) for p in params.values())
    loop = compiled_closed_loop(controller, first, fixed_params=specialise and constant)
    histories = _run_segments(loop, bounds, params, reference, setup)
    state = histories.pop("state", None)
    if state is not None and isinstance(controller, StateHistory):
        controller.restore_state_history(state)  # its run_report describes this run
    if controller.joint_space:  # a continuous joint's reference on the state's turn
        histories["y_desired"] = engine.robot.on_same_turn(histories["y_desired"], histories["y"])
    info = run_info(
        setup,
        engine,
        controller,
        trajectory,
        events,
        evaluation="sampled",
        integrator="rk4",
        velocity_noise=velocity_noise,
        seed=seed,
        engine="compiled",
    )
    if state is not None:  # a stateful law: its state at the last sample (before its update)
        info["controller_state"] = state[-1].tolist()
    return Results(time=setup.time, **histories, info=info)


def _run_segments(
    loop: CompiledClosedLoop,
    bounds: list[int],
    params: dict[int, NDArray[np.float64]],
    reference: Any,
    setup: RunSetup,
) -> dict[str, NDArray[np.float64]]:
    q, v, dt = setup.q0, setup.v0, setup.dt
    disturbance, noise = setup.disturbance, setup.noise
    pieces: list[ClosedLoopRun] = []
    plant_params = params[0]
    det_sign = 0.0  # the controller's, carried over the segments (reset at the start)
    state = None  # a stateful law's, carried over the segments (its initial state first)
    for start, stop in itertools.pairwise(bounds):
        plant_params = params.get(start, plant_params)
        window = slice(start, stop + 1)
        run = loop.run(
            q,
            v,
            reference.position[window],
            reference.velocity[window],
            reference.acceleration[window],
            dt,
            plant_params=plant_params,
            substeps=setup.substeps,
            torque_limit=setup.torque_limit,
            disturbance=None if disturbance is None else disturbance[start:stop],
            noise=None if noise is None else noise[window],
            divergence_limit=setup.divergence_limit,
            det_sign=det_sign,
            state0=state,
        )
        if run.singularity is not None:
            error = run.singularity
            if sys.version_info >= (3, 11):
                error.add_note(
                    f"compiled closed loop: at sample {start + run.last}, "
                    f"t = {(start + run.last) * dt:.6g} s"
                )
            raise error
        if run.status:
            k = run.last
            raise diverged((start + k) * dt, run.q[k], run.v[k], _STATUS[run.status])
        pieces.append(run)
        q, v, det_sign = run.q[-1], run.v[-1], run.det_sign
        if run.state is not None:  # the boundary sample is redone by the next segment
            state = run.state[-1]

    # Consecutive segments share their boundary sample; keep the later one's row (same
    # state, torque of the law at that state).
    def join(field: str) -> NDArray[np.float64]:
        rows = [getattr(piece, field)[:-1] for piece in pieces[:-1]]
        return np.concatenate([*rows, getattr(pieces[-1], field)])

    histories = {
        "q": join("q"),
        "v": join("v"),
        "tau": join("tau"),
        "y": join("y"),
        "y_desired": reference.position,
        "dy_desired": reference.velocity,
        "ddy_desired": reference.acceleration,
    }
    if pieces[-1].state is not None:
        histories["state"] = join("state")
    return histories
