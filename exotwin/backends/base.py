"""The Backend contract that simulation, replay and hardware all honour.

A backend is a context manager around one device session::

    with SimBackend(config) as backend:        # __enter__ does nothing dangerous
        obs = backend.reset()                  # start (or re-start) a session
        for _ in range(n):
            backend.command(controller(obs))   # applied until the next command
            obs = backend.read()
    # __exit__ -> close(): zero torque is sent and the device released, on every exit path

Time: in simulation, time advances by one control period on each `command`; on hardware it
advances with the clock and `read` returns the newest sample. Either way `Observation.time_s`
never decreases.

Subclasses implement `_reset`, `_read`, `_send` and `_release`; the base class owns the rules
every backend must keep (typed commands, zero torque on close, idempotent close, no use after
close), so no implementation can forget them. `exotwin.testing.check_backend` checks a backend
against this contract.
"""

from __future__ import annotations

import abc
from types import TracebackType

from exotwin.errors import BackendClosedError, ConfigError, ContractError
from exotwin.types import Observation, TorqueCommand

__all__ = ["Backend", "RealtimeBackend"]


class Backend(abc.ABC):
    """Abstract backend: `reset`, `read`, `command`, `close`, and a context manager."""

    def __init__(self) -> None:
        self._closed = False
        self._closing = False  # True while close() sends its zero command
        self._last_sent: TorqueCommand | None = None

    # -- what subclasses implement ---------------------------------------------------------
    @property
    @abc.abstractmethod
    def control_period_s(self) -> float:
        """Nominal time between samples, s."""

    @abc.abstractmethod
    def _reset(self, seed: int | None) -> Observation:
        """Start a session and return its first observation. Called by `reset`."""

    @abc.abstractmethod
    def _read(self) -> Observation:
        """Return the newest observation. Called by `read`."""

    @abc.abstractmethod
    def _send(self, command: TorqueCommand) -> None:
        """Send a validated command to the device. Called by `command`, and by `close` with
        zero torque (then `self._closing` is True: send it, but start nothing new)."""

    @abc.abstractmethod
    def _release(self) -> None:
        """Free the device (sockets, buses, simulators). Called once by `close`, after the
        zero-torque command."""

    @property
    def realtime(self) -> bool:
        """True when time advances with the wall clock (hardware): `run_loop` then paces ticks.
        False when each `command` advances time (simulation, replay): the loop runs flat out."""
        return False

    def record_extras(self, recorder: object, stamp_ns: int) -> None:
        """Write what only this backend knows (the twin's ground truth) for the current tick.
        Default: nothing."""
        return None

    # -- the contract ----------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> Observation:
        """Start (or restart) a session; returns the first observation.

        Args:
            seed: seeds everything random in the backend (simulation); ignored by hardware.
        """
        self._check_open()
        return self._reset(seed)

    def read(self) -> Observation:
        """The newest observation (never older than the previous one)."""
        self._check_open()
        return self._read()

    def command(self, command: TorqueCommand) -> None:
        """Apply `command` until the next one.

        Raises:
            ContractError: `command` is not a TorqueCommand.
            BackendClosedError: the backend was closed.
        """
        self._check_open()
        if not isinstance(command, TorqueCommand):
            raise ContractError(
                f"command() takes a TorqueCommand, got {type(command).__name__}; wrap torques as TorqueCommand(left_nm, right_nm)"
            )
        self._send(command)
        self._last_sent = command

    def close(self) -> None:
        """Send zero torque and release the device. Safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        self._closing = True
        try:
            zero = TorqueCommand.zero()
            self._send(zero)
            self._last_sent = zero
        finally:
            self._release()

    @property
    def closed(self) -> bool:
        """Whether `close` has run."""
        return self._closed

    @property
    def last_command(self) -> TorqueCommand | None:
        """The last command sent to the device (zero after close), or None before any."""
        return self._last_sent

    def _check_open(self) -> None:
        if self._closed:
            raise BackendClosedError(f"{type(self).__name__} is closed; create a new backend to start another session")

    def __enter__(self) -> Backend:
        self._check_open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class RealtimeBackend(Backend):
    """A backend on the wall clock (hardware, the TCP bridge): `run_loop` paces it at `rate_hz`.

    Args:
        rate_hz: control rate, Hz.
    """

    def __init__(self, rate_hz: float) -> None:
        super().__init__()
        if not rate_hz > 0:
            raise ConfigError(f"rate_hz must be > 0 Hz, got {rate_hz}")
        self._period = 1.0 / float(rate_hz)

    @property
    def control_period_s(self) -> float:
        return self._period

    @property
    def realtime(self) -> bool:
        return True
