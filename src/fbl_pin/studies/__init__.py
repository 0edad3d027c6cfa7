"""Studies built on the library: the thesis's chapter 5, Monte Carlo robustness."""

from .thesis import Reproduction, Row, reproduce

__all__ = ["Reproduction", "Row", "reproduce"]
