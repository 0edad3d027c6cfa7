"""Encoder quantisation: the controller measures positions in whole encoder counts.

An incremental encoder reports an integer count; the joint position it stands for is
``count × resolution`` with ``resolution = 2π / (counts per motor revolution × gear
ratio)`` for an encoder on the motor shaft (see :mod:`~fbl_pin.sim.plants.drives` for
typical values). Drives without a tachogenerator estimate the velocity from the same
counts, as the backward difference of the quantised positions over one sample period:
a velocity quantum of ``resolution / dt`` and half a sample of lag. Both are modelled
here, for any plant.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._validation import check_vector
from ...exceptions import InvalidArgument
from ..plant import Plant
from .wrapper import PlantWrapper

#: How the velocity is measured: ``"difference"`` of the quantised positions (an
#: encoder-only drive), or the plant's own velocity (a separate velocity sensor).
VelocitySource = Literal["difference", "plant"]


class QuantisedEncoder(PlantWrapper):
    """The plant measured through encoders of a given resolution.

    Parameters
    ----------
    plant : Plant
        The arm (any engine).
    resolution : float or array_like, shape (nq,)
        Joint angle of one encoder count [rad] (or [m] for a prismatic joint), per joint
        or one for all; positive.
    velocity : {"difference", "plant"}
        Velocity measurement: the backward difference of the quantised positions over one
        sample period (the default: what an encoder-only drive computes), or the plant's
        true velocity (a separate, ideal velocity sensor).

    Notes
    -----
    The measured position is ``round(q / resolution) × resolution``: within half a count
    of the true one. At the start of a run the velocity is the true initial velocity (the
    run starts from a known state), then the difference of consecutive readings.
    """

    suffix: ClassVar[str] = "encoder"

    def __init__(
        self,
        plant: Plant,
        resolution: float | ArrayLike,
        *,
        velocity: VelocitySource = "difference",
    ):
        super().__init__(plant)
        if np.ndim(resolution) == 0:
            resolution = np.full(plant.nq, resolution, dtype=float)
        self.resolution = check_vector("resolution", resolution, plant.nq)
        if not np.all(self.resolution > 0.0):
            raise InvalidArgument(
                f"resolution must be positive [rad per count]; got {self.resolution.tolist()}"
            )
        self._counts_per_unit = 1.0 / self.resolution
        if velocity not in ("difference", "plant"):
            raise InvalidArgument(f"velocity must be 'difference' or 'plant'; got {velocity!r}")
        self.velocity_source: VelocitySource = velocity
        self._q = self._v = np.zeros(plant.nq)

    @property
    def q(self) -> NDArray[np.float64]:
        """The encoders' positions now [rad]: whole counts times ``resolution``."""
        return self._q

    @property
    def v(self) -> NDArray[np.float64]:
        """The measured velocities now [rad/s] (see ``velocity``)."""
        return self._v

    def quantise(self, q: ArrayLike) -> NDArray[np.float64]:
        """Positions ``q`` [rad] as the encoders read them: rounded to whole counts."""
        counts = np.multiply(q, self._counts_per_unit, dtype=np.float64)
        np.round(counts, out=counts)
        counts *= self.resolution
        return counts

    def _start(self) -> None:
        self._q = self.quantise(self.inner.q)
        self._v = np.array(self.inner.v, dtype=float)

    def _measure(self) -> None:
        previous = self._q
        self._q = self.quantise(self.inner.q)
        if self.velocity_source == "difference":
            velocity = self._q - previous
            velocity /= self.dt
            self._v = velocity
        else:
            self._v = np.array(self.inner.v, dtype=float)
