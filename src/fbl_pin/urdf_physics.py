"""A URDF's physical data, read from its XML and checked before and after Pinocchio builds it.

URDFs are untrusted input. Pinocchio's parser (urdfdom) accepts inertias that are not
physical and quietly drops what it cannot read, so :func:`read_urdf_physics` reads every
link's ``<inertial>`` and every joint's ``<axis>`` from the XML itself, refusing
non-finite or malformed numbers and inertia tensors that break the triangle inequality,
and :func:`check_built_inertias` then checks that Pinocchio built the same inertias.
:func:`first_body_problem` names the first body of a built model that cannot move.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .exceptions import InvalidRobot

#: Relative tolerance of the rotational-inertia checks, as a fraction of the sum of the
#: absolute principal moments. Thin rods and flat plates lie exactly on the boundary
#: A + B = C, and a URDF writes each moment as decimal text: rounding to d significant
#: digits moves such a body across by up to about 1.5e-d of its largest moment. 1e-5 admits
#: files written with 5 or more digits (``%g`` writes 6), while real mistakes are far
#: larger (the Allegro and Psyonic hands of example-robot-data break A + B >= C by 11 %
#: and 4.6 % of the moments' sum).
INERTIA_TOLERANCE = 1e-5
#: Absolute floor of that tolerance [kg m²]: below any robot part (a 1 mg grain of steel,
#: 0.5 mm across, has some 4e-14 kg m²), and above the converter round-off that
#: example-robot-data files carry in tensors that are zero (icub writes its 1.3 kg head
#: with ``ixz="2.40741e-35"``, its 1.3 kg lower legs with ``ixx="1.10961e-18"``).
INERTIA_FLOOR = 1e-15

#: Relative tolerance between the inertias in the URDF and the ones Pinocchio built: the
#: two only differ by the round-off of summing and moving the links' inertias.
BUILD_TOLERANCE = 1e-9

#: URDF joint types that move along or about an ``<axis>``.
_AXIS_JOINTS = ("revolute", "continuous", "prismatic")
#: Range of axis lengths Pinocchio (Eigen's ``normalize``) can normalise: the squared
#: length must neither underflow to 0 nor overflow to infinity.
_AXIS_NORM_RANGE = (1e-150, 1e150)
#: Names of the six components of a URDF ``<inertia>`` element.
_INERTIA_COMPONENTS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class _LinkInertial:
    """A link's ``<inertial>`` as written in the URDF.

    Attributes
    ----------
    mass : float
        Mass [kg].
    com : numpy.ndarray, shape (3,)
        Centre of mass in the link frame [m].
    rotation : numpy.ndarray, shape (3, 3)
        Orientation of the inertial frame in the link frame.
    inertia : numpy.ndarray, shape (3, 3)
        Rotational inertia about the centre of mass, in the inertial frame [kg m²].
    """

    mass: float
    com: NDArray[np.float64]
    rotation: NDArray[np.float64]
    inertia: NDArray[np.float64]

    def spatial(self) -> pin.Inertia:
        """The spatial inertia in the link frame."""
        inertia = self.rotation @ self.inertia @ self.rotation.T
        return pin.Inertia(self.mass, self.com, 0.5 * (inertia + inertia.T))


def _where(path: Path, kind: str, name: str | None) -> str:
    return f"URDF file {str(path)!r}, {kind} {name!r}"


def _number(text: str | None, where: str, what: str) -> float:
    """``text`` as a float (NaN and infinity included), or :class:`InvalidRobot`."""
    if text is None:
        raise InvalidRobot(f"{where}: {what} is missing; expected a number")
    try:
        return float(text)
    except ValueError as error:
        raise InvalidRobot(f"{where}: {what} must be a number; got {text!r}") from error


def _finite_numbers(
    text: str | None, count: int, where: str, what: str, default: Sequence[float]
) -> NDArray[np.float64]:
    """The ``count`` finite numbers written in ``text`` (``default`` when absent)."""
    if text is None:
        return np.array(default, dtype=float)
    parts = text.split()
    values = [_number(part, where, what) for part in parts] if len(parts) == count else []
    if len(values) != count or not all(math.isfinite(value) for value in values):
        raise InvalidRobot(f"{where}: {what} must be {count} finite numbers; got {text!r}")
    return np.array(values)


def _origin(
    element: ElementTree.Element, where: str, what: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The finite ``xyz`` [m] and ``rpy`` [rad] of ``element``'s ``<origin>``."""
    origin = element.find("origin")
    if origin is None:
        return np.zeros(3), np.zeros(3)
    xyz = _finite_numbers(origin.get("xyz"), 3, where, f"{what}<origin xyz> [m]", (0, 0, 0))
    rpy = _finite_numbers(origin.get("rpy"), 3, where, f"{what}<origin rpy> [rad]", (0, 0, 0))
    return xyz, rpy


