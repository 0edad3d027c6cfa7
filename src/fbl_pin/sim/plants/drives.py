"""Geared joint drives: the dynamics a URDF does not state, with typical values.

Every joint of a small electric arm is driven by a brushless motor through a reduction gear
(harmonic or planetary, ratio ``N`` of 50-160; the UR arms use about 100) and measured by an
encoder on the motor shaft. Referred to the joint, the drive adds what a URDF leaves out:

- **rotor inertia (armature)** ``J_m N²``: the motor's rotor (and the gear's input stage)
  turns ``N`` times faster than the joint;
- **viscous friction** ``b N²`` plus the gear's own: bearing and lubricant drag, linear in
  the velocity;
- **Coulomb friction** ``f``: tooth and seal friction, of the order of 1-3 % of the joint's
  rated torque for harmonic drives;
- **encoder quantisation** ``2π / (counts N)``: a motor encoder of ``counts`` per motor
  revolution resolves ``N`` times finer at the joint;
- **a one-sample computation delay**: the torque computed from the sensors at ``t_k`` is
  written at the next clock tick.

:class:`GearedDrive` derives the joint-side values from these motor-side quantities, and
:func:`unmodelled_plant` builds the MuJoCo plant with them (``dof_armature``,
``dof_damping``, ``dof_frictionloss``), wrapped by the encoder and the delay.

The defaults (:data:`SMALL_ARM_DRIVE`) and where they come from
--------------------------------------------------------------
- ``gear_ratio = 100``: the middle of the harmonic-drive range of small arms.
- ``rotor_inertia = 1e-4 kg m²`` (motor rotor plus gear input, at the motor): the class of
  the 200-400 W brushless motors (rotor inertias of 5e-5 to 2e-4 kg m² in catalogues)
  that drive arms whose joints must hold tens of N m, as the thesis's two-link arm (1 m
  and 1.5 m links, 5 kg: up to ~90 N m of gravity torque at the shoulder). Referred to
  the joint: ``1e-4 × 100² = 1 kg m²``, about 15 % of the thesis arm's elbow inertia
  ``m2 l2² = 6.75 kg m²`` (rotor inertia of that share is common in geared arms, where it
  often dominates the link inertia at the wrist).
- ``motor_viscous = 1e-4 N m s/rad`` at the motor: ``1e-4 × 100² = 1 N m s/rad`` at the
  joint, i.e. ~1 N m at the thesis move's peak speed of 0.94 rad/s.
- ``coulomb = 0.5 N m`` at the joint: of the order of 1 % of the joint's peak torque
  (0.5 % of the ~90 N m the thesis arm's shoulder needs, 1.1 % of the elbow's ~44 N m).
- ``encoder_counts = 4096``: a 1024-line incremental encoder read in quadrature; with
  the gear, ``2π / 409 600 = 1.53e-5 rad`` per count at the joint.
- ``delay = 1`` sample.

With them, computed torque with the nominal URDF model goes from ~1e-4 rad of tracking
error to ~1e-2 rad on the thesis quintic (:func:`fbl_pin.compare`, scenario
``"unmodelled"``). They are orders of magnitude, not any one product's datasheet.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..._validation import check_positive
from ...exceptions import InvalidArgument
from ...robot import Robot
from ..plant import Plant
from .delay import ComputationDelay
from .encoder import QuantisedEncoder
from .mujoco import MuJoCoPlant


@dataclass(frozen=True)
class GearedDrive:
    """One joint's drive, from motor-side quantities (the same drive on every joint).

    Attributes
    ----------
    gear_ratio : float
        Reduction ratio N (motor turns per joint turn), ≥ 1.
    rotor_inertia : float
        Rotor plus gear-input inertia at the motor [kg m²], ≥ 0.
    motor_viscous : float
        Viscous friction at the motor [N m s/rad], ≥ 0.
    coulomb : float
        Coulomb friction at the joint [N m], ≥ 0.
    encoder_counts : int
        Encoder counts per motor revolution (quadrature edges), ≥ 1; 0 for an ideal
        position sensor.
    delay : int
        Computation delay [sample periods], ≥ 0.
    """

    gear_ratio: float = 100.0
    rotor_inertia: float = 1e-4
    motor_viscous: float = 1e-4
    coulomb: float = 0.5
    encoder_counts: int = 4096
    delay: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.gear_ratio, int | float) and self.gear_ratio >= 1.0):
            raise InvalidArgument(f"gear_ratio must be >= 1; got {self.gear_ratio!r}")
        for name in ("rotor_inertia", "motor_viscous", "coulomb"):
            check_positive(name, getattr(self, name), allow_zero=True)
        for name in ("encoder_counts", "delay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InvalidArgument(f"{name} must be a non-negative integer; got {value!r}")

    @property
    def armature(self) -> float:
        """Rotor inertia referred to the joint, ``J_m N²`` [kg m²]."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def damping(self) -> float:
        """Viscous friction referred to the joint, ``b N²`` [N m s/rad]."""
        return self.motor_viscous * self.gear_ratio**2

    @property
    def resolution(self) -> float | None:
        """Joint angle of one encoder count, ``2π / (counts N)`` [rad]; ``None`` if ideal."""
        if self.encoder_counts == 0:
            return None
        return 2.0 * math.pi / (self.encoder_counts * self.gear_ratio)

    def joint_values(self) -> dict[str, Any]:
        """The joint-side values, with the motor-side ones they come from (JSON-ready)."""
        return {
            **asdict(self),
            "armature_kg_m2": self.armature,
            "damping_N_m_s_per_rad": self.damping,
            "frictionloss_N_m": self.coulomb,
            "encoder_resolution_rad": self.resolution,
        }


