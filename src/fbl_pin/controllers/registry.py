"""The one registry of control laws: every law is declared here once, by name.

The command line's choices, :func:`make_controller`, code generation, the compiled loop
and the robustness study all read :data:`LAWS`, so a new law is one file in this package
plus one :class:`Law` entry below.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_vector
from ..exceptions import InvalidArgument, NetworkMismatch
from ..gains import Gains
from ..robot import Robot
from .base import Controller
from .mid_sample import check_sampling, with_sampling

# Each builder imports its law's module when the law is built, so that reading LAWS (the
# command line's choices) does not import every law and what it needs (SciPy for the
# neural laws).
if TYPE_CHECKING:
    from ..neural import AffineNeuralModel, NeuralModel

    #: What a law's network is: a NeuralModel (NCTC role) or an AffineNeuralModel (NFL role).
    Network: TypeAlias = NeuralModel | AffineNeuralModel
NetworkRole = Literal["nctc", "nfl", "nfl-literal"]


@dataclass(frozen=True)
class LawRequest:
    """What :func:`make_controller` hands a law's builder (already checked).

    Attributes
    ----------
    robot : Robot
        The controller's model of the arm.
    gains : Gains or None
        Outer-loop gains; the law's defaults when ``None``.
    compiled : bool or None
        Evaluate through generated C; ``None`` keeps the law's default.
    frame : str or None
        Controlled frame of a task-space law.
    network : NeuralModel or AffineNeuralModel or None
        The trained network of a neural law.
    dt : float
        Sample time of the loop [s].
    output : {"position", "orientation", "pose"} or None
        Output of a task-space law; ``None`` keeps the law's default.
    posture : numpy.ndarray or None
        Joint posture [rad or m] of a task-space law's null-space task.
    dls_damping : float or None
        λ² of damped least squares in a task-space law; ``None`` for the exact inverse.
    """

    robot: Robot
    gains: Gains | None
    compiled: bool | None
    frame: str | None
    network: Network | None
    dt: float
    output: str | None = None
    posture: NDArray[np.float64] | None = None
    dls_damping: float | None = None


@dataclass(frozen=True)
class Law:
    """One control law of the registry.

    Attributes
    ----------
    name : str
        Name on the command line, in results and in generated C (e.g. ``"fl-thesis"``).
    description : str
        One line: what the law is.
    build : callable
        ``build(request) -> Controller``.
    network : {"nctc", "nfl"} or None
        The role of the trained network the law needs, if any (``fbl-pin train --role``).
    task_space : bool
        The law controls a frame (it takes ``frame`` and needs ``q0``).
    needs_sample_time : bool
        The law learns from the differences of its samples, so it is built for one ``dt``.
    casadi_form : bool
        The law has a fixed CasADi Function: it runs in the compiled loop, in generated C
        and in the robustness study.
    takes_compiled : bool
        The law can be evaluated either way, numerically or through generated C
        (``make_controller(..., compiled=...)``, ``--compiled`` on the command line).
    """

    name: str
    description: str
    build: Callable[[LawRequest], Controller]
    network: NetworkRole | None = None
    task_space: bool = False
    needs_sample_time: bool = False
    casadi_form: bool = True
    takes_compiled: bool = False


def _pd(gravity: bool) -> Callable[[LawRequest], Controller]:
    def build(r: LawRequest) -> Controller:
        from .pd import PD

        return PD(r.robot, r.gains, gravity_compensation=gravity)

    return build


def _ctc(r: LawRequest) -> Controller:
    from .computed_torque import ComputedTorque, SymbolicComputedTorque

    if r.compiled:
        return SymbolicComputedTorque(r.robot, r.gains, compiled=True)
    return ComputedTorque(r.robot, r.gains)


def _fl(feedforward: bool) -> Callable[[LawRequest], Controller]:
    def build(r: LawRequest) -> Controller:
        from .feedback_linearization import FeedbackLinearization

        return FeedbackLinearization(
            r.robot, r.gains, feedforward=feedforward, compiled=r.compiled is not False
        )

    return build


def _fl_task(r: LawRequest) -> Controller:
    from .feedback_linearization import FeedbackLinearization

    frame = r.frame or r.robot.frame_names()[-1]
    legacy = r.output is None and r.posture is None and r.dls_damping is None
    if legacy and r.robot.nq <= 3:  # as many position components as joints: square FL
        return FeedbackLinearization(
            r.robot, r.gains, frame=frame, compiled=r.compiled is not False
        )
    from .task_space import NumericTaskSpaceControl, TaskSpaceControl

    options: dict[str, Any] = {
        "frame": frame,
        "output": r.output or "position",
        "posture": r.posture,
        "damping": r.dls_damping,
    }
    if r.compiled is False:  # numeric Pinocchio
        return NumericTaskSpaceControl(r.robot, r.gains, **options)
    return TaskSpaceControl(r.robot, r.gains, compiled=True, **options)


def _nctc(r: LawRequest) -> Controller:
    from ..neural import NeuralModel
    from .neural_computed_torque import NeuralComputedTorque

    assert isinstance(r.network, NeuralModel)  # checked by make_controller
    return NeuralComputedTorque(r.network, r.gains, continuous=r.robot.continuous_joints)


def _nctc_online(r: LawRequest) -> Controller:
    from ..neural import NeuralModel
    from .online_retraining import OnlineNeuralComputedTorque

    assert isinstance(r.network, NeuralModel)  # checked by make_controller
    if r.robot.has_continuous_joints:
        raise InvalidArgument(
            f"controller 'nctc-online' does not support continuous joints yet ({r.robot.name!r} "
            "has some): it differentiates measured positions, which would jump by 2π at ±π; "
            "use 'nctc'"
        )
    return OnlineNeuralComputedTorque(r.network, r.gains, dt=r.dt)


def _nfl(feedforward: bool) -> Callable[[LawRequest], Controller]:
    def build(r: LawRequest) -> Controller:
        from ..neural import AffineNeuralModel
        from .neuro_feedback_linearization import NeuroFeedbackLinearization

        assert isinstance(r.network, AffineNeuralModel)  # checked by make_controller
        return NeuroFeedbackLinearization(
            r.network, r.gains, feedforward=feedforward, continuous=r.robot.continuous_joints
        )

    return build


def _through_c(controller: Controller, compiled: bool | None) -> Controller:
    """``controller``, or its CasADi form evaluated through generated C when compiled."""
    from .symbolic_law import symbolic_form

    if not compiled:
        return controller
    law = symbolic_form(controller)
    return law.with_law(law.law, compiled=True)


def _adaptive(r: LawRequest) -> Controller:
    from .adaptive import AdaptiveComputedTorque

    return _through_c(AdaptiveComputedTorque(r.robot, r.gains, dt=r.dt), r.compiled)


def _robust(r: LawRequest) -> Controller:
    from .robust import RobustComputedTorque

    return _through_c(RobustComputedTorque(r.robot, r.gains, dt=r.dt), r.compiled)


def _nn_adaptive(r: LawRequest) -> Controller:
    from .nn_adaptive import NeuralAdaptiveController

    return _through_c(NeuralAdaptiveController(r.robot, r.gains, dt=r.dt), r.compiled)


def _nfl_literal(r: LawRequest) -> Controller:
    from ..neural import NeuralModel
    from .literal_nfl import LiteralNeuroFeedbackLinearization

    assert isinstance(r.network, NeuralModel)  # checked by make_controller
    if r.robot.has_continuous_joints:
        raise InvalidArgument(
            f"controller 'nfl-literal' does not support continuous joints yet ({r.robot.name!r} "
            "has some): its network takes the raw angles and the unwrapped error y_d - q, "
            "which jump by 2π at ±π; use 'nfl'"
        )
    return LiteralNeuroFeedbackLinearization(r.network, r.gains)


#: Every law, by name, in the order the command line lists them.
LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law("pd", "PD on the joint error", _pd(False)),
        Law("pd-gravity", "PD plus the model's gravity torque", _pd(True)),
        Law(
            "ctc",
            "computed torque, M(q) u + H(q, q̇) (thesis eq. 3.14)",
            _ctc,
            takes_compiled=True,
        ),
        Law(
            "fl",
            "feedback linearization of q with feedforward q̈_d",
            _fl(True),
            takes_compiled=True,
        ),
        Law(
            "fl-thesis",
            "feedback linearization of q, outer loop K_D ė + K_p e (thesis eq. 4.42)",
            _fl(False),
            takes_compiled=True,
        ),
        Law(
            "fl-task",
            "feedback linearization of a frame's position, orientation or pose (task space; "
            "operational-space control with a null-space posture task when redundant)",
            _fl_task,
            task_space=True,
            takes_compiled=True,
        ),
        Law(
            "nctc",
            "neural computed torque (a trained network replaces M u + H)",
            _nctc,
            network="nctc",
        ),
        Law(
            "nctc-online",
            "neural computed torque that keeps retraining on recent measurements",
            _nctc_online,
            network="nctc",
            needs_sample_time=True,
            casadi_form=False,
        ),
        Law(
            "nfl",
            "neuro feedback linearization (a network replaces α(x) + β(x) v), K_D ė + K_p e",
            _nfl(False),
            network="nfl",
        ),
        Law(
            "nfl-ff",
            "neuro feedback linearization with feedforward ÿ_d + K_D ė + K_p e",
            _nfl(True),
            network="nfl",
        ),
        Law(
            "adaptive",
            "Slotine-Li adaptive computed torque, inertial parameters estimated online",
            _adaptive,
            needs_sample_time=True,
            takes_compiled=True,
        ),
        Law(
            "robust",
            "Spong's robust computed torque (boundary layer, stated uncertainty bound)",
            _robust,
            takes_compiled=True,
        ),
        Law(
            "nn-adaptive",
            "neural network tuned online by a Lyapunov law (Lewis), no offline training",
            _nn_adaptive,
            needs_sample_time=True,
            takes_compiled=True,
        ),
        Law(
            "nfl-literal",
            "the thesis's NFL read literally: a black-box network (q, q̇, v) → τ, K_D ė + K_p e",
            _nfl_literal,
            network="nfl-literal",
            casadi_form=False,  # a reading shown beside NFL: kept out of codegen and sweeps
        ),
    )
}


def law_names(*, casadi_form: bool | None = None, task_space: bool | None = None) -> list[str]:
    """Names of the registered laws, optionally only those with (or without) a property.

    Parameters
    ----------
    casadi_form : bool, optional
        Keep only the laws that have (``True``) or lack (``False``) a fixed CasADi form.
    task_space : bool, optional
        Keep only the task-space (``True``) or joint-space (``False``) laws.
    """
    return [
        law.name
        for law in LAWS.values()
        if (casadi_form is None or law.casadi_form == casadi_form)
        and (task_space is None or law.task_space == task_space)
    ]


def get_law(name: str) -> Law:
    """The registered law called ``name``.

    Raises
    ------
    InvalidArgument
        If no law has that name (the message lists the names).
    """
    law = LAWS.get(name) if isinstance(name, str) else None
    if law is None:
        raise InvalidArgument(f"unknown controller {name!r}; choose one of {list(LAWS)}")
    return law


def make_controller(
    name: str,
    robot: Robot,
    gains: Gains | None = None,
    *,
    compiled: bool | None = None,
    frame: str | None = None,
    network: str | Path | Network | None = None,
    dt: float = 1e-3,
    output: str | None = None,
    posture: ArrayLike | None = None,
    dls_damping: float | None = None,
    sampling: str = "zoh",
) -> Controller:
    """Build the registered controller called ``name`` on the model ``robot``.

    Parameters
    ----------
    name : str
        One of :data:`LAWS` (``fbl-pin simulate --help`` lists them).
    robot : Robot
        The controller's model of the arm (its estimate; pass the plant for an exact
        model). For a neural law, the arm its network must have been trained for.
    gains : Gains, optional
        Outer-loop gains; defaults of each law when ``None``.
    compiled : bool, optional
        For ``ctc`` and the ``fl`` family: evaluate the law through generated, compiled C.
        ``None`` keeps each law's default (numeric Pinocchio for ``ctc``, C for ``fl``).
    frame : str, optional
        Frame whose position a task-space law controls; the model's last frame by default.
    network : str, Path, NeuralModel or AffineNeuralModel, optional
        The trained network of a neural law: a file written by ``fbl-pin train``, or the
        model itself.
    dt : float
        Sample time [s] of the loop (used by laws that learn from their samples).
    output : {"position", "orientation", "pose"}, optional
        For ``fl-task``: the frame's position [m], orientation (rotation vector [rad]) or
        pose. Default: position; on arms of at most 3 joints without ``posture``, the
        first ``nq`` of its (x, z, y) components (square feedback linearization).
    posture : array_like, shape (nv,), optional
        For ``fl-task``: joint posture [rad or m] of the null-space task
        (:class:`~fbl_pin.TaskSpaceControl`); none: the null space is only damped.
    dls_damping : float, optional
        For ``fl-task``: λ² of damped least squares instead of the exact inverse and its
        :class:`~fbl_pin.SingularDecoupling` check.
    sampling : {"zoh", "mid-sample"}
        ``"zoh"``: the law at the sampling instant, held for the sample. ``"mid-sample"``:
        the law at the state and reference predicted half a sample ahead with this
        model, which cancels the hold's first-order error
        (:class:`~fbl_pin.MidSamplePrediction`; it is then built for ``dt``).

    Raises
    ------
    InvalidArgument
        If ``name`` is unknown, a network is missing or given where none is used, or a
        frame is given to a joint-space law.
    NetworkNotFound, NetworkMismatch
        If the network file is missing or was trained for another robot or role.

    Examples
    --------
    Computed torque on the thesis's arm, holding it at rest at q = 0 (both links
    horizontal): the torque is the gravity torque alone, τ₁ = (m₁ + m₂) g l₁ + m₂ g l₂ =
    5 · 9.81 · 1 + 3 · 9.81 · 1.5 = 93.195 N m, τ₂ = m₂ g l₂ = 44.145 N m.

    >>> import numpy as np
    >>> from fbl_pin import load_robot, make_controller
    >>> ctc = make_controller("ctc", load_robot("two_link"))
    >>> rest = np.zeros(2)
    >>> print(ctc.compute(rest, rest, rest, rest, rest).round(6))
    [93.195 44.145]
    """
    law = get_law(name)
    check_sampling(sampling)
    if not isinstance(robot, Robot):
        raise InvalidArgument(f"robot must be a fbl_pin.Robot; got {type(robot).__name__}")
    if frame is not None and not law.task_space:
        raise InvalidArgument(
            f"controller {name!r} controls the joints; frame applies to 'fl-task'"
        )
    for option, value in (("output", output), ("posture", posture), ("dls_damping", dls_damping)):
        if value is not None and not law.task_space:
            raise InvalidArgument(
                f"controller {name!r} controls the joints; {option} applies to 'fl-task'"
            )
    posture_vector = None if posture is None else check_vector("posture", posture)
    model: Network | None = None
    if law.network is None:
        if network is not None:
            raise InvalidArgument(f"controller {name!r} uses no network; drop --network")
    else:
        model = _network(law, robot, network)
    controller = law.build(
        LawRequest(robot, gains, compiled, frame, model, dt, output, posture_vector, dls_damping)
    )
    return with_sampling(controller, robot, dt, sampling)


def _network(law: Law, robot: Robot, network: str | Path | Network | None) -> Network:
    """The checked network of a neural law, loaded from its file if given as a path."""
    from ..neural import AffineNeuralModel, NeuralModel, load_network

    role = law.network
    assert role is not None  # make_controller asks only neural laws for a network
    if network is None:
        raise InvalidArgument(
            f"controller {law.name!r} needs a trained network: pass --network PATH "
            f"(write one with `fbl-pin train --robot {robot.name} --role {role} --out PATH`)"
        )
    if isinstance(network, str | Path):
        return load_network(Path(network), robot=robot.name, n_joints=robot.nq, role=role)
    expected = AffineNeuralModel if role == "nfl" else NeuralModel
    if not isinstance(network, expected):
        raise NetworkMismatch(
            f"controller {law.name!r} needs a {expected.__name__} ({role} network); got "
            f"{type(network).__name__}"
        )
    return network
