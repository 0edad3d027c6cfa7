"""Control laws; every one implements :class:`Controller`.

One file per law, beside the interface (``base.py``) and the symbolic form every
CasADi-expressible law shares (``symbolic_law.py``). :data:`LAWS` in ``registry.py``
declares each law once: its name, a one-line description, what it needs (a network, a
frame, a sample time) and whether it has a CasADi form. The command line, code generation,
the compiled loop and the robustness study read it.

Adding a law is one new file here plus one :class:`Law` entry in ``registry.py``.
"""

from .base import Controller
from .computed_torque import ComputedTorque, SymbolicComputedTorque
from .feedback_linearization import FeedbackLinearization
from .neural_computed_torque import NeuralComputedTorque
from .neuro_feedback_linearization import NeuroFeedbackLinearization
from .online_retraining import OnlineNeuralComputedTorque
from .pd import PD
from .registry import LAWS, Law, LawRequest, get_law, law_names, make_controller
from .symbolic_law import LAW_INPUTS, SymbolicLaw, symbolic_form
from .task_space import NumericTaskSpaceControl, TaskSpaceControl

__all__ = [
    "LAWS",
    "LAW_INPUTS",
    "PD",
    "ComputedTorque",
    "Controller",
    "FeedbackLinearization",
    "Law",
    "LawRequest",
    "NeuralComputedTorque",
    "NeuroFeedbackLinearization",
    "NumericTaskSpaceControl",
    "OnlineNeuralComputedTorque",
    "SymbolicComputedTorque",
    "SymbolicLaw",
    "TaskSpaceControl",
    "get_law",
    "law_names",
    "make_controller",
    "symbolic_form",
]
