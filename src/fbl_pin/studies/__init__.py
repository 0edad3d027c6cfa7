"""Studies built on the library: the thesis's chapter 5, Monte Carlo robustness."""

from .robustness import Robustness, mass_error_sweep
from .thesis import Reproduction, Row, reproduce

__all__ = ["Reproduction", "Robustness", "Row", "mass_error_sweep", "reproduce"]
