"""The library's control laws as CasADi Functions ready for C: ports, baking, export.

A law here is the controller's own CasADi Function (``SymbolicComputedTorque.law``,
``FeedbackLinearization.law``) with ports (q, v, y_d, dy_d, ddy_d, kp, kv, params) -> tau.
Gains and inertial parameters can be *baked*: replaced by the numbers of the controller
and dropped from the ports, so the generated C folds them into constants.

Joint-space feedback linearization (``"fl"``, ``"fl-thesis"``) is generated in closed form
by default. For the output y = q the decoupling matrix is A = M⁻¹ and the drift
b = −M⁻¹ h exactly, so the law A⁻¹ (w − b) *is* M w + h = RNEA(q, v, w): the same torque
for 4-5x fewer instructions than the Lie-derivative expression (which solves a linear
system with the symbolic M⁻¹; 14x slower on Panda). ``lie_form=True`` keeps the
controller's expression verbatim. The two forms agree to rounding (relative 1e-11 at
random Panda states, where cond(M) reaches 1e4).

Stateful laws (``adaptive``, ``nn-adaptive``: an estimate or weights updated every sample)
have one more port each way, ``state`` in and ``state_next`` out; the caller keeps the
state and passes ``state_next`` back as ``state`` at the next sample (the header documents
the layout, ``law_config.h`` holds the initial state and the example carries it over its
samples). The update is discretised for the sample time the law was built for.

Robot, joint and frame names and the URDF path are untrusted text: they reach the
generated files only inside comments, escaped by
:func:`~fbl_pin.toolchain.identifiers.c_comment_text` (the header's comment is escaped by
:func:`~fbl_pin.toolchain.generate_c`, ``law_config.h`` here); C symbols are checked
identifiers and the one string literal is escaped by
:func:`~fbl_pin.toolchain.identifiers.c_string_literal`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .._files import output_folder
from .._validation import check_choice, check_positive
from ..controllers import (
    LAW_INPUTS,
    SymbolicComputedTorque,
    SymbolicLaw,
    law_names,
    make_controller,
    symbolic_form,
)
from ..controllers import LAWS as REGISTERED_LAWS
from ..controllers.mid_sample import mid_sample_function
from ..controllers.stateful_law import (
    STATEFUL_LAW_INPUTS,
    STATEFUL_LAW_OUTPUTS,
    StatefulLaw,
    is_stateful,
)
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import AffineNeuralModel, NeuralModel
from ..robot import Robot
from ..toolchain import CSource, c_identifier, check_c_identifier, generate_c
from ..toolchain.c_source import FLT_MAX, PRECISIONS, check_precision
from ..toolchain.identifiers import c_comment_text, c_string_literal

#: Laws that can be generated (every registered law with a CasADi form), with what each is.
LAWS: dict[str, str] = {
    name: REGISTERED_LAWS[name].description for name in law_names(casadi_form=True)
}

#: What the ``q`` port of a generated law takes: the joint angles (``"angles"``, nv
#: entries, what an encoder gives and what the rest of the library takes) or Pinocchio's
#: configuration (``"pinocchio"``, nq entries: (cos θ, sin θ) per continuous joint).
CONFIGURATIONS: tuple[str, ...] = ("angles", "pinocchio")

#: File name of the standalone C example shipped with the package.
EXAMPLE_SOURCE = "example_main.c"
#: Header binding the example to one generated law (written by :func:`export_law`).
EXAMPLE_CONFIG = "law_config.h"

_NOTES = {
    "q": "joint positions [rad]",
    "v": "joint velocities [rad/s]",
    "kp": "proportional gains K_p [1/s^2]",
    "kv": "derivative gains K_v [1/s]",
    "params": "inertial parameters, 10 per body (m, m c, I about the joint) [SI]",
    "tau": "joint torques [N m]",
    "decoupling": "decoupling matrix A = Lg Lf h (column-major)",
    "state": "the law's state at this sample (see the layout above)",
    "state_next": "the law's state at the next sample: pass it as state next time",
}


def law_controller(
    robot: Robot,
    law: str = "ctc",
    gains: Gains | None = None,
    *,
    frame: str | None = None,
    network: str | Path | NeuralModel | AffineNeuralModel | None = None,
    sampling: str = "zoh",
    dt: float = 1e-3,
) -> SymbolicLaw:
    """The symbolic controller (CasADi virtual machine, no C) behind a law name.

    Parameters
    ----------
    robot : Robot
        The controller's model of the arm.
    law : str
        Which law (one of :data:`LAWS`; the neural ones need ``network``).
    gains : Gains, optional
        Outer-loop gains; ω_n = 10 rad/s, ρ = 1 by default.
    frame : str, optional
        Frame whose position ``fl-task`` controls (the model's last frame by default);
        must be ``None`` for the joint-space laws.
    network : str, Path, NeuralModel or AffineNeuralModel, optional
        Trained network of the neural laws (a file written by ``fbl-pin train``).
    sampling : {"zoh", "mid-sample"}
        The law at the sampling instant, or at the state and reference predicted half a
        sample ahead (:class:`~fbl_pin.MidSamplePrediction`: a stateful law).
    dt : float
        Sample time [s] of the loop the law is generated for (the laws that learn from
        their samples, and the mid-sample prediction).

    Raises
    ------
    InvalidArgument
        If the law is unknown, ``frame`` is given to a joint-space law, a neural law has
        no network, or ``sampling`` is unknown.
    NetworkNotFound, NetworkMismatch
        If the network file is missing or was trained for another robot or role.
    """
    if law not in LAWS:
        raise InvalidArgument(f"unknown law {law!r}; choose one of {sorted(LAWS)}")
    controller = make_controller(
        law, robot, gains, compiled=False, frame=frame, network=network, dt=dt, sampling=sampling
    )
    return symbolic_form(controller)


def default_name(robot: Robot, law: str) -> str:
    """C identifier of a law: ``<robot>_<law>``, e.g. ``two_link_fl_thesis``."""
    return c_identifier(f"{robot.name}_{law}", fallback_prefix="law")


def law_function(
    robot: Robot,
    law: str = "ctc",
    gains: Gains | None = None,
    *,
    bake_gains: bool = False,
    bake_params: bool = False,
    frame: str | None = None,
    decoupling: bool = False,
    lie_form: bool = False,
    name: str | None = None,
    network: str | Path | NeuralModel | AffineNeuralModel | None = None,
    configuration: str = "angles",
    sampling: str = "zoh",
    dt: float = 1e-3,
) -> ca.Function:
    """A law as an SX Function with named ports, ready for :func:`~fbl_pin.codegen.generate_c`.

    Parameters
    ----------
    robot : Robot
        The controller's model of the arm (its inertias are the nominal ``params``).
    law : str
        Which law (one of :data:`LAWS`; the neural ones need ``network``).
    gains : Gains, optional
        Outer-loop gains (used when baked; ω_n = 10 rad/s, ρ = 1 by default).
    bake_gains : bool
        Replace ``kp`` and ``kv`` by the gains' numbers and drop those ports.
    bake_params : bool
        Replace ``params`` by the model's inertial parameters and drop that port.
    frame : str, optional
        Frame of ``fl-task`` (the model's last frame by default).
    decoupling : bool
        Also output the decoupling matrix (Lie-derivative forms only: ``fl-task``, or a
        joint-space FL with ``lie_form=True``), to monitor singularities.
    lie_form : bool
        For ``fl`` and ``fl-thesis``: keep the controller's Lie-derivative expression
        instead of the closed form RNEA(q, v, w) (see the module notes).
    name : str, optional
        Function (and C) name; :func:`default_name` by default.
    network : str or Path, optional
        Trained network file of the neural laws. Their Function has no ``params`` port
        (a network has no inertial parameters).
    configuration : {"angles", "pinocchio"}
        What the ``q`` port takes (:data:`CONFIGURATIONS`): the joint angles, nv entries
        (the default), or Pinocchio's configuration vector, nq entries, with (cos θ, sin θ)
        for each continuous joint (see :func:`pinocchio_configuration_port`). The same
        for an arm without continuous joints (nq = nv).
    sampling : {"zoh", "mid-sample"}
        ``"mid-sample"``: the law evaluated at the state and reference predicted half a
        sample ahead (:func:`~fbl_pin.controllers.mid_sample.mid_sample_function`); the
        Function is then stateful (ports ``state`` and ``state_next``: the previous torque,
        reference acceleration and a started flag; start from zeros).
    dt : float
        Sample time [s] the law is generated for (see :func:`law_controller`).

    Returns
    -------
    casadi.Function
        ``name(q, v, y_d, dy_d, ddy_d[, kp, kv][, params]) -> tau[, decoupling]``:
        q [rad] (or Pinocchio's configuration), v [rad/s], references of the controlled
        output (joint angles, or the frame's position [m] for ``fl-task``), kp [1/s²],
        kv [1/s], tau [N m].

    Raises
    ------
    InvalidArgument
        If the law is unknown, ``decoupling`` is asked of a closed-form law, ``network`` is
        given to a law that uses none, ``configuration`` is not one of
        :data:`CONFIGURATIONS`, or ``name`` (or the default one) is not a C identifier or
        is reserved (a C keyword, a standard-library name, one of CasADi's).
    """
    check_configuration(configuration)
    dt = check_positive("dt", dt)
    controller = law_controller(
        robot, law, gains, frame=frame, network=network, sampling=sampling, dt=dt
    )
    if name is None:
        name = check_c_identifier(
            default_name(robot, law), "the default name (<robot>_<law>; pass name to choose one)"
        )
    else:
        name = check_c_identifier(name, "name")
    closed_form = law in ("fl", "fl-thesis") and not lie_form
    stateful = is_stateful(controller.law)
    if decoupling and stateful:
        raise InvalidArgument(f"law {law!r} has no decoupling output")
    if decoupling and (law == "ctc" or closed_form):
        raise InvalidArgument(
            f"law {law!r} has no decoupling output in closed form; use law 'fl-task' or "
            "lie_form=True for a joint-space FL"
        )
    if closed_form:  # A = M⁻¹, b = −M⁻¹h exactly: A⁻¹(w − b) = RNEA(q, v, w)
        base = SymbolicComputedTorque(robot, controller.gains, feedforward=law == "fl").law
        if sampling == "mid-sample":  # the same prediction around the closed form
            base = mid_sample_function(base, robot, dt)
    else:
        base = controller.law
    symbols = base.sx_in()
    ports = STATEFUL_LAW_INPUTS if stateful else LAW_INPUTS
    baked: dict[str, NDArray[np.float64]] = {}
    if bake_gains:
        baked.update(kp=controller.gains.kp, kv=controller.gains.kv)
    if bake_params or controller.params.size == 0:
        baked["params"] = controller.params
    arguments = [
        ca.SX(ca.DM(baked[port])) if port in baked else symbol
        for port, symbol in zip(ports, symbols, strict=True)
    ]
    outputs = base.call(arguments)
    kept = [
        (port, symbol) for port, symbol in zip(ports, symbols, strict=True) if port not in baked
    ]
    out_names = ["tau", "decoupling"] if decoupling else ["tau"]
    if stateful:
        out_names = list(STATEFUL_LAW_OUTPUTS)
    function = ca.Function(
        name,
        [symbol for _, symbol in kept],
        outputs[: len(out_names)],
        [port for port, _ in kept],
        out_names,
    )
    if configuration == "pinocchio":
        return pinocchio_configuration_port(function, robot)
    return function


def check_configuration(configuration: object) -> str:
    """Return ``configuration`` if it is one of :data:`CONFIGURATIONS`.

    Raises
    ------
    InvalidArgument
        Otherwise, naming the choices.
    """
    return check_choice(
        "configuration",
        configuration,
        CONFIGURATIONS,
        "'angles': q holds one angle or length per joint, nv entries; 'pinocchio': q is "
        "Pinocchio's configuration, nq entries, (cos, sin) per continuous joint",
    )


def pinocchio_configuration_port(function: ca.Function, robot: Robot) -> ca.Function:
    """``function`` with its ``q`` port taking Pinocchio's configuration (nq entries).

    Pinocchio's configuration of a continuous joint is the pair (cos θ, sin θ); of the
    other joints, the coordinate itself. The new ``q`` port holds those nq numbers in
    Pinocchio's order (``model.joints[i].idx_q``); the law is ``function`` at the angles
    θ = atan2(sin, cos), so v, the references and tau keep one entry per joint (nv).

    A pair off the unit circle is read as its angle: (r cos θ, r sin θ) gives the torque
    of θ for any r > 0 (the direction counts, its length is ignored; Pinocchio's
    ``normalize`` would give the same). (0, 0) has no direction and reads as θ = 0
    (C99's atan2(0, 0)). So any finite q gives a finite torque, never a NaN; a NaN or an
    infinity in q gives a non-finite torque, as in every other port (the shipped example
    refuses to send one).

    Parameters
    ----------
    function : casadi.Function
        A law whose port ``q`` takes the joint angles (nv entries).
    robot : Robot
        The arm: which joints are continuous and where Pinocchio keeps their pair.

    Returns
    -------
    casadi.Function
        The same name and ports, ``q`` of size ``robot.configuration_size``.

    Raises
    ------
    InvalidArgument
        If ``function`` has no port ``q`` of nv entries.
    """
    ports = list(function.name_in())
    if "q" not in ports or function.nnz_in(ports.index("q")) != robot.nv:
        raise InvalidArgument(
            f"function {function.name()!r} needs a port 'q' of {robot.nv} joint angles to "
            f"take Pinocchio's configuration; its ports are {ports}"
        )
    model = robot.model
    configuration = ca.SX.sym("q", model.nq)
    angles = []
    for index in range(1, model.njoints):
        start = model.joints[index].idx_q
        if model.joints[index].nq == 2:  # continuous: (cos θ, sin θ)
            angles.append(ca.atan2(configuration[start + 1], configuration[start]))
        else:
            angles.append(configuration[start])
    symbols = function.sx_in()
    position = ports.index("q")
    arguments = list(symbols)
    arguments[position] = ca.vertcat(*angles)
    inputs = list(symbols)
    inputs[position] = configuration
    return ca.Function(
        function.name(),
        inputs,
        function.call(arguments),
        ports,
        list(function.name_out()),
    )


@dataclass(frozen=True)
class GeneratedLaw:
    """A law's Function, its C code and the numbers that are not baked into it.

    Attributes
    ----------
    function : casadi.Function
        The SX Function the C is generated from (same ports, same numbers).
    code : CSource
        ``<name>.c`` and ``<name>.h``.
    controller : SymbolicLaw
        The controller the law comes from (its gains and params are the defaults).
    law : str
        The law's name (see :data:`LAWS`).
    precision : str
        ``"double"`` or ``"single"``: the C type of ``casadi_real`` (double or float).
    configuration : str
        What the ``q`` port takes: ``"angles"`` (nv entries) or ``"pinocchio"`` (nq).
    """

    function: ca.Function
    code: CSource
    controller: SymbolicLaw
    law: str
    precision: str = "double"
    configuration: str = "angles"

    @property
    def configuration_size(self) -> int:
        """Number of entries of the ``q`` port."""
        return int(self.function.nnz_in(self.function.index_in("q")))

    @property
    def name(self) -> str:
        """C identifier of the law."""
        return self.code.name

    def example_config(self) -> str:
        """Contents of ``law_config.h``, binding ``example_main.c`` to this law."""
        return _example_config(self)


def generate_law(
    robot: Robot,
    law: str = "ctc",
    gains: Gains | None = None,
    *,
    bake_gains: bool = False,
    bake_params: bool = False,
    frame: str | None = None,
    decoupling: bool = False,
    lie_form: bool = False,
    name: str | None = None,
    network: str | Path | NeuralModel | AffineNeuralModel | None = None,
    precision: str = "double",
    configuration: str = "angles",
    sampling: str = "zoh",
    dt: float = 1e-3,
) -> GeneratedLaw:
    """C code of a law; the arguments are those of :func:`law_function`.

    ``precision`` is ``"double"`` or ``"single"`` (``casadi_real`` is ``float``, libm's
    ``f`` functions, float literals; see :func:`~fbl_pin.codegen.generate_c`).
    ``configuration`` is what the ``q`` port takes, ``"angles"`` (nv entries) or
    ``"pinocchio"`` (nq entries); the header states the sizes of q, v and tau.
    ``sampling="mid-sample"`` generates the law at the predicted mid-sample state and
    reference, a stateful law for the sample time ``dt`` [s].

    Raises
    ------
    InvalidArgument
        As :func:`law_function`; also for another ``precision``, or a law that cannot be
        single precision (a constant, such as a network's scaling, overflows float).
    """
    check_precision(precision)
    check_configuration(configuration)
    controller = law_controller(
        robot, law, gains, frame=frame, network=network, sampling=sampling, dt=dt
    )
    function = law_function(
        robot,
        law,
        gains,
        bake_gains=bake_gains,
        bake_params=bake_params,
        frame=frame,
        decoupling=decoupling,
        lie_form=lie_form,
        name=name,
        network=network,
        configuration=configuration,
        sampling=sampling,
        dt=dt,
    )
    output = (
        "joint positions [rad]" if controller.joint_space else ", ".join(controller.output_labels)
    )
    notes = {
        **_NOTES,
        **({"q": _PINOCCHIO_Q_NOTE} if configuration == "pinocchio" else {}),
        "y_d": f"desired output: {output}",
        "dy_d": "desired output velocity [rad/s or m/s]",
        "ddy_d": "desired output acceleration [rad/s^2 or m/s^2]",
    }
    # Raw text on purpose: generate_c escapes every line (c_comment_text) exactly once.
    description = [
        f"Law '{law}' ({LAWS[law]})",
        f"for the robot '{robot.name}' ({robot.source}), {robot.nq} joints: "
        + ", ".join(f"'{joint}'" for joint in robot.joint_names)
        + ".",
    ]
    description.append(
        _joint_coordinates_note(robot)
        if configuration == "angles"
        else _pinocchio_configuration_note(robot)
    )
    if bake_gains:
        description.append(
            "Gains baked in: kp = "
            + _c_list(controller.gains.kp)
            + ", kv = "
            + _c_list(controller.gains.kv)
            + "."
        )
    if bake_params:
        description.append("Inertial parameters baked in (the model's nominal values).")
    if sampling == "mid-sample":
        description.append(
            f"Sampling: mid-sample. The law is evaluated at the state and reference "
            f"predicted half a sample ahead (dt = {dt!r} s) with the model's forward "
            "dynamics under the previous torque, so the held torque matches the continuous "
            "law to second order in dt (fbl_pin.MidSamplePrediction)."
        )
    if isinstance(controller, StatefulLaw):
        description += _state_description(controller)
    code = generate_c(
        function,
        function.name(),
        description=description,
        port_notes=notes,
        precision=precision,
    )
    return GeneratedLaw(function, code, controller, law, precision, configuration)


def _joint_coordinates_note(robot: Robot) -> str:
    """What q and v hold, for the generated header (continuous joints are angles)."""
    note = (
        f"q and v have nv = {robot.nv} entries, one per joint (angles [rad], lengths [m]); "
        f"Pinocchio's configuration has nq = {robot.configuration_size}."
    )
    continuous = [
        name
        for name, kind in zip(robot.joint_names, robot.joint_types, strict=True)
        if kind == "continuous"
    ]
    if continuous:
        note += (
            " Continuous joints ("
            + ", ".join(f"'{name}'" for name in continuous)
            + ") are given as angles: the law maps each to Pinocchio's (cos, sin) and wraps "
            "its error to (-pi, pi]."
        )
    return note


_PINOCCHIO_Q_NOTE = (
    "Pinocchio's configuration: (cos, sin) of each continuous joint, the angle [rad] or "
    "length [m] of the others"
)


def _pinocchio_configuration_note(robot: Robot) -> str:
    """What q and v hold when q is Pinocchio's configuration, for the generated header."""
    model = robot.model
    layout = []
    for index in range(1, model.njoints):
        start, name = model.joints[index].idx_q, model.names[index]
        if model.joints[index].nq == 2:
            layout.append(f"q[{start}], q[{start + 1}] = cos, sin of '{name}'")
        else:
            layout.append(f"q[{start}] = '{name}'")
    return (
        f"q is Pinocchio's configuration, nq = {robot.configuration_size} entries: "
        + "; ".join(layout)
        + f". v, tau (and the references of a joint-space law) have nv = {robot.nv} "
        "entries, one per joint. A continuous joint's pair is read as its angle "
        "atan2(sin, cos): a pair off the unit circle counts by its direction only, (0, 0) "
        "reads as angle 0; any finite q gives a finite torque."
    )


def export_law(
    robot: Robot,
    law: str,
    folder: str | Path,
    gains: Gains | None = None,
    *,
    bake_gains: bool = False,
    bake_params: bool = False,
    frame: str | None = None,
    decoupling: bool = False,
    lie_form: bool = False,
    name: str | None = None,
    example: bool = False,
    network: str | Path | NeuralModel | AffineNeuralModel | None = None,
    precision: str = "double",
    configuration: str = "angles",
    sampling: str = "zoh",
    dt: float = 1e-3,
) -> tuple[Path, Path]:
    """Write a law's C99 source and header into ``folder``.

    Parameters
    ----------
    robot, law, gains, bake_gains, bake_params, frame, decoupling, lie_form, name, network
        As in :func:`law_function`.
    folder : str or Path
        Output folder, created if missing.
    example : bool
        Also write the standalone example: ``example_main.c`` (a fixed-rate loop over
        recorded states, see that file) and ``law_config.h`` (binds it to this law, with
        the gains and parameters that are not baked). Build it with
        ``cc -std=c99 -O2 example_main.c <name>.c -o example -lm``.
    precision : {"double", "single"}
        C type of the law's numbers (see :func:`generate_law`); the example converts its
        double samples to the law's type and back.
    configuration : {"angles", "pinocchio"}
        What the ``q`` port takes (see :func:`law_function`); the example reads q of
        that size.
    sampling, dt
        As in :func:`law_function`; a mid-sample law is stateful and the example carries
        its state.

    Returns
    -------
    (Path, Path)
        ``<name>.c`` and ``<name>.h``.
    """
    generated = generate_law(
        robot,
        law,
        gains,
        bake_gains=bake_gains,
        bake_params=bake_params,
        frame=frame,
        decoupling=decoupling,
        lie_form=lie_form,
        name=name,
        network=network,
        precision=precision,
        configuration=configuration,
        sampling=sampling,
        dt=dt,
    )
    paths = generated.code.write(folder)
    if example:
        write_example(generated, folder)
    return paths


def example_template() -> str:
    """Source of the standalone C example shipped with the package (``example_main.c``)."""
    return (Path(__file__).with_name(EXAMPLE_SOURCE)).read_text()


def write_example(generated: GeneratedLaw, folder: str | Path) -> Path:
    """Write ``example_main.c`` and ``law_config.h`` for ``generated`` into ``folder``.

    Returns
    -------
    Path
        The path of ``example_main.c``.
    """
    folder = output_folder(folder)
    (folder / EXAMPLE_CONFIG).write_text(generated.example_config())
    path = folder / EXAMPLE_SOURCE
    path.write_text(example_template())
    return path


def _state_description(controller: StatefulLaw) -> list[str]:
    """Header lines documenting a stateful law's state ports."""
    labels = controller.state_labels
    layout = ", ".join(labels) if len(labels) <= 40 else ", ".join([*labels[:40], "..."])
    return [
        f"Stateful law: input 'state' and output 'state_next' hold {controller.state_size} "
        f"numbers; the update is discretised for dt = {controller.sample_time!r} s.",
        "At every sample call the law with the state it returned as 'state_next' at the "
        "sample before; start from the initial state (fbl_state in law_config.h).",
        f"State layout: {layout}.",
    ]


def _c_list(values: NDArray[np.float64]) -> str:
    """A C initializer of finite doubles (``repr`` round-trips; nan and inf are not C)."""
    numbers = np.ravel(np.asarray(values, dtype=float))
    if not np.all(np.isfinite(numbers)):
        raise InvalidArgument(f"cannot write non-finite numbers into C; got {numbers}")
    return "{" + ", ".join(repr(float(value)) for value in numbers) + "}"


def _example_config(generated: GeneratedLaw) -> str:
    function, controller, name = generated.function, generated.controller, generated.name
    ports = list(function.name_in())
    nq, ny = controller.nq, controller.output_dimension
    constants = []
    arguments = []
    for port in ports:
        if port in ("kp", "kv"):
            values = controller.gains.kp if port == "kp" else controller.gains.kv
            constants.append(f"static const double fbl_{port}[{values.size}] = {_c_list(values)};")
            arguments.append(f"fbl_{port}")
        elif port == "params":
            values = controller.params
            constants.append(f"static const double fbl_params[{values.size}] = {_c_list(values)};")
            arguments.append("fbl_params")
        elif port == "state" and isinstance(controller, StatefulLaw):
            values = controller.initial_state
            # mutable: the law's state, carried from sample to sample (initial value here)
            constants.append(
                f"static const double fbl_state_initial[{values.size}] = {_c_list(values)};"
            )
            arguments.append("fbl_state")
        else:
            arguments.append(port)
    extra_outputs = list(function.name_out())[1:]
    stateful = "state_next" in extra_outputs
    real = PRECISIONS[generated.precision]
    constants = [line.replace("static const double", f"static const {real}") for line in constants]
    if real != "double":
        constants = [_float_initializer(line) for line in constants]
    text = c_comment_text  # every text in a comment is escaped; names are checked identifiers
    lines = [
        f"/* {EXAMPLE_CONFIG}: binds {EXAMPLE_SOURCE} to the law {text(name)} "
        "(generated by fbl_pin).",
        " *",
        f" * The law: {text(generated.law)} ({text(LAWS[generated.law])}).",
        " * Gains and inertial parameters that are not baked into the law are passed as the",
        " * constant arrays below; in a real controller they would come from configuration.",
        " */",
        "#ifndef FBL_LAW_CONFIG_H",
        "#define FBL_LAW_CONFIG_H",
        "",
        f'#include "{check_c_identifier(name)}.h"',
        "",
        f"#define FBL_LAW_NAME {c_string_literal(name)}",
        f"#define FBL_NQ {nq} /* joints: v and tau have this size */",
        f"#define FBL_NCONFIG {generated.configuration_size} /* q has this size ("
        + ("Pinocchio's configuration" if generated.configuration == "pinocchio" else "angles")
        + ") */",
        f"#define FBL_NY {ny} /* outputs: y_d, dy_d and ddy_d have this size */",
        "",
        *constants,
        *([""] if constants else []),
        "/* One control step: tau = law(q, v, y_d, dy_d, ddy_d); returns 0 on success. */",
        "static int fbl_law(const double* q, const double* v, const double* y_d,",
        "                   const double* dy_d, const double* ddy_d, double* tau) {",
    ]
    if stateful:  # the state lives between calls; the first call starts from the initial
        size = function.nnz_out(function.index_out("state_next"))
        position = lines.index(
            "/* One control step: tau = law(q, v, y_d, dy_d, ddy_d); returns 0 on success. */"
        )
        lines[position:position] = [
            f"static {real} fbl_state[{size}]; /* the law's state between calls */",
            "static int fbl_started = 0;",
            "",
        ]
    for output in extra_outputs:
        size = function.nnz_out(function.index_out(output))
        note = "the next state" if output == "state_next" else "not used by the example"
        lines.append(f"  {real} {output}[{size}]; /* {note} */")
    if stateful:
        lines += [
            "  int k;",
            "  if (!fbl_started) {",
            f"    for (k = 0; k < {size}; ++k) fbl_state[k] = ({real})fbl_state_initial[k];",
            "    fbl_started = 1;",
            "  }",
        ]
    if real == "double" and stateful:
        call = ", ".join([*arguments, "tau", *extra_outputs])
        lines.append(f"  if ({name}_eval({call})) return 1;")
        lines.append(f"  for (k = 0; k < {size}; ++k) fbl_state[k] = state_next[k];")
        lines.append("  return 0;")
    elif real == "double":
        call = ", ".join([*arguments, "tau", *extra_outputs])
        lines.append(f"  return {name}_eval({call});")
    else:  # the law computes in float: convert the samples in, the torques out
        note = f" * Precision: {generated.precision} (the law computes in {real})."
        lines.insert(lines.index(" */"), note)
        samples = {"q": "FBL_NCONFIG", "v": "FBL_NQ", "y_d": "FBL_NY", "dy_d": "FBL_NY"}
        samples["ddy_d"] = "FBL_NY"
        lines.append("  int i, status;")
        for port, length in samples.items():
            lines.append(f"  {real} {port}_f[{length}];")
        lines.append(f"  {real} tau_f[FBL_NQ];")
        for port, length in samples.items():
            lines.append(f"  for (i = 0; i < {length}; ++i) {port}_f[i] = ({real}){port}[i];")
        converted = [f"{a}_f" if a in samples else a for a in arguments]
        call = ", ".join([*converted, "tau_f", *extra_outputs])
        lines.append(f"  status = {name}_eval({call});")
        if stateful:
            lines.append(f"  for (k = 0; k < {size}; ++k) fbl_state[k] = state_next[k];")
        lines.append("  for (i = 0; i < FBL_NQ; ++i) tau[i] = (double)tau_f[i];")
        lines.append("  return status;")
    lines += [
        "}",
        "",
        "#endif /* FBL_LAW_CONFIG_H */",
        "",
    ]
    return "\n".join(lines)


def _float_initializer(line: str) -> str:
    """A ``static const float x[n] = {...};`` line with ``f`` literals (checked to fit)."""
    head, _, body = line.partition("= {")
    values = [float(value) for value in body.rstrip("};").split(",")]
    for value in values:
        if abs(value) > FLT_MAX:
            raise InvalidArgument(
                f"cannot write {value!r} as a float in law_config.h (exceeds FLT_MAX); "
                "use precision='double'"
            )
    return head + "= {" + ", ".join(f"{value!r}f" for value in values) + "};"
