"""The default plant: Pinocchio's articulated-body algorithm, integrated in Python.

Classical fixed-step Runge-Kutta (``"rk4"``, ``substeps`` steps per sample), or SciPy's
adaptive Dormand-Prince (``"rk45"``, like Matlab's ode45, the thesis's solver) restarted at
every sample. Both can evaluate the torque at every integrator stage.

The state is the joint coordinates (one angle or length per joint, see
:mod:`fbl_pin.robot`) and their velocities. A continuous joint's angle is the lift of its
configuration (cos θ, sin θ) to the real line, where Pinocchio's ``integrate`` is plain
addition, so the Runge-Kutta formulas integrate it as they do any joint, and ABA is called
on :meth:`Robot.configuration` of each stage's angles. For an arm without continuous
joints ABA gets the angles themselves: nothing changes.

The held-torque RK4 step, the hot path of the Python loop, is by default one compiled call
(``step="auto"``): the whole step (four ABA evaluations of Pinocchio's algorithm on CasADi
symbols, :func:`fbl_pin.symbolic.symbolic_dynamics`, and the RK4 arithmetic of
:func:`~fbl_pin.sim.integrators.rk4_step`) generated as C, compiled once per arm's
kinematics (cached on disk by content and in the process), and triggered through
preallocated buffers (:class:`~fbl_pin._buffered.BufferedFunction`). The inertial
parameters are an input, so parameter changes keep the fast step. ``step="numeric"`` keeps
the reference: the same RK4 formula over ``pinocchio.aba`` in Python; the two agree to
rounding (tests/test_fast_paths.py).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from typing import ClassVar

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..._buffered import BufferedFunction
from ..._validation import check_positive
from ...exceptions import CompilationError, InvalidArgument, KernelError
from ...robot import Robot
from ...symbolic import dynamic_parameters, symbolic_dynamics
from ...symbolic.kernel_build import kernel_is_built
from ...toolchain import compile_function
from ...toolchain.build import host_cpu_identity
from ..divergence import diverged
from ..integrators import rk4_step
from ..plant import Plant, StageTorque

#: How the held-torque RK4 step is evaluated: compiled when possible, compiled or an error,
#: or the Python reference over ``pinocchio.aba``.
STEPS = ("auto", "compiled", "numeric")


def _native_flags() -> tuple[str, ...]:
    """Compiler flags of the local step: -Os for this CPU, IEEE results kept.

    UR5's step runs in 0.95 µs instead of 1.63 µs at the library's -O2 (measured side by
    side), and -Os is faster again than -O3 on this long straight code: 0.89 against
    1.21 µs (fastest in 34 of 40 interleaved rounds; two_link and Panda alike, bit-identical
    results). ``-ffp-contract=off`` forbids fused multiply-adds, so the results stay those of
    the plain IEEE operations. The step is never exported; the CPU's identity is in the
    flags (so in the cache key): a cache shared with another CPU does not load it there.
    """
    cpu = hashlib.sha256(host_cpu_identity().encode()).hexdigest()[:16]
    return ("-Os", "-march=native", "-ffp-contract=off", f"-DFBL_PIN_CPU_{cpu}")


#: Compiled RK4 steps of this process, by the arm's kinematic signature and, for a step
#: with the inertial parameters folded in, by those parameters.
_compiled_steps: dict[tuple[bytes, bytes | None], ca.Function] = {}


def _step_key(robot: Robot, fold_parameters: bool) -> tuple[bytes, bytes | None]:
    """The key of ``robot``'s step in :data:`_compiled_steps` (no kernel, no C needed).

    The folded parameters are :func:`dynamic_parameters`, which is what
    :func:`~fbl_pin.symbolic.symbolic_dynamics` folds (its ``params``).
    """
    folded = dynamic_parameters(robot.model).tobytes() if fold_parameters else None
    return (robot.kinematic_signature(), folded)


def compiled_rk4_step(robot: Robot, *, fold_parameters: bool = False) -> ca.Function:
    """One classical RK4 step of ``robot``'s dynamics as a compiled CasADi Function.

    ``rk4_step(q, v, tau, h, params) -> (q_next, v_next, squares)``: the formula of
    :func:`~fbl_pin.sim.integrators.rk4_step` over Pinocchio's ABA on CasADi symbols (joint
    coordinates in, as everywhere in the library), under the held torque ``tau`` [N m]
    over ``h`` [s], with the inertial parameters ``params``
    (:func:`fbl_pin.symbolic.dynamic_parameters`). ``squares`` is
    ``[‖[q_next; v_next]‖², ‖tau‖²]``, what the loop's divergence checks read (computed in
    C, it spares the loop two numpy dot products per sample). Generated as C and compiled
    on first use (cached by content), then kept for the process.

    Parameters
    ----------
    robot : Robot
        The arm.
    fold_parameters : bool
        Fold ``robot``'s own inertial parameters into the expressions as constants
        (the ``params`` input is then ignored): UR5's step shrinks from 8694 to 5393
        instructions, at the price of one compilation per parameter set.

    Raises
    ------
    KernelError
        If the symbolic kernel cannot be built or run.
    CompilationError
        If no C compiler is found or it fails.
    """
    key = _step_key(robot, fold_parameters)
    step = _compiled_steps.get(key)
    if step is None:
        dynamics = symbolic_dynamics(robot.model)
        n = robot.nq
        q, v, tau = (ca.SX.sym(port, n) for port in ("q", "v", "tau"))
        h, params = ca.SX.sym("h"), ca.SX.sym("params", dynamics.params.shape[0])
        inertias = ca.DM(dynamics.params) if fold_parameters else params
        q_next, v_next = rk4_step(lambda qs, vs, _: dynamics.aba(qs, vs, tau, inertias), q, v, h)
        squares = ca.vertcat(ca.dot(q_next, q_next) + ca.dot(v_next, v_next), ca.dot(tau, tau))
        symbolic = ca.Function(
            "rk4_step_folded" if fold_parameters else "rk4_step",
            [q, v, tau, h, params],
            [q_next, v_next, squares],
            ["q", "v", "tau", "h", "params"],
            ["q_next", "v_next", "squares"],
        )
        step = _compiled_steps[key] = compile_function(symbolic, flags=_native_flags())
    return step


#: The compiled step's bound arrays q, v, tau (inputs), q_next, v_next, squares (outputs),
#: its trigger and the number of steps per sample after the first.
HotStep = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    Callable[[], None],
    int,
]


def _run_hot_step(
    hot: HotStep, q: NDArray[np.float64], v: NDArray[np.float64], torque: NDArray[np.float64]
) -> None:
    """One sample period of the compiled step from ``(q, v)`` under the held ``torque``.

    The result is left in the step's output arrays ``hot[3]`` (q [rad]), ``hot[4]``
    (v [rad/s]) and ``hot[5]`` (the squares ‖[q; v]‖², ‖torque‖²).
    """
    in_q, in_v, in_tau, out_q, out_v, _, trigger, more = hot
    # `[...] =` copies into an array in half the time of `[:] =`
    in_q[...] = q
    in_v[...] = v
    in_tau[...] = torque
    trigger()
    if more:
        for _ in range(more):
            in_q[...] = out_q
            in_v[...] = out_v
            trigger()


class PinocchioPlant(Plant):
    """The arm's own Pinocchio model, integrated by RK4 or RK45 (``pinocchio.aba``).

    Parameters
    ----------
    robot : Robot
        The true arm (the plant never modifies it; changes act on copies).
    dt : float
        Sample period [s].
    substeps : int
        RK4 steps per sample period.
    integrator : {"rk4", "rk45"}
        Fixed-step classical Runge-Kutta, or adaptive Dormand-Prince restarted at every
        sample.
    rtol, atol : float
        Tolerances of ``"rk45"``.
    step : {"auto", "compiled", "numeric"}
        Evaluation of the held-torque RK4 step: one compiled call of the whole step
        (``compiled_rk4_step``); ``"auto"`` (the default) falls back to ``"numeric"``
        when the symbolic kernel or the C compiler is unavailable, ``"compiled"`` raises
        then; ``"numeric"``: the reference, RK4 over ``pinocchio.aba`` in Python. The
        two agree to rounding (≤ 1e-12 over a 2 s run). RK45 and continuous evaluation
        always take the numeric path.

    Raises
    ------
    KernelError, CompilationError
        With ``step="compiled"``, at the first step, if the step cannot be compiled.
    """

    engine: ClassVar[str] = "pinocchio"
    integrators: ClassVar[tuple[str, ...]] = ("rk4", "rk45")
    supports_stage_torque: ClassVar[bool] = True

    def __init__(
        self,
        robot: Robot,
        *,
        dt: float = 1e-3,
        substeps: int = 1,
        integrator: str = "rk4",
        rtol: float = 1e-9,
        atol: float = 1e-11,
        step: str = "auto",
    ):
        super().__init__(robot, dt=dt, substeps=substeps)
        if integrator not in self.integrators:
            raise InvalidArgument(f"integrator must be 'rk4' or 'rk45'; got {integrator!r}")
        if step not in STEPS:
            raise InvalidArgument(
                f"step must be one of {', '.join(map(repr, STEPS))}; got {step!r}"
            )
        self.step = step
        # The compiled step bound to its buffers (built at the first held-torque RK4 step),
        # and whether the current inertias allow it (an arm of other kinematics does not).
        self._fast: BufferedFunction | None = None
        self._hot: HotStep | None = None
        self._steps: dict[str, BufferedFunction] = {}
        self._kind = "own"  # "own": the robot's inertias (folded in), or "generic"
        self._fast_ok = step != "numeric" and integrator == "rk4"
        self._unavailable = False  # "auto" found no kernel or compiler
        self._params = self._own = dynamic_parameters(robot.model)
        self._own_signature: bytes | None = None
        self.integrator = integrator
        self.rtol, self.atol = check_positive("rtol", rtol), check_positive("atol", atol)
        self._model, self._data = robot.model, robot.data
        # Joint coordinates -> Pinocchio's configuration (None: they are the same).
        self._configuration = robot.configuration if robot.has_continuous_joints else None
        self._q = self._v = np.zeros(robot.nq)

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint positions now [rad or m]."""
        return self._q

    @property
    def v(self) -> NDArray[np.float64]:
        """Joint velocities now [rad/s or m/s]."""
        return self._v

    def _set_state(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        self._q, self._v = q, v

    def set_inertias(self, robot: Robot) -> None:
        """Integrate ``robot``'s own Pinocchio model from now on.

        The inertias are read from ``robot.model`` now (10 floats a body): edited in place
        since the plant was built, they are integrated as edited. Its kinematics are taken
        to be the plant's own when ``robot`` is the plant's robot (edit a robot through its
        methods, which return new robots, not its model in place).
        """
        self._model, self._data = robot.model, robot.data
        if self.step == "numeric" or self.integrator != "rk4" or self._unavailable:
            return
        # The compiled step has the plant's kinematics built in: another arm of the same
        # number of joints (which Pinocchio accepts) is integrated numerically.
        if robot is self.robot:  # every reset: no signature to compare
            self._fast_ok = True
        else:
            self._fast_ok = robot.kinematic_signature() == self._signature()
            if not self._fast_ok:
                self._hot = None
                return
        self._params = dynamic_parameters(robot.model)
        # The plant's own inertias: the step with them folded in; others: the generic.
        self._kind = "own" if np.array_equal(self._params, self._own) else "generic"
        self._bind(self._steps.get(self._kind))

    def _signature(self) -> bytes:
        """The plant's kinematic signature (computed once)."""
        if self._own_signature is None:
            self._own_signature = self.robot.kinematic_signature()
        return self._own_signature

    def __getstate__(self) -> dict[str, object]:
        """Pickle without the bound compiled steps (a worker process binds its own)."""
        state = dict(self.__dict__)
        state.update(_fast=None, _hot=None, _steps={})
        return state

    @property
    def compiled(self) -> bool:
        """Whether the held-torque RK4 step runs compiled (known after the first step)."""
        return self._hot is not None

    def _bind(self, fast: BufferedFunction | None) -> None:
        """Make ``fast`` (or nothing: build it at the next step) the step in use."""
        self._fast = fast
        if fast is None:
            self._hot = None
            return
        fast.set_input(4, self._params)
        # The arrays and the trigger the hot path touches, in one tuple (one attribute
        # look-up per sample).
        inputs, outputs = fast.inputs, fast.outputs
        self._hot = (
            *(inputs[0], inputs[1], inputs[2], outputs[0], outputs[1], outputs[2]),
            fast.trigger,
            self.substeps - 1,
        )

    def _compiled_step(self) -> HotStep | None:
        """The compiled step bound to buffers, built on first use; None: use the reference."""
        fold = self._kind == "own"
        # A step this process already compiled needs neither the kernel nor a compiler
        # (looking for them costs about 1 ms, a tenth of a 2-s run).
        function = _compiled_steps.get(
            (self._signature(), self._own.tobytes() if fold else None)  # as _step_key
        )
        # "auto" never starts the symbolic kernel's first build (minutes): without a
        # built kernel it keeps the numeric reference.
        if function is None and self.step == "auto" and not kernel_is_built():
            self._fast_ok, self._unavailable = False, True
            return None
        try:
            function = function or compiled_rk4_step(self.robot, fold_parameters=fold)
        except (KernelError, CompilationError):
            if self.step == "compiled":
                raise
            self._fast_ok, self._unavailable = False, True  # "auto": the reference
            return None
        fast = self._steps[self._kind] = BufferedFunction(function)
        fast.set_input(3, np.array([self.dt / self.substeps]))
        self._bind(fast)
        return self._hot

    def check_change(self, robot: Robot) -> None:
        """Accept any arm with the same number of joints (Pinocchio takes any model)."""
        if robot.nq != self.nq:
            raise InvalidArgument(
                f"PlantChange.robot has {robot.nq} joints; the plant has {self.nq}"
            )

    def advance(
        self, torque: NDArray[np.float64], stage_torque: StageTorque | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One sample period of RK4 (``substeps`` steps) or RK45; see :meth:`Plant.advance`.

        The held-torque RK4 branch is the hot path of the Python loop: no check or
        allocation beyond the physics.
        """
        hot = self._hot
        if hot is None and self._fast_ok and stage_torque is None:
            hot = self._compiled_step()
        if hot is not None and stage_torque is None:
            _run_hot_step(hot, self._q, self._v, torque)
            q = self._q = hot[3].copy()
            v = self._v = hot[4].copy()
            self._samples += 1
            return q, v
        if self.integrator == "rk45":
            self._rk45(torque, stage_torque)
        elif stage_torque is None:
            model, data, aba = self._model, self._data, self._aba()
            q, v, h = self._q, self._v, self.dt / self.substeps

            def acceleration(qs: NDArray, vs: NDArray, _: int) -> NDArray:
                return aba(model, data, qs, vs, torque)

            for _ in range(self.substeps):
                q, v = rk4_step(acceleration, q, v, h)
            self._q, self._v = q, v
        else:
            self._rk4_staged(torque, stage_torque)
        self._samples += 1
        return self._q, self._v

    def advance_into(
        self, torque: NDArray[np.float64], q: NDArray[np.float64], v: NDArray[np.float64]
    ) -> list[float]:
        """One sample period under the held ``torque``, the new state written into ``q``, ``v``.

        The hot path of the Python loop's plain runs (:func:`fbl_pin.simulate`): the loop
        passes the rows of its histories, which the plant keeps as its state (they must not
        be written afterwards), and reads the divergence checks' squares from the
        compiled step instead of computing them.

        Parameters
        ----------
        torque : numpy.ndarray, shape (nq,)
            Joint torque held over the period [N m].
        q, v : numpy.ndarray, shape (nq,)
            Receive the state at the end of the period [rad, rad/s].

        Returns
        -------
        [state, torque] : list of float
            ‖[q; v]‖² of the new state and ‖torque‖², non-finite for a non-finite state or
            torque. On a non-finite torque the compiled step has stepped (the numeric
            reference has not): the loop, which stops there, puts the plant back
            (``_rewind``).
        """
        hot = self._hot
        if hot is None and self._fast_ok:
            hot = self._compiled_step()
        if hot is None:  # the numeric reference (RK4 or RK45)
            torque_square = float(torque.dot(torque))
            if not torque_square < math.inf:  # the loop stops: no step (RK45 would fail)
                return [math.nan, torque_square]
            q_new, v_new = self.advance(torque)
            q[...] = q_new
            v[...] = v_new
            return [float(q_new.dot(q_new) + v_new.dot(v_new)), torque_square]
        _run_hot_step(hot, self._q, self._v, torque)
        q[...] = hot[3]
        v[...] = hot[4]
        self._q, self._v = q, v
        self._samples += 1
        return hot[5].tolist()

    def _rewind(self, q: NDArray[np.float64], v: NDArray[np.float64], samples: int) -> None:
        """Put the plant back at ``(q, v)`` after ``samples`` periods (a refused step)."""
        self._q, self._v, self._samples = q, v, samples

    def _rk4_staged(self, first: NDArray[np.float64], stage_torque: StageTorque) -> None:
        """RK4 whose torque is evaluated at every stage but the period's first."""
        q, v, h = self._q, self._v, self.dt / self.substeps
        for step in range(self.substeps):
            staged = self._staged(
                stage_torque, self.time + step * h, h, first if step == 0 else None
            )
            q, v = rk4_step(staged, q, v, h)
        self._q, self._v = q, v

    def _staged(
        self,
        stage_torque: StageTorque,
        start: float,
        h: float,
        first: NDArray[np.float64] | None,
    ) -> Callable[[NDArray, NDArray, int], NDArray]:
        """q̈ of a step from ``start`` [s] whose torque is evaluated at every stage.

        ``first``, when given, is the torque of the step's first stage (already evaluated by
        the loop at the sample).
        """
        model, data, aba = self._model, self._data, self._aba()

        def acceleration(qs: NDArray, vs: NDArray, stage: int) -> NDArray:
            if stage == 0 and first is not None:
                return aba(model, data, qs, vs, first)
            return aba(model, data, qs, vs, stage_torque(start + 0.5 * h * stage, qs, vs))

        return acceleration

    def _aba(self) -> Callable[..., NDArray[np.float64]]:
        """``pinocchio.aba``, taking joint coordinates (itself without continuous joints)."""
        configuration = self._configuration
        if configuration is None:
            return pin.aba

        def aba(
            model: pin.Model, data: pin.Data, qs: NDArray, vs: NDArray, tau: NDArray
        ) -> NDArray:
            return pin.aba(model, data, configuration(qs), vs, tau)

        return aba

    def _rk45(self, held: NDArray[np.float64], stage_torque: StageTorque | None) -> None:
        """Dormand-Prince from the sample's start to its end (restarted every sample)."""
        from scipy.integrate import solve_ivp  # SciPy only for RK45 (0.3 s to import)

        model, data, nq, aba = self._model, self._data, self.nq, self._aba()

        def rhs(t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
            qs, vs = x[:nq], x[nq:]
            applied = held if stage_torque is None else stage_torque(t, qs, vs)
            return np.concatenate([vs, aba(model, data, qs, vs, applied)])

        start = self.time
        solution = solve_ivp(
            rhs,
            (start, (self._samples + 1) * self.dt),
            np.concatenate([self._q, self._v]),
            method="RK45",
            rtol=self.rtol,
            atol=self.atol,
        )
        if not solution.success:
            raise diverged(start, self._q, self._v, f"RK45 failed: {solution.message}")
        self._q, self._v = solution.y[:nq, -1].copy(), solution.y[nq:, -1].copy()
