"""Backends: one contract (`Backend`), implemented by the twin (`sim`), recordings (`replay`),
two AK80-9 on CAN (`can`) and the microcontroller bridge over TCP (`tcp`, served for tests and
demos by `bridge_sim`).

Importing this package imports no engine and no I/O library; each submodule imports its own
(`sim`: MuJoCo, `can`: python-can, `tcp`/`bridge_sim`: sockets).
"""

from exotwin.backends.base import Backend

__all__ = ["Backend"]
