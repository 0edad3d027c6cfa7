"""The kernel's arm joint collection: every Function against numeric Pinocchio, per joint type.

The kernel converts the model it reads to ``JointCollectionArmTpl`` (``kernel.hpp``: the
twelve revolute, continuous and prismatic joint types a fixed-base arm's URDF gives)
before it instantiates Pinocchio on ``casadi::SX``. These tests run the kernel's raw
Functions (``run_kernel``, Pinocchio's configuration as input, no wrapper) on arms that
together hold every one of those types -- two_link, UR5 (RY, RZ), Panda (RZ, prismatic PY
and unaligned), kinova (continuous RUBZ), and a URDF chain of all twelve -- and
compare all eight Functions with numeric Pinocchio at seeded random states. A joint
outside the collection must be refused with the kernel's message naming it.
"""

from __future__ import annotations

from pathlib import Path

import casadi
import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

from fbl_pin.exceptions import KernelError
from fbl_pin.symbolic import dynamic_parameters, run_kernel

pytestmark = pytest.mark.kernel

TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "urdf" / "two_link.urdf"
N_STATES = 20

# Both sides evaluate the same Pinocchio algorithm in double precision in a different
# operation order (casadi's expression graph vs Pinocchio's compiled code, and the
# symbolic inertia rebuilt from m, m c, I_o): the difference is rounding, ~1e-15 of the
# largest magnitude involved; 1e-10 of max(1, largest entry) leaves room for cancellation
# (the same bound as tests/test_symbolic_kernel.py).
TOLERANCE = 1e-10


#: A URDF chain of the twelve joint types of the arm collection, seeded geometry.
EVERY_ARM_JOINT = Path(__file__).parent / "data" / "every_arm_joint.urdf"


def _every_arm_joint() -> pin.Model:
    return pin.buildModelFromUrdf(str(EVERY_ARM_JOINT))


def _load(name: str) -> pin.Model:
    if name == "two_link":
        return pin.buildModelFromUrdf(str(TWO_LINK_URDF))
    if name == "every_arm_joint":
        return _every_arm_joint()
    return erd.load(name).model


ARMS = ("two_link", "ur5", "panda", "kinova", "every_arm_joint")


@pytest.fixture(scope="module", params=ARMS)
def arm(request: pytest.FixtureRequest) -> tuple[pin.Model, dict[str, casadi.Function]]:
    model = _load(request.param)
    return model, run_kernel(model)


def _close(symbolic: casadi.DM, numeric: np.ndarray) -> None:
    symbolic = np.asarray(symbolic, dtype=float).reshape(np.shape(numeric))
    scale = max(1.0, float(np.max(np.abs(numeric))))
    np.testing.assert_allclose(symbolic, numeric, rtol=0.0, atol=TOLERANCE * scale)


def test_the_synthetic_chain_holds_every_arm_joint_type() -> None:
    types = {joint.shortname() for joint in _every_arm_joint().joints[1:]}
    assert len(types) == 12


def test_every_function_matches_numeric_pinocchio(
    arm: tuple[pin.Model, dict[str, casadi.Function]],
) -> None:
    model, functions = arm
    data = model.createData()
    params = dynamic_parameters(model)
    rng = np.random.default_rng(4)
    for _ in range(N_STATES):
        # Seeded: q = neutral (+) a random displacement (a continuous joint's cos, sin).
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
        v, a, dq = (rng.uniform(-2.0, 2.0, model.nv) for _ in range(3))
        tau = rng.uniform(-20.0, 20.0, model.nv)
        _close(functions["rnea"](q, v, a, params), pin.rnea(model, data, q, v, a))
        _close(functions["nle"](q, v, params), pin.nonLinearEffects(model, data, q, v))
        _close(functions["gravity"](q, params), pin.computeGeneralizedGravity(model, data, q))
        _close(functions["crba"](q, params), pin.crba(model, data, q))  # binding: symmetric
        _close(functions["aba"](q, v, tau, params), pin.aba(model, data, q, v, tau))
        minv = pin.computeMinverse(model, data, q)
        _close(functions["minv"](q, params), np.triu(minv) + np.triu(minv, 1).T)
        pin.framesForwardKinematics(model, data, q)
        _close(
            functions["frame_position"](q),
            np.column_stack([placement.translation for placement in data.oMf]),
        )
        pin.framesForwardKinematics(model, data, pin.integrate(model, q, dq))
        rotations, positions = functions["frame_placement"](q, dq)
        _close(rotations, np.hstack([placement.rotation for placement in data.oMf]))
        _close(positions, np.column_stack([placement.translation for placement in data.oMf]))


@pytest.mark.parametrize(
    ("joint", "shortname"),
    [(pin.JointModelHZ(0.1), "JointModelHZ"), (pin.JointModelSpherical(), "JointModelSpherical")],
)
def test_joint_outside_the_arm_collection_is_refused(joint: pin.JointModel, shortname: str) -> None:
    # A helical joint has nq = nv = 1 like a revolute one; only the kernel can tell.
    model = pin.Model()
    model.name = "screw_arm"
    index = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "shoulder")
    index = model.addJoint(index, joint, pin.SE3.Identity(), "odd_joint")
    model.appendBodyToJoint(index, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(
        KernelError, match=f"joint 'odd_joint' of model 'screw_arm' is a {shortname}"
    ):
        run_kernel(model)
