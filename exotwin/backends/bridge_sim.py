"""`exotwin bridge-sim`: the reference microcontroller side of the bridge protocol, serving the
twin over TCP, so the whole TCP path runs end to end without hardware.

Per control period it sends one sensor frame (the twin's sensed values) and applies the newest
command. Two pacings:

* lockstep (default): after each sensor frame it waits for the host's command (at most
  `watchdog_s`), then steps the twin with it: deterministic, as fast as the host.
* realtime: it ticks on its own clock at `rate_hz` like firmware would, applying whatever
  command arrived last.

Either way it keeps the firmware's rules (docs/protocol.md): zero torque until a command with
ENABLE arrives, zero torque when no command arrived within `watchdog_s` (status bit
WATCHDOG_TRIPPED), zero torque on disconnect, one client at a time (a second one gets a BUSY
frame and is closed), a client that sends nothing for `connection_timeout_s` is dropped, and a
fresh twin per connection.
Fault injection for tests: `corrupt_next_crc`, `drop_client`, `estop`, `motor_error`,
`freeze_imu`, `temperature_c`.

Each session starts with `gc.freeze()` (process-wide): a full collection over the twin's ~100,000
objects takes ~60 ms, which the host saw as a late tick (an overrun fault). Each new session
first unfreezes and collects (the twin of the connection before is freed), so memory stays flat across
sessions.
"""

from __future__ import annotations

import contextlib
import gc
import math
import select
import socket
import threading
import time
from dataclasses import dataclass, replace

from exotwin.backends.bridge_protocol import (
    COMMAND_ENABLE,
    STATUS_ESTOP,
    STATUS_MOTORS_ENABLED,
    STATUS_WATCHDOG_TRIPPED,
    CommandPayload,
    FrameParser,
    FrameType,
    SensorPayload,
    encode_frame,
)
from exotwin.errors import ConfigError
from exotwin.sim import TwinConfig, TwinSample, make_twin

__all__ = ["BridgeSim", "Injection"]


@dataclass
class Injection:
    """Faults to inject (tests and demos); read by the serving thread each tick."""

    corrupt_next_crc: bool = False
    drop_client: bool = False
    estop: bool = False
    motor_error: tuple[int, int] = (0, 0)
    freeze_imu: bool = False
    temperature_c: tuple[float, float] = (35.0, 35.0)


