"""A neural controller tuned online by a Lyapunov-based law (Lewis, Yeşildirek, Liu 1996).

No offline training: the output weights start at zero and are adapted every sample. With
e = q_d − q and the filtered error r = ė + Λ e, the law is Lewis's functional-link form

    τ = Ŵᵀ φ(x) + K_v r,        Ŵ̇ = F φ(x) rᵀ − κ F ‖r‖ Ŵ,

with x = [e; ė; q_d; q̇_d; q̈_d] and φ(x) = [1; tanh(V x + b)]: a first layer of ``hidden``
units whose weights V, b are drawn once from ``seed`` (a random functional link, fixed;
Lewis's two-layer version also tunes V) and the output weights Ŵ, shape (hidden + 1, nq),
tuned online. The Lyapunov function L = ½ rᵀ M r + ½ tr(W̃ᵀ F⁻¹ W̃) decreases outside a
ball whose size shrinks with K_v (Lewis et al., Theorem 3.1 for this e-modification
update, κ > 0: Ŵ stays bounded without persistent excitation). The bias unit φ₀ = 1 gives
the law an integral action on r: a constant torque error (gravity of a new payload) is
learned first. F = diag(γ M̂_jj) acts on the column of joint j (γ = ``learning_rate``,
M̂_jj the joint's inertia at the neutral configuration: the adaptation loop's frequency,
√(F‖φ‖²/M), is then alike on a heavy shoulder and a light wrist); κ = ``e_modification``.

Sampled at dt: Ŵ_{k+1} = Ŵ_k + dt (φ_k r_kᵀ − κ ‖r_k‖ Ŵ_k) F; the torque at sample k uses
Ŵ_k. The state of the law is Ŵ, column-major (entry i + (hidden + 1) j is Ŵ[i, j]).

K_v = K_v(gains) diag M̂(q_neutral): the only use of the robot's model is this scale of the
damping, so that the same gains suit a light and a heavy arm.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .._validation import check_positive
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..robot import Robot
from ..symbolic.dynamics import symbolic_joint_error
from .base import Controller, check_gains
from .slotine_li import inertia_scale, sliding_gains, sliding_reference
from .stateful_law import STATEFUL_LAW_INPUTS, STATEFUL_LAW_OUTPUTS, StatefulLaw, StateHistory

#: Default number of hidden units.
DEFAULT_HIDDEN = 10
#: Default γ of F = diag(γ M̂_jj) [1/s² per unit φ²]: on the thesis arm, F = (15 000, 5 000).
DEFAULT_LEARNING_RATE = 740.0
#: Default κ of the e-modification.
DEFAULT_E_MODIFICATION = 0.01


class NeuralAdaptiveController(Controller, StateHistory):
    """Lewis-style online-tuned network (module notes); its weights are the law's state.

    Parameters
    ----------
    robot : Robot
        Only its size and the scale of the damping (diag M̂ at the neutral configuration).
    gains : Gains, optional
        Λ = K_p / K_v and K_v diag M̂(q_neutral) (ω_n = 10 rad/s, ρ = 1 by default).
    dt : float
        Sample time [s] of the weight update.
    hidden : int
        Hidden units of the fixed random first layer.
    learning_rate : float
        γ > 0 of F = diag(γ M̂_jj).
    e_modification : float
        κ ≥ 0.
    seed : int
        Seed of the first layer's weights.

    Raises
    ------
    InvalidArgument
        For a non-positive size, rate or sample time, a negative κ or a K_v that is not
        positive.
    """

    name = "nn-adaptive"

    def __init__(
        self,
        robot: Robot,
        gains: Gains | None = None,
        *,
        dt: float = 1e-3,
        hidden: int = DEFAULT_HIDDEN,
        learning_rate: float = DEFAULT_LEARNING_RATE,
        e_modification: float = DEFAULT_E_MODIFICATION,
        seed: int = 0,
    ):
        if not isinstance(hidden, int) or isinstance(hidden, bool) or hidden < 1:
            raise InvalidArgument(f"hidden must be a positive integer; got {hidden!r}")
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise InvalidArgument(f"seed must be an integer; got {seed!r}")
        self.robot = robot
        self.nq = self.output_dimension = n = robot.nq
        self.gains = check_gains(gains, n)
        self.dt = check_positive("dt", dt)  # [s]
        self.sample_time = self.dt
        self.learning_rate = check_positive("learning_rate", learning_rate)
        self.e_modification = check_positive("e_modification", e_modification, allow_zero=True)
        self.hidden, self.seed = hidden, seed
        rng = np.random.default_rng(seed)
        inputs = 5 * n
        self.first_layer = rng.normal(0.0, 1.0 / np.sqrt(inputs), (hidden, inputs))
        self.first_bias = rng.uniform(-1.0, 1.0, hidden)
        self._lambda, self._damping = sliding_gains(robot, self.gains.kp, self.gains.kv)
        self.rates = self.learning_rate * inertia_scale(robot)  # F, per joint
        self._weights = np.zeros((hidden + 1, n))

    @property
    def weights(self) -> NDArray[np.float64]:
        """The output weights Ŵ, shape (hidden + 1, nq) (a copy)."""
        return self._weights.copy()

    def reset(self) -> None:
        """Restart from zero output weights (no prior knowledge)."""
        self._weights = np.zeros((self.hidden + 1, self.nq))

    def _features(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate([[1.0], np.tanh(self.first_layer @ x + self.first_bias)])

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque [N m]; the weights advance one sample."""
        e = self.robot.joint_error(y_desired, q)  # wraps a continuous joint's angle
        de = dy_desired - v
        r = -sliding_reference(e, de, dy_desired, ddy_desired, v, self._lambda)[2]
        # the reference on the state's turn: a whole turn of y_d changes no feature
        y_turned = q + e if self.robot.has_continuous_joints else y_desired
        phi = self._features(np.concatenate([e, de, y_turned, dy_desired, ddy_desired]))
        weights = self._weights
        tau = weights.T @ phi + self._damping * r
        norm = float(np.sqrt(r @ r))
        self._weights = weights + self.dt * (
            (np.outer(phi, r) - self.e_modification * norm * weights) * self.rates
        )
        return tau

    def restore_state_history(self, history: NDArray[np.float64]) -> None:
        """Adopt the weights of a compiled run (its last sample's, column-major)."""
        self._weights = np.reshape(history[-1], (self.hidden + 1, self.nq), order="F").copy()

    def run_report(self) -> dict[str, Any]:
        """Size of the learned weights at the end of the run."""
        return {"weights_norm": float(np.linalg.norm(self._weights))}

    def symbolic(self) -> StatefulLaw:
        """The same law as a CasADi Function; its state is Ŵ, column-major."""
        n, size = self.nq, (self.hidden + 1) * self.nq
        q, v, y_d, dy_d, ddy_d, kp, kv = (ca.SX.sym(port, n) for port in STATEFUL_LAW_INPUTS[:7])
        params = ca.SX.sym("params", 0)
        state = ca.SX.sym("state", size)
        weights = ca.reshape(state, self.hidden + 1, n)
        lam = kp / kv
        damping = kv * ca.DM(inertia_scale(self.robot))
        e = symbolic_joint_error(self.robot.continuous_joints, y_d, q)
        de = dy_d - v
        r = -sliding_reference(e, de, dy_d, ddy_d, v, lam)[2]
        y_turned = q + e if self.robot.has_continuous_joints else y_d
        x = ca.vertcat(e, de, y_turned, dy_d, ddy_d)
        phi = ca.vertcat(1.0, ca.tanh(ca.DM(self.first_layer) @ x + ca.DM(self.first_bias)))
        tau = weights.T @ phi + damping * r
        rates = ca.DM(self.rates).T  # a row: column j of Ŵ learns at F_j
        step = weights + self.dt * (
            (phi @ r.T - self.e_modification * ca.norm_2(r) * weights)
            * ca.repmat(rates, phi.shape[0], 1)
        )
        law = ca.Function(
            "nn_adaptive",
            [q, v, y_d, dy_d, ddy_d, kp, kv, params, state],
            [tau, ca.reshape(step, size, 1)],
            list(STATEFUL_LAW_INPUTS),
            list(STATEFUL_LAW_OUTPUTS),
        )
        output = ca.Function("output", [q], [q], ["q"], ["y"])
        labels = tuple(f"W[{i},{j}]" for j in range(n) for i in range(self.hidden + 1))
        return StatefulLaw(
            law,
            output,
            self.robot,
            self.gains,
            np.zeros(0),
            np.zeros(size),
            self.name,
            self.dt,
            labels,
        )
