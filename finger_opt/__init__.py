"""finger-opt: design underactuated, tendon-driven robot fingers."""

__version__ = "0.1.0"
