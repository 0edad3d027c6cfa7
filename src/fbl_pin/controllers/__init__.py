"""Control laws; every one implements :class:`Controller`.

One file per law, beside the interface (``base.py``) and the symbolic form every
CasADi-expressible law shares (``symbolic_law.py``). :data:`LAWS` in ``registry.py``
declares each law once: its name, a one-line description, what it needs (a network, a
frame, a sample time) and whether it has a CasADi form. The command line, code generation,
the compiled loop and the robustness study read it.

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
}

if TYPE_CHECKING:
    from .base import Controller
    from .computed_torque import ComputedTorque, SymbolicComputedTorque
    from .feedback_linearization import FeedbackLinearization
    from .neural_computed_torque import NeuralComputedTorque
    from .neuro_feedback_linearization import NeuroFeedbackLinearization
    from .online_retraining import OnlineNeuralComputedTorque
    from .pd import PD
    from .registry import LAWS, Law, LawRequest, get_law, law_names, make_controller
    from .symbolic_law import LAW_INPUTS, SymbolicLaw, symbolic_form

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
    "OnlineNeuralComputedTorque",
    "SymbolicComputedTorque",
    "SymbolicLaw",
    "get_law",
    "law_names",
    "make_controller",
    "symbolic_form",
]

__getattr__, __dir__ = lazy_names(__name__, _PUBLIC, __all__)