def read_urdf_physics(root: ElementTree.Element, path: Path) -> dict[str, _LinkInertial]:
    """Check every link's ``<inertial>`` and every joint's origin and axis in the XML.

    Returns
    -------
    dict
        The ``<inertial>`` of each link that has one, by link name, for
        :func:`check_built_inertias`.

    Raises
    ------
    InvalidRobot
        Naming the file, the link or joint and what was expected.
    """
    inertials = {}
    for link in root.findall("link"):
        inertial = _read_inertial(link, _where(path, "link", link.get("name")))
        if inertial is not None:
            inertials[str(link.get("name"))] = inertial
    for joint in root.findall("joint"):
        where = _where(path, "joint", joint.get("name"))
        _origin(joint, where, "")
        if joint.get("type") in _AXIS_JOINTS:
            _check_axis(joint, where)
    return inertials


def _read_inertial(link: ElementTree.Element, where: str) -> _LinkInertial | None:
    """The checked ``<inertial>`` of ``link``, or ``None`` for a link without one."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    com, rpy = _origin(inertial, where, "<inertial>")
    mass_element = inertial.find("mass")
    if mass_element is None:
        raise InvalidRobot(f"{where}: <inertial> has no <mass>; expected <mass value=...> [kg]")
    text = mass_element.get("value")
    mass = _number(text, where, "<inertial><mass value> [kg]")
    if not math.isfinite(mass):
        raise InvalidRobot(
            f"{where}: <inertial><mass value> must be a finite mass > 0 [kg]; got {text!r} "
            "(Pinocchio's URDF parser would drop the whole <inertial> and give the link mass 0)"
        )
    inertia_element = inertial.find("inertia")
    if inertia_element is None:
        raise InvalidRobot(
            f"{where}: <inertial> has no <inertia>; expected <inertia ixx=... izz=...> [kg m²]"
        )
    components = {}
    for key in _INERTIA_COMPONENTS:
        text = inertia_element.get(key)
        value = _number(text, where, f"<inertia {key}> [kg m²]")
        if not math.isfinite(value):
            raise InvalidRobot(
                f"{where}: <inertia {key}> must be a finite number [kg m²]; got {text!r} "
                "(Pinocchio's URDF parser would zero the link's whole inertia tensor)"
            )
        components[key] = value
    tensor = np.array(
        [
            [components["ixx"], components["ixy"], components["ixz"]],
            [components["ixy"], components["iyy"], components["iyz"]],
            [components["ixz"], components["iyz"], components["izz"]],
        ]
    )
    if mass < 0.0 or (mass == 0.0 and np.any(tensor != 0.0)):
        raise InvalidRobot(
            f"{where}: <inertial><mass value> must be > 0 [kg] (or 0 with an all-zero "
            f"<inertia>, a massless placeholder like a link without <inertial>); got {mass:g} "
            f"with inertia {_format_tensor(tensor)} [kg m²]"
        )
    problem = _inertia_problem(tensor)
    if problem is not None:
        raise InvalidRobot(f"{where}: <inertia> {problem}")
    rotation = np.asarray(pin.rpy.rpyToMatrix(*rpy), dtype=float)
    return _LinkInertial(mass, com, rotation, tensor)


def _check_axis(joint: ElementTree.Element, where: str) -> None:
    """Refuse a zero, non-finite or malformed ``<axis xyz>`` (absent means ``1 0 0``)."""
    axis_element = joint.find("axis")
    if axis_element is None:
        return  # URDF default: 1 0 0
    text = axis_element.get("xyz")
    if text is None:
        raise InvalidRobot(
            f"{where}: <axis> has no xyz (urdfdom then reads the zero vector); expected a "
            "direction such as <axis xyz='0 0 1'/>"
        )
    axis = _finite_numbers(text, 3, where, "<axis xyz>", (1, 0, 0))
    length = math.hypot(*axis)
    low, high = _AXIS_NORM_RANGE
    if not low <= length <= high:
        raise InvalidRobot(
            f"{where}: <axis xyz> must be a non-zero direction, of length between {low:g} "
            f"and {high:g} so that Pinocchio can normalise it; got {text!r} "
            f"(length {length:g})"
        )


def _format_tensor(tensor: NDArray[np.float64]) -> str:
    return np.array2string(np.asarray(tensor), precision=6, separator=", ").replace("\n", "")


def _inertia_problem(tensor: NDArray[np.float64]) -> str | None:
    """What is unphysical about a rotational inertia [kg m²], or ``None``.

    A rigid body's rotational inertia about its centre of mass is symmetric and
    positive-semidefinite, and its principal moments A <= B <= C satisfy A + B >= C. Each
    is checked to :data:`INERTIA_TOLERANCE` of the sum of the absolute principal moments,
    or :data:`INERTIA_FLOOR` if larger.
    """
    tensor = np.asarray(tensor, dtype=float)
    if not np.all(np.isfinite(tensor)):
        return f"must be finite; got {_format_tensor(tensor)} [kg m²]"
    scale = float(np.max(np.abs(tensor)))
    if float(np.max(np.abs(tensor - tensor.T))) > INERTIA_TOLERANCE * scale:
        return f"must be symmetric; got {_format_tensor(tensor)} [kg m²]"
    moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    tolerance = max(INERTIA_TOLERANCE * float(np.sum(np.abs(moments))), INERTIA_FLOOR)
    a, b, c = (float(moment) for moment in moments)
    if a < -tolerance:
        return (
            f"must be positive-semidefinite; its principal moments are ({a:.6g}, {b:.6g}, "
            f"{c:.6g}) [kg m²], and {a:.6g} < 0"
        )
    if a + b < c - tolerance:
        return (
            f"must satisfy the triangle inequality of a rigid body's principal moments, "
            f"A + B >= C; got A, B, C = ({a:.6g}, {b:.6g}, {c:.6g}) [kg m²], and A + B = "
            f"{a + b:.6g} < C (tolerance {INERTIA_TOLERANCE:g} of the moments' sum)"
        )
    return None


def _joint_label(model: pin.Model, joint: int) -> str:
    return "the fixed base" if joint == 0 else f"joint {str(model.names[joint])!r}"


def first_body_problem(model: pin.Model) -> str | None:
    """The first joint body of ``model`` with unphysical inertial parameters, described."""
    for joint in range(1, model.njoints):
        inertia = model.inertias[joint]
        mass = float(inertia.mass)
        lever = np.asarray(inertia.lever, dtype=float)
        tensor = np.asarray(inertia.inertia, dtype=float)
        body = f"the body of joint {str(model.names[joint])!r}"
        if not math.isfinite(mass) or mass < 0.0:
            return f"{body} a mass of {mass:g} kg; expected a finite mass >= 0"
        if not np.all(np.isfinite(lever)):
            return f"{body} a centre of mass at {lever} [m]; expected a finite position"
        problem = _inertia_problem(tensor)
        if problem is not None:
            return f"{body} a rotational inertia that is not physical: it {problem}"
        if mass == 0.0 and np.any(tensor != 0.0):
            return (
                f"{body} no mass but a rotational inertia {_format_tensor(tensor)} [kg m²]; "
                "expected a zero inertia for a massless body"
            )
    return None


def check_built_inertias(
    model: pin.Model, inertials: dict[str, _LinkInertial], path: Path, *, every_link: bool
) -> None:
    """Compare each joint body Pinocchio built with the URDF links merged into it.

    Pinocchio sums the inertias of the links a joint moves (its child link and every
    link welded to it by fixed joints). The sum of the links' masses and spatial
    inertias, as read from the XML, must equal what it built to :data:`BUILD_TOLERANCE`:
    urdfdom drops an ``<inertial>`` it cannot read (or zeroes its tensor) with a note on
    stderr only.

    Parameters
    ----------
    model : pinocchio.Model
        The model built from ``path``.
    inertials : dict
        The links' checked ``<inertial>`` elements (:func:`read_urdf_physics`).
    path : Path
        The URDF file, for the messages.
    every_link : bool
        Whether every link with an ``<inertial>`` must have a body frame in the model
        (``False`` for loaders that build a model from part of the file).

    Raises
    ------
    InvalidRobot
        If a joint body's mass or spatial inertia differs from the URDF's.
    """
    expected = [pin.Inertia.Zero() for _ in range(model.njoints)]
    merged: list[list[str]] = [[] for _ in range(model.njoints)]
    for link, inertial in inertials.items():
        if not model.existFrame(link, pin.FrameType.BODY):
            if every_link:
                raise InvalidRobot(
                    f"{_where(path, 'link', link)}: Pinocchio built no body for this link, "
                    "so its <inertial> is lost"
                )
            continue
        frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        joint = int(frame.parentJoint)
        expected[joint] = expected[joint] + frame.placement.act(inertial.spatial())
        merged[joint].append(link)
    for joint in range(model.njoints):
        built = model.inertias[joint]
        want, got = float(expected[joint].mass), float(built.mass)
        links = merged[joint] or "(none with <inertial>)"
        if not abs(want - got) <= BUILD_TOLERANCE * max(abs(want), abs(got)):
            raise InvalidRobot(
                f"URDF file {str(path)!r}: the links {links} moved by "
                f"{_joint_label(model, joint)} have a mass of {want:.10g} kg in the URDF, but "
                f"Pinocchio built {got:.10g} kg: its URDF parser (urdfdom) dropped an "
                "<inertial> it could not read (its reason is on stderr); expected the masses "
                f"to agree to {BUILD_TOLERANCE:g} relative"
            )
        want_matrix = np.asarray(expected[joint].matrix())
        got_matrix = np.asarray(built.matrix())
        scale = max(float(np.max(np.abs(want_matrix))), float(np.max(np.abs(got_matrix))))
        difference = float(np.max(np.abs(want_matrix - got_matrix)))
        if not difference <= BUILD_TOLERANCE * scale:
            raise InvalidRobot(
                f"URDF file {str(path)!r}: the links {links} moved by "
                f"{_joint_label(model, joint)} have a spatial inertia in the URDF that differs "
                f"from the one Pinocchio built by {difference:.3g} (largest entry "
                f"{scale:.3g}, in kg, kg m, kg m²): its URDF parser (urdfdom) dropped or "
                "zeroed part of an <inertial> it could not read (its reason is on stderr); "
                f"expected them to agree to {BUILD_TOLERANCE:g} relative"
            )
