"""Control laws given as CasADi Functions, evaluated without CasADi's call overhead."""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .._buffered import BufferedFunction
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..lie import check_decoupling
from ..robot import Robot
from ..toolchain import compile_function
from .base import Controller, check_gains

#: Input ports every symbolic law has, in this order; outputs start with "tau".
LAW_INPUTS = ("q", "v", "y_d", "dy_d", "ddy_d", "kp", "kv", "params")


class SymbolicLaw(Controller):
    """A controller whose law is a CasADi Function with the ports ``LAW_INPUTS``.

    The gains and the inertial parameters are bound once; each sample copies the state and
    the reference into preallocated buffers and triggers the function (no numpy → DM
    conversion). The same object works for a Function built from SX expressions, one
    loaded from generated C (``fbl_pin.codegen``), or a neural network's export.

    Parameters
    ----------
    law : casadi.Function
        (q, v, y_d, dy_d, ddy_d, kp, kv, params) -> (tau, [decoupling]).
    output : casadi.Function
        q -> y, the controlled output.
    robot : Robot or None
        The controller's model of the arm, when it has one (neural laws have none).
    gains : Gains
        Outer-loop gains, bound to the ``kp`` and ``kv`` ports.
    params : numpy.ndarray
        Inertial parameters bound to the ``params`` port.
    name : str
        Controller name.
    max_condition : float, optional
        When given and the law outputs ``decoupling``, raise
        :class:`~fbl_pin.SingularDecoupling` if its condition number exceeds this.
    compiled : bool
        Evaluate the law through C generated from it and compiled by the system compiler
        (cached; 5-15x faster than CasADi's virtual machine on 6-9 joint arms), instead
        of CasADi's virtual machine. ``law`` stays the symbolic Function either way.

    Raises
    ------
    CompilationError
        With ``compiled=True``, if no C compiler is found or it fails.
    """

    def __init__(
        self,
        law: ca.Function,
        output: ca.Function,
        robot: Robot | None,
        gains: Gains,
        params: NDArray[np.float64],
        name: str,
        max_condition: float | None = None,
        compiled: bool = False,
    ):
        names = tuple(law.name_in())
        if names != LAW_INPUTS or law.name_out()[0] != "tau":
            raise InvalidArgument(
                f"law {law.name()!r} has ports {names} -> {law.name_out()}; expected "
                f"{LAW_INPUTS} -> ('tau', ...)"
            )
        self._bind(law, output, robot, gains, params, name, max_condition, compiled)

    def _bind(
        self,
        law: ca.Function,
        output: ca.Function,
        robot: Robot | None,
        gains: Gains,
        params: NDArray[np.float64],
        name: str,
        max_condition: float | None,
        compiled: bool,
    ) -> None:
        """Hold the law, its output map, gains and parameters, with buffered evaluation.

        The law's ports have been checked by the caller; the gains are checked here against
        the output's dimension.
        """
        self.law, self.output_function = law, output
        self.robot, self.name = robot, name
        self.nq = int(law.size1_in(0))
        self.output_dimension = int(output.size1_out(0))
        self.gains = check_gains(gains, self.output_dimension)
        self.params = np.asarray(params, dtype=float)
        self.max_condition = max_condition
        self._check = max_condition is not None and "decoupling" in law.name_out()
        self._max_condition = np.inf if max_condition is None else float(max_condition)
        self.compiled = compiled
        self._law = BufferedFunction(compile_function(law) if compiled else law)
        self._law.set_input(5, self.gains.kp)
        self._law.set_input(6, self.gains.kv)
        self._law.set_input(7, self.params)
        self._output = BufferedFunction(output)
        self._state = np.zeros(int(law.size1_in(0)) + int(law.size1_in(1)))
        # A is square, m x m: nq x nq for joint-space and square task-space FL, smaller for
        # a redundant task (the m x m matrix J M⁻¹ Jᵀ).
        self._decoupling_size = int(law.size1_out(1)) if self._check else 0
        self._det_sign = 0.0

    def reset(self) -> None:
        """Forget the sign of det A used to detect singularity crossings."""
        self._det_sign = 0.0

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque of the law [N m]; see :meth:`Controller.compute`.

        Raises
        ------
        SingularDecoupling
            When the decoupling matrix is checked and near-singular at this state.
        """
        inputs = self._law.inputs
        inputs[0][:], inputs[1][:] = q, v
        inputs[2][:], inputs[3][:], inputs[4][:] = y_desired, dy_desired, ddy_desired
        self._law.trigger()
        if self._check:
            n, size = q.shape[0], self._decoupling_size
            self._state[:n], self._state[n:] = q, v
            matrix = self._law.outputs[1].reshape(size, size, order="F")
            self._det_sign = check_decoupling(
                matrix, self._state, self._max_condition, self._det_sign
            )
        return self._law.outputs[0].copy()

    def output(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Controlled output y = h(q)."""
        self._output.inputs[0][:] = q
        self._output.trigger()
        return self._output.outputs[0].copy()

    def symbolic(self) -> SymbolicLaw:
        """Return ``self``: the controller already is a CasADi law."""
        return self

    def with_law(
        self, law: ca.Function, name: str | None = None, *, compiled: bool | None = None
    ) -> SymbolicLaw:
        """The same controller with another law of the same ports (e.g. loaded from C)."""
        return SymbolicLaw(
            law,
            self.output_function,
            self.robot,
            self.gains,
            self.params,
            name or self.name,
            self.max_condition,
            self.compiled if compiled is None else compiled,
        )


def symbolic_form(controller: Controller) -> SymbolicLaw:
    """``controller.symbolic()``, checked to be a :class:`SymbolicLaw`.

    Raises
    ------
    InvalidArgument
        If the law has no CasADi form (the message lists the laws that have one).
    """
    law = controller.symbolic()
    if not isinstance(law, SymbolicLaw):
        raise InvalidArgument(
            f"controller {controller.name!r} ({type(controller).__name__}).symbolic() returned "
            f"a {type(law).__name__}, not a SymbolicLaw"
        )
    return law


def parameter_free_law(name: str, ports: list[ca.SX], tau: ca.SX, gains: Gains) -> SymbolicLaw:
    """A :class:`SymbolicLaw` for a law without inertial parameters (PD, a trained network).

    Parameters
    ----------
    name : str
        Controller name (also the Function's, with ``-`` as ``_``).
    ports : list of casadi.SX
        Symbols of q, v, y_d, dy_d, ddy_d, kp, kv, in that order.
    tau : casadi.SX
        The torque expression.
    gains : Gains
        Outer-loop gains.
    """
    params = ca.SX.sym("params", 0)
    law = ca.Function(name.replace("-", "_"), [*ports, params], [tau], list(LAW_INPUTS), ["tau"])
    output = ca.Function("output", [ports[0]], [ports[0]], ["q"], ["y"])
    return SymbolicLaw(law, output, None, gains, np.zeros(0), name)
