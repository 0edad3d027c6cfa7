"""Control laws; every one implements :class:`Controller`.

One file per law, beside the interface (``base.py``) and the symbolic form every
CasADi-expressible law shares (``symbolic_law.py``; ``stateful_law.py`` for the laws whose
state -- an estimate, online-tuned weights -- is a port of that form). :data:`LAWS` in
``registry.py`` declares each law once: its name, a one-line description, what it needs
(a network, a frame, a sample time) and whether it has a CasADi form. The command line,
code generation, the compiled loop and the robustness study read it.

Adding a law is one new file here plus one :class:`Law` entry in ``registry.py``.

The names load on first use (:mod:`fbl_pin._lazy`): importing one law's module does
not import the others. A new public name is one entry in ``_PUBLIC``, one in
``__all__`` and one import under ``TYPE_CHECKING``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

#: Public name -> the module that defines it (imported on first use).
_PUBLIC: dict[str, str] = {
    "LAWS": "registry",
    "LAW_INPUTS": "symbolic_law",
    "PD": "pd",
    "ComputedTorque": "computed_torque",
    "Controller": "base",
    "FeedbackLinearization": "feedback_linearization",
    "Law": "registry",
    "LawRequest": "registry",
    "NeuralComputedTorque": "neural_computed_torque",
    "NeuroFeedbackLinearization": "neuro_feedback_linearization",
    "OnlineNeuralComputedTorque": "online_retraining",
    "SymbolicComputedTorque": "computed_torque",
    "SymbolicLaw": "symbolic_law",
    "get_law": "registry",
    "law_names": "registry",
    "make_controller": "registry",
    "symbolic_form": "symbolic_law",
    "AdaptiveComputedTorque": "adaptive",
    "NeuralAdaptiveController": "nn_adaptive",
    "ParameterBounds": "parameter_bounds",
    "RobustComputedTorque": "robust",
    "STATEFUL_LAW_INPUTS": "stateful_law",
    "StatefulLaw": "stateful_law",
    "NumericTaskSpaceControl": "task_space",
    "TaskSpaceControl": "task_space",
    "LiteralNeuroFeedbackLinearization": "literal_nfl",
    "MidSamplePrediction": "mid_sample",
    "SAMPLINGS": "mid_sample",
}

if TYPE_CHECKING:
    from .adaptive import AdaptiveComputedTorque
    from .base import Controller
    from .computed_torque import ComputedTorque, SymbolicComputedTorque
    from .feedback_linearization import FeedbackLinearization
    from .literal_nfl import LiteralNeuroFeedbackLinearization
    from .mid_sample import SAMPLINGS, MidSamplePrediction
    from .neural_computed_torque import NeuralComputedTorque
    from .neuro_feedback_linearization import NeuroFeedbackLinearization
    from .nn_adaptive import NeuralAdaptiveController
    from .online_retraining import OnlineNeuralComputedTorque
    from .parameter_bounds import ParameterBounds
    from .pd import PD
    from .registry import LAWS, Law, LawRequest, get_law, law_names, make_controller
    from .robust import RobustComputedTorque
    from .stateful_law import STATEFUL_LAW_INPUTS, StatefulLaw
    from .symbolic_law import LAW_INPUTS, SymbolicLaw, symbolic_form
    from .task_space import NumericTaskSpaceControl, TaskSpaceControl

__all__ = [
    "LAWS",
    "LAW_INPUTS",
    "PD",
    "SAMPLINGS",
    "STATEFUL_LAW_INPUTS",
    "AdaptiveComputedTorque",
    "ComputedTorque",
    "Controller",
    "FeedbackLinearization",
    "Law",
    "LawRequest",
    "LiteralNeuroFeedbackLinearization",
    "MidSamplePrediction",
    "NeuralAdaptiveController",
    "NeuralComputedTorque",
    "NeuroFeedbackLinearization",
    "NumericTaskSpaceControl",
    "OnlineNeuralComputedTorque",
    "ParameterBounds",
    "RobustComputedTorque",
    "StatefulLaw",
    "SymbolicComputedTorque",
    "SymbolicLaw",
    "TaskSpaceControl",
    "get_law",
    "law_names",
    "make_controller",
    "symbolic_form",
]

__getattr__, __dir__ = lazy_names(__name__, _PUBLIC, __all__)