class BridgeSim:
    """The twin behind the bridge protocol on `host:port` (port 0: pick a free one).

    Args:
        config: the twin run served to each client (duration caps a session; default: the
            default person, an hour). Its person is built here, before the bridge listens.
        host, port: where to listen.
        lockstep: wait for each command (deterministic) instead of ticking on the clock.
        watchdog_s: zero torque when no command arrived for this long, s (the torque watchdog).
        connection_timeout_s: drop a client that sent no frame at all (command or heartbeat)
            for this long, s (the connection watchdog), so an idle client cannot hold the bridge.
        seed: the twin's seed for every session.
    """

    def __init__(
        self,
        config: TwinConfig | None = None,
        host: str = "127.0.0.1",
        port: int = 0,
        lockstep: bool = True,
        watchdog_s: float = 0.05,
        seed: int | None = 0,
        connection_timeout_s: float = 1.0,
    ) -> None:
        self.config = config or TwinConfig(duration_s=3600.0)
        # build the person now, not when a client connects: the MyoLeg person takes seconds to
        # build the first time (then `build_person3d` hands out copies), longer than a host
        # waits for its first sensor frame
        make_twin(self.config)
        self.lockstep = lockstep
        self.watchdog_s = watchdog_s
        self.connection_timeout_s = connection_timeout_s
        self.refused = 0
        self.dropped_idle = 0
        self.seed = seed
        self.inject = Injection()
        try:
            self._server = socket.create_server((host, port))
        except (OSError, OverflowError) as exc:
            raise ConfigError(
                f"cannot listen on {host}:{port} ({getattr(exc, 'strerror', None) or exc}): "
                "choose a local address (--host 127.0.0.1) and a free port (--port 0 picks one)"
            ) from None
        self._server.settimeout(0.1)
        self.host, self.port = self._server.getsockname()[:2]
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.sessions = 0
        self.ticks = 0
        self.last_applied_nm = (0.0, 0.0)

    def __enter__(self) -> BridgeSim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> BridgeSim:
        self._thread = threading.Thread(target=self.serve_forever, name="bridge-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._server.close()

    def serve_forever(self) -> None:
        """Accept clients one after another until `stop()`."""
        while not self._stop.is_set():
            try:
                conn, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with conn:
                if self.sessions:  # free the twin of the connection before (frozen: only a full collection finds its
                    gc.unfreeze()  # cycles) now, before the new connection's clock starts, not while a host ticks
                    gc.collect()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self.sessions += 1
                with contextlib.suppress(OSError):  # client went away: zero torque, the next client starts fresh
                    self._serve(conn)
                self.last_applied_nm = (0.0, 0.0)

    @staticmethod
    def _gone(conn: socket.socket) -> bool:
        """Whether the session's client has closed its end (EOF pending)."""
        try:
            return select.select([conn], [], [], 0)[0] != [] and conn.recv(1, socket.MSG_PEEK) == b""
        except OSError:
            return True

    def _refuse_waiting(self, conn: socket.socket) -> bool:
        """Answer every connection waiting while a session runs with BUSY, then close it; returns
        False when the session's own client has gone (the waiting host is served next)."""
        while select.select([self._server], [], [], 0)[0]:
            if self._gone(conn):
                return False
            try:
                other, _ = self._server.accept()
            except OSError:
                return True
            with other:
                self.refused += 1
                with contextlib.suppress(OSError):
                    other.sendall(encode_frame(FrameType.BUSY, 0, int(time.monotonic() * 1e6)))
        return True

    def _sensor(self, s: TwinSample, imu_age_us: int, status: int) -> SensorPayload:
        inj = self.inject
        return SensorPayload(
            accel_m_s2=tuple(float(v) for v in s.accel_imu_m_s2.reshape(9)),
            gyro_rad_s=tuple(float(v) for v in s.gyro_imu_rad_s.reshape(9)),
            motor_angle_rad=(float(s.motor_angle_rad[0]), float(s.motor_angle_rad[1])),
            motor_velocity_rad_s=(float(s.motor_velocity_rad_s[0]), float(s.motor_velocity_rad_s[1])),
            motor_torque_nm=(float(s.motor_torque_nm[0]), float(s.motor_torque_nm[1])),
            motor_temperature_c=inj.temperature_c,
            motor_error=inj.motor_error,
            status=status | (STATUS_ESTOP if inj.estop else 0),
            imu_age_us=imu_age_us,
        )

    def _serve(self, conn: socket.socket) -> None:
        twin = make_twin(self.config)
        sample = twin.reset(self.seed)
        # firmware does not pause: move everything alive now (MuJoCo, dm_control, numpy and their
        # modules) out of the collector's reach, so that a full collection during the session
        # scans only the session's own objects (it took tens of ms, a late tick for the host)
        gc.freeze()
        period = 1.0 / self.config.control_hz
        parser = FrameParser()
        seq = 0
        torque = (0.0, 0.0)
        last_cmd_t = -math.inf
        last_rx_t = time.monotonic()
        frozen: SensorPayload | None = None
        frozen_t = 0.0
        next_tick = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if not self._refuse_waiting(conn):
                return
            if now - last_rx_t > self.connection_timeout_s:
                self.dropped_idle += 1
                return
            watchdog = now - last_cmd_t > self.watchdog_s
            status = (STATUS_WATCHDOG_TRIPPED if watchdog else 0) | (0 if watchdog else STATUS_MOTORS_ENABLED)
            payload = self._sensor(sample, 0, status)
            if self.inject.freeze_imu:
                if frozen is None:
                    frozen, frozen_t = payload, now
                age = int((now - frozen_t) * 1e6)
                payload = replace(payload, accel_m_s2=frozen.accel_m_s2, gyro_rad_s=frozen.gyro_rad_s, imu_age_us=age)
            else:
                frozen = None
            seq += 1
            frame = bytearray(encode_frame(FrameType.SENSOR, seq, int(now * 1e6), payload))
            if self.inject.corrupt_next_crc:
                frame[-1] ^= 0xFF
                self.inject.corrupt_next_crc = False
            if self.inject.drop_client:
                self.inject.drop_client = False
                return
            conn.sendall(frame)
            # wait for a command (lockstep) or for the next tick (realtime)
            deadline = now + self.watchdog_s if self.lockstep else next_tick + period
            got = False
            while not got:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                conn.settimeout(remaining)
                try:
                    data = conn.recv(65536)
                except TimeoutError:
                    break
                if not data:
                    return
                frames, _errors = parser.feed(data)
                if frames:
                    last_rx_t = time.monotonic()
                for f in frames:
                    if f.type == FrameType.COMMAND and isinstance(f.payload, CommandPayload):
                        last_cmd_t = time.monotonic()
                        p = f.payload
                        ok = bool(p.flags & COMMAND_ENABLE) and all(math.isfinite(v) for v in p.torque_nm)
                        torque = p.torque_nm if ok and not self.inject.estop else (0.0, 0.0)
                        got = self.lockstep or got
            if time.monotonic() - last_cmd_t > self.watchdog_s:
                torque = (0.0, 0.0)
            if not self.lockstep:
                next_tick += period
                pause = next_tick - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
            if twin.time_s + period > self.config.duration_s + 1e-9:
                return
            self.last_applied_nm = (float(torque[0]), float(torque[1]))
            sample = twin.step(*self.last_applied_nm)
            self.ticks += 1
