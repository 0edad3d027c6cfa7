"""References the tests share (not a test module)."""

from __future__ import annotations

import fbl_pin as fp


class WrappedReference(fp.Trajectory):
    """A reference whose continuous joints' angles are given wrapped to (−π, π]."""

    def __init__(self, robot: fp.Robot, inner: fp.Trajectory):
        self.robot, self.inner = robot, inner
        self.dimension, self.duration = inner.dimension, inner.duration

    def _evaluate(self, t):  # type: ignore[no-untyped-def]
        reference = self.inner._evaluate(t)
        return reference._replace(position=self.robot.wrapped(reference.position))
