"""Exception hierarchy of pinhop: every error a user can cause derives from PinhopError."""

from __future__ import annotations


class PinhopError(Exception):
    """Base class of every error pinhop raises on purpose."""


class ModelError(PinhopError):
    """The robot description is unusable (missing link or frame, bad mass or inertia)."""


class ConfigurationError(PinhopError, ValueError):
    """A configuration, velocity or parameter is invalid (NaN, outside joint limits, ...)."""


class InfeasibleHopError(PinhopError):
    """The requested hop cannot be planned; the message names the cause."""


class ContactError(PinhopError):
    """A contact condition is violated (ground pulling, slipping, foot tipping)."""


class SimulationError(PinhopError):
    """A closed-loop run stopped early (robot fell, foot tipped, contact slipped)."""
