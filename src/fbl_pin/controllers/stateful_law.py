"""Control laws with an internal state (adaptive estimates, online-tuned weights).

A stateful law is a CasADi Function with the ports of every symbolic law plus one more
input, ``state`` (the law's state at this sample), and one more output, ``state_next``
(its state at the next sample): (q, v, y_d, dy_d, ddy_d, kp, kv, params, state) ->
(tau, state_next). The state is therefore explicit, so the same Function runs in the
Python loop (this class keeps the state between calls), in the compiled closed loop (the C
loop carries it from sample to sample) and in generated C (the caller keeps it).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_vector
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..robot import Robot
from .symbolic_law import LAW_INPUTS, SymbolicLaw

#: Name of the state input of a stateful law (after :data:`LAW_INPUTS`).
STATE_INPUT = "state"
#: Input ports of a stateful law, in this order.
STATEFUL_LAW_INPUTS = (*LAW_INPUTS, STATE_INPUT)
#: Output ports of a stateful law, in this order.
STATEFUL_LAW_OUTPUTS = ("tau", "state_next")


class StateHistory(ABC):
    """A numeric controller whose CasADi form is stateful: it can adopt a run made elsewhere.

    The compiled loop runs the controller's :class:`StatefulLaw`, not the controller
    itself; it hands the state history back through :meth:`restore_state_history`, so that
    :meth:`~fbl_pin.Controller.run_report` describes that run and not a previous one.
    """

    @abstractmethod
    def restore_state_history(self, history: NDArray[np.float64]) -> None:
        """Adopt the law's state at every sample of a run, shape (samples + 1, state size)."""


def is_stateful(law: ca.Function) -> bool:
    """Whether ``law`` has the ports of a stateful law (:data:`STATEFUL_LAW_INPUTS`)."""
    return tuple(law.name_in()) == STATEFUL_LAW_INPUTS


class StatefulLaw(SymbolicLaw):
    """A :class:`SymbolicLaw` whose Function also maps the law's state to the next state.

    Each :meth:`compute` evaluates the torque with the current state and then replaces the
    state by ``state_next``; :meth:`reset` (called by the simulator at the start of every
    run) restores the initial state.

    Parameters
    ----------
    law : casadi.Function
        (q, v, y_d, dy_d, ddy_d, kp, kv, params, state) -> (tau, state_next).
    output : casadi.Function
        q -> y, the controlled output.
    robot : Robot or None
        The controller's model of the arm.
    gains : Gains
        Outer-loop gains, bound to ``kp`` and ``kv``.
    params : numpy.ndarray
        Numbers bound to the ``params`` port.
    initial_state : numpy.ndarray
        State at the start of a run (and after :meth:`reset`).
    name : str
        Controller name.
    sample_time : float
        Sample time [s] the state update is discretised for.
    state_labels : sequence of str
        One label per state entry (documentation of the state layout).
    compiled : bool
        Evaluate through generated, compiled C.
    """

    def __init__(
        self,
        law: ca.Function,
        output: ca.Function,
        robot: Robot | None,
        gains: Gains,
        params: NDArray[np.float64],
        initial_state: NDArray[np.float64],
        name: str,
        sample_time: float,
        state_labels: tuple[str, ...] = (),
        compiled: bool = False,
    ):
        if not is_stateful(law) or tuple(law.name_out()) != STATEFUL_LAW_OUTPUTS:
            raise InvalidArgument(
                f"law {law.name()!r} has ports {tuple(law.name_in())} -> "
                f"{tuple(law.name_out())}; expected {STATEFUL_LAW_INPUTS} -> "
                f"{STATEFUL_LAW_OUTPUTS}"
            )
        size = int(law.nnz_in(8))
        if int(law.nnz_out(1)) != size:
            raise InvalidArgument(
                f"law {law.name()!r}: state has {size} entries but state_next {int(law.nnz_out(1))}"
            )
        self._bind(law, output, robot, gains, params, name, None, compiled)
        self.dt = float(sample_time)  # [s]
        self.sample_time = self.dt
        self.initial_state = check_vector("initial_state", initial_state, size).copy()
        self.initial_state.setflags(write=False)
        self.state_labels = tuple(state_labels)
        self.reset()

    @property
    def state_size(self) -> int:
        """Number of entries of the law's state."""
        return int(self.initial_state.size)

    @property
    def state(self) -> NDArray[np.float64]:
        """The law's current state (a copy)."""
        return self._law.inputs[8].copy()

    def reset(self, state: ArrayLike | None = None) -> None:
        """Restore the initial state, or set ``state`` (shape (state_size,)).

        Raises
        ------
        InvalidArgument
            If ``state`` has the wrong size or is not finite.
        """
        value = self.initial_state if state is None else check_vector("state", state)
        if value.size != self.state_size:
            raise InvalidArgument(
                f"state has {value.size} entries; expected {self.state_size} "
                f"(controller {self.name!r})"
            )
        self._law.inputs[8][:] = value

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque of the law [N m]; the state advances to ``state_next``."""
        inputs = self._law.inputs
        inputs[0][:], inputs[1][:] = q, v
        inputs[2][:], inputs[3][:], inputs[4][:] = y_desired, dy_desired, ddy_desired
        self._law.trigger()
        inputs[8][:] = self._law.outputs[1]
        return self._law.outputs[0].copy()

    def with_law(
        self, law: ca.Function, name: str | None = None, *, compiled: bool | None = None
    ) -> StatefulLaw:
        """The same controller with another law of the same ports (e.g. loaded from C)."""
        return StatefulLaw(
            law,
            self.output_function,
            self.robot,
            self.gains,
            self.params,
            np.array(self.initial_state),
            name or self.name,
            self.dt,
            self.state_labels,
            self.compiled if compiled is None else compiled,
        )
