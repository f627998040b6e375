"""`open_backend(spec)`: one backend from a spec string, for the CLI and for Python users alike.

Specs:

* ``sim``: the twin (`SimBackend`) built from `twin_config`;
* ``replay:FILE.mcap``: a recording replayed tick by tick (`ReplayBackend`);
* ``tcp:HOST:PORT``: the microcontroller bridge (`TcpBackend`);
* ``can:CHANNEL``: two AK80-9s on a CAN bus (`CanBackend`), with IMUs from `imu` (``tcp:HOST:PORT``
  for the bridge's IMUs, ``static`` for a bench stand-in).

Each backend's heavy dependency (MuJoCo, python-can, sockets) is imported only when its spec is
opened.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from exotwin.backends.base import Backend
from exotwin.errors import ConfigError

if TYPE_CHECKING:
    from exotwin.backends.can_config import CanConfig
    from exotwin.backends.imu import ImuSource
    from exotwin.sim import TwinConfig

__all__ = ["BACKEND_KINDS", "open_backend", "open_imu_source"]

BACKEND_KINDS = ("sim", "replay", "tcp", "can")


def open_imu_source(spec: str) -> ImuSource:
    """An IMU source from ``tcp:HOST:PORT`` or ``static``.

    Raises:
        ConfigError: any other spec.
    """
    if spec == "static":
        from exotwin.backends.imu import StaticImuSource

        return StaticImuSource()
    if spec.startswith("tcp:"):
        from exotwin.backends.tcp import TcpImuSource, parse_address

        return TcpImuSource(*parse_address(spec[4:]))
    raise ConfigError(f"IMU source must be tcp:HOST:PORT or static, got {spec!r}")


def open_backend(
    spec: str,
    *,
    twin_config: TwinConfig | None = None,
    rate_hz: float = 100.0,
    can: CanConfig | None = None,
    imu: str | None = None,
    require_imu: bool = True,
) -> Backend:
    """Open the backend that `spec` names (see the module docstring).

    Args:
        spec: ``sim`` | ``replay:FILE.mcap`` | ``tcp:HOST:PORT`` | ``can:CHANNEL``.
        twin_config: the twin's configuration for ``sim`` (default `TwinConfig()`: the
            default person, MyoLeg; the exoskeleton is always worn).
        rate_hz: control rate of the hardware backends, Hz.
        can: the CAN settings (`CanConfig`); the spec's channel and `rate_hz` replace its own.
        imu: IMU source for ``can`` (``tcp:HOST:PORT`` or ``static``).
        require_imu: whether the controller reads IMUs (`Policy.needs_imu`); CAN refuses to start
            without an IMU source when it does.

    Raises:
        ConfigError: an unknown kind or a malformed spec, naming the valid forms.
    """
    kind, _, rest = spec.partition(":")
    if kind == "sim":
        from exotwin.backends.sim import SimBackend
        from exotwin.sim import TwinConfig

        cfg = twin_config if twin_config is not None else TwinConfig()
        return SimBackend(replace(cfg, exo=True))
    if kind == "replay":
        from exotwin.backends.replay import ReplayBackend

        if not rest:
            raise ConfigError("--backend replay:FILE.mcap needs a recording")
        return ReplayBackend(rest)
    if kind == "tcp":
        from exotwin.backends.tcp import TcpBackend, parse_address

        host, port = parse_address(rest)
        return TcpBackend(host, port, rate_hz=rate_hz)
    if kind == "can":
        from exotwin.backends.can import CanBackend, CanConfig

        config = replace(can if can is not None else CanConfig(), channel=rest or "can0", rate_hz=rate_hz)
        source = open_imu_source(imu) if imu else None
        return CanBackend(config, imu_source=source, require_imu=require_imu)
    raise ConfigError(f"--backend {spec!r}: expected sim, replay:FILE, tcp:HOST:PORT or can:CHANNEL")
