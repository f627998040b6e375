"""One exception root for exotwin; every message names the problem and the fix."""

from __future__ import annotations

__all__ = [
    "BackendClosedError",
    "BackendError",
    "ConfigError",
    "ContractError",
    "ConvergenceError",
    "ExotwinError",
    "ModelError",
    "RecordingError",
]


class ExotwinError(Exception):
    """Root of every error exotwin raises on purpose."""


class ConfigError(ExotwinError, ValueError):
    """A setting, argument or input value is invalid (the message says which and what is valid)."""


class ModelError(ExotwinError):
    """An MJCF model is missing, does not compile, or lacks an element the code names."""


class RecordingError(ExotwinError):
    """A recording cannot be written or read, or lacks a topic the caller needs."""


class ConvergenceError(ExotwinError, RuntimeError):
    """An iterative solver (the torque-label estimator) did not reach its tolerance."""


class BackendError(ExotwinError):
    """A backend failed to read sensors or send commands."""


class BackendClosedError(BackendError):
    """A backend was used after `close()`."""


class ContractError(ExotwinError, AssertionError):
    """A backend breaks the Backend contract (raised by `exotwin.testing.check_backend`)."""
