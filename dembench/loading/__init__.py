"""Loading protocols: boundary drivers that turn a specimen into an experiment."""

from .biaxial import BiaxialTest

__all__ = ["BiaxialTest"]