#: Values typical of a small arm's geared drives (module notes give the reasoning).
SMALL_ARM_DRIVE = GearedDrive()


def unmodelled_plant(
    robot: Robot,
    drive: GearedDrive = SMALL_ARM_DRIVE,
    *,
    dt: float = 1e-3,
    substeps: int = 1,
    friction: bool = True,
    armature: bool = True,
    encoder: bool = True,
    delay: bool = True,
) -> Plant:
    """MuJoCo's plant of ``robot`` with the drive dynamics its URDF does not state.

    Parameters
    ----------
    robot : Robot
        The arm (its URDF is compiled by MuJoCo).
    drive : GearedDrive
        The drive of every joint; ``SMALL_ARM_DRIVE`` by default.
    dt : float
        Sample period [s].
    substeps : int
        MuJoCo steps per sample.
    friction, armature, encoder, delay : bool
        Which of the drive's effects to include: viscous and Coulomb friction, rotor
        inertia, encoder quantisation (velocity from the differences of the counts),
        the computation delay.

    Returns
    -------
    Plant
        A :class:`~fbl_pin.MuJoCoPlant`, wrapped by :class:`QuantisedEncoder` and
        :class:`ComputationDelay` when asked (and the drive has an encoder or a delay).
    """
    if not isinstance(drive, GearedDrive):
        raise InvalidArgument(f"drive must be a GearedDrive; got {type(drive).__name__}")
    n = robot.nq if isinstance(robot, Robot) else 0
    zeros = np.zeros(n)
    plant: Plant = MuJoCoPlant(
        robot,
        dt=dt,
        substeps=substeps,
        damping=np.full(n, drive.damping) if friction else zeros,
        frictionloss=np.full(n, drive.coulomb) if friction else zeros,
        armature=np.full(n, drive.armature) if armature else zeros,
    )
    if encoder and drive.resolution is not None:
        plant = QuantisedEncoder(plant, drive.resolution)
    if delay and drive.delay > 0:
        plant = ComputationDelay(plant, drive.delay)
    return plant
