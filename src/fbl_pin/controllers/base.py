"""The interface shared by every controller."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Hashable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidArgument
from ..gains import Gains


class Controller(ABC):
    """A control law: measured state and reference in, joint torque out.

    Model-based, symbolic, compiled and neural controllers all implement this interface, so
    the simulator and the command line treat them alike. The reference is that of the
    controlled output: joint positions for joint-space laws, a Cartesian point for
    task-space laws (see :meth:`output`).

    Attributes
    ----------
    name : str
        Short name used in results and plots (e.g. ``"ctc"``).
    nq : int
        Number of joints the law drives.
    output_dimension : int
        Size of the controlled output (``nq`` for joint-space laws).
    joint_space : bool
        Whether the output is the joint positions themselves.
    """

    name: str = "controller"
    nq: int
    output_dimension: int
    #: Whether the output is the joint positions themselves (False in task space).
    joint_space: bool = True
    #: Names of the output components in task space (joint names are used otherwise).
    output_labels: tuple[str, ...] = ()
    #: The sample time [s] the law was built for, if it needs one (it learns from the
    #: differences of its samples); the simulator then refuses any other.
    sample_time: float | None = None

    @abstractmethod
    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Joint torque for the measured state and the reference at this instant.

        Parameters
        ----------
        q, v : numpy.ndarray, shape (nq,)
            Measured joint positions [rad] and velocities [rad/s].
        y_desired, dy_desired, ddy_desired : numpy.ndarray, shape (output_dimension,)
            Desired output, its velocity and acceleration.

        Returns
        -------
        numpy.ndarray, shape (nq,)
            Joint torque τ [N m].

        Notes
        -----
        Called once per sample by the simulator: implementations validate nothing here
        (the simulator validated the shapes once) and avoid allocations where they can.
        """

    def output(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Controlled output y = h(q) at joint positions ``q``; a copy of ``q`` by default."""
        return np.array(q, dtype=float)

    def symbolic(self) -> Controller:
        """The same law as a CasADi Function, for code generation and the compiled simulator.

        Laws with a CasADi form return a :class:`~fbl_pin.SymbolicLaw` (a
        controller itself); the interface names the base class so that it does not depend
        on its subclass.

        Raises
        ------
        InvalidArgument
            If this law has no symbolic form.
        """
        raise InvalidArgument(f"controller {self.name!r} has no CasADi form")

    def symbolic_version(self) -> Hashable:
        """A token that changes whenever :meth:`symbolic` would give another law.

        Compiled forms are cached per controller and version: a network retrained in place
        gets a new version, hence a new compiled law. Model-based laws never change.
        """
        return None

    def run_report(self) -> dict[str, Any]:
        """What the controller observed during the last run, for :attr:`Results.info`.

        JSON-serialisable; empty by default. Learned controllers report, for instance, how
        often their inputs left the region their network was trained on.
        """
        return {}

    def reset(self) -> None:  # noqa: B027 (a no-op is the right default)
        """Forget any internal state (filters, integrators, learning buffers)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, nq={self.nq})"


def check_gains(gains: Gains | None, dimension: int) -> Gains:
    """Return ``gains`` (defaults when ``None``) after checking its dimension."""
    if gains is None:
        return Gains.from_natural_frequency(dimension)
    if not isinstance(gains, Gains):
        raise InvalidArgument(f"gains must be a fbl_pin.Gains; got {type(gains).__name__}")
    if gains.dimension != dimension:
        raise InvalidArgument(
            f"gains have the wrong dimension; expected {dimension} instead of {gains.dimension}"
        )
    return gains
