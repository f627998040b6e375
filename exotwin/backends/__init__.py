"""Backends: one contract (`Backend`), implemented by the twin and (later) replay, CAN and TCP.

Importing this package does not import MuJoCo; `exotwin.backends.sim` does.
"""

from exotwin.backends.base import Backend

__all__ = ["Backend"]
