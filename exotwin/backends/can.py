"""CanBackend: two AK80-9 actuators in MIT mode over python-can, and a virtual AK80-9.

The only module that imports python-can. Replies are decoded in python-can's listener thread
into the newest state per motor (matched on data byte 0, not the arbitration id); anything
that goes wrong there (error frames, undecodable replies, send failures) is queued and handed
to the controller with the next `read()` as `Observation.device_faults`, so no fault is lost in
the listener thread. Torque-only commands (Kp = Kd = 0).

Mounting: the two motors face opposite ways, so `signs` maps drive direction to hip flexion
(default left +1, right -1: check on the bench that flexing each hip reads a positive angle)
and `zero_offsets_rad` moves the drive's zero to the thigh hanging along the trunk.

On a Jetson: ``sudo ip link set can0 up type can bitrate 1000000`` then
``exotwin run --backend can:can0 --imu tcp:HOST:PORT --model MODEL``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import can

from exotwin.backends.ak80 import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    SPECIAL_FRAMES,
    V3_COMMAND_BASE,
    V3_FEEDBACK_BASE,
    AK80Params,
    MitCommand,
    MotorReply,
    ProtocolError,
    pack_command,
    pack_command_v3,
    pack_reply,
    pack_servo_reply_v3,
    params_for,
    unpack_command,
    unpack_command_v3,
    unpack_reply,
    unpack_servo_reply_v3,
)
from exotwin.backends.base import RealtimeBackend
from exotwin.backends.imu import ImuSource
from exotwin.errors import BackendError, ConfigError
from exotwin.types import ImuReading, MotorReading, Observation, TorqueCommand

__all__ = ["CanBackend", "VirtualAK80", "open_bus"]

_NAN3 = (math.nan, math.nan, math.nan)


def open_bus(channel: str, interface: str = "socketcan", bitrate: int = 1_000_000) -> Any:
    """Open a python-can bus with an error that says how to fix it."""
    try:
        if interface == "virtual":
            return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise BackendError(
            f"cannot open CAN channel {channel!r} ({interface}): {exc}; is the interface up? "
            f"(`sudo ip link set {channel} up type can bitrate {bitrate}`)"
        ) from exc


class CanBackend(RealtimeBackend):
    """Two AK80-9 in MIT mode (torque only) on one CAN bus, plus an IMU source.

    Args:
        channel: CAN channel ("can0"; any name with interface="virtual").
        interface: python-can interface ("socketcan", "pcan", "virtual", ...).
        motor_ids: CAN ids of (left, right).
        firmware: "legacy", "v1.1", "v2.0", "v3" or "auto" (detect at start-up).
        params: packing ranges (overrides the preset; see `exotwin.backends.ak80.AK80Params`).
        imu_source: the IMUs (not on this bus); required unless `require_imu` is False.
        require_imu: refuse to start without IMUs (the TCN needs them).
        signs, zero_offsets_rad: drive angle -> hip flexion angle = sign * (drive - offset).
        rate_hz: control rate, Hz.
        reply_timeout_s: how long start-up waits for each motor to answer, s.
        zero_on_start: send "set zero" at start-up (the drive then goes quiet ~1 s).
        zero_silence_s: how long to wait after "set zero", s.
        bus: an already open python-can bus (tests); closed by the caller.
    """

    def __init__(
        self,
        channel: str = "can0",
        interface: str = "socketcan",
        motor_ids: Sequence[int] = (1, 2),
        firmware: str = "legacy",
        params: AK80Params | None = None,
        imu_source: ImuSource | None = None,
        require_imu: bool = True,
        signs: Sequence[float] = (1.0, -1.0),
        zero_offsets_rad: Sequence[float] = (0.0, 0.0),
        rate_hz: float = 100.0,
        reply_timeout_s: float = 0.2,
        zero_on_start: bool = False,
        zero_silence_s: float = 1.0,
        bus: Any = None,
        bitrate: int = 1_000_000,
    ) -> None:
        super().__init__(rate_hz)
        if len(motor_ids) != 2 or len(set(motor_ids)) != 2 or not all(0 < int(i) < 0x80 for i in motor_ids):
            raise ConfigError(f"motor_ids must be two different CAN ids in 1..127 (left, right), got {motor_ids!r}")
        if any(abs(s) != 1 for s in signs):
            raise ConfigError(f"signs must be +1 or -1 per motor, got {signs!r}")
        if firmware != "auto":
            params = params or params_for(firmware)
        if require_imu and imu_source is None:
            raise ConfigError(
                "CanBackend has no IMU source and the IMUs are not on the CAN bus; pass imu_source= "
                "(e.g. --imu tcp:HOST:PORT) or require_imu=False for a controller that needs no IMUs"
            )
        self.channel, self.interface, self.bitrate = channel, interface, bitrate
        self.motor_ids = (int(motor_ids[0]), int(motor_ids[1]))
        self.firmware = firmware
        self.params = params
        self.imu_source = imu_source
        self.signs = (float(signs[0]), float(signs[1]))
        self.offsets = (float(zero_offsets_rad[0]), float(zero_offsets_rad[1]))
        self.reply_timeout_s = float(reply_timeout_s)
        self.zero_on_start = zero_on_start
        self.zero_silence_s = float(zero_silence_s)
        self._bus = bus
        self._own_bus = bus is None
        self._notifier: Any = None
        self._lock = threading.Lock()
        self._latest: dict[int, tuple[float, MotorReply]] = {}
        self._faults: list[str] = []
        self._t0 = time.monotonic()
        self._last_time_s = 0.0
        self.frames_received = 0

    # -- the listener thread ---------------------------------------------------------------
    def _on_message(self, msg: Any) -> None:
        now = time.monotonic()
        try:
            if msg.is_error_frame:
                self._fault(f"CAN error frame on {self.channel}")
                return
            if self.params is None:
                return
            if msg.is_extended_id and msg.arbitration_id >> 8 == V3_FEEDBACK_BASE >> 8:
                if self.params.firmware != "v3":
                    return
                reply = unpack_servo_reply_v3(msg.arbitration_id, bytes(msg.data), self.params)
            elif not msg.is_extended_id and 6 <= len(msg.data) <= 8 and msg.data[0] in self.motor_ids:
                if bytes(msg.data) in SPECIAL_FRAMES or self.params.firmware != "legacy":
                    return
                reply = unpack_reply(bytes(msg.data), self.params)
            else:
                return  # another device's traffic (or our own commands echoed)
            if reply.motor_id not in self.motor_ids:
                return
            with self._lock:
                self._latest[reply.motor_id] = (now, reply)
                self.frames_received += 1
        except ProtocolError as exc:
            self._fault(f"undecodable CAN reply: {exc}")
        except Exception as exc:  # never let the listener thread die silently
            self._fault(f"CAN listener error: {type(exc).__name__}: {exc}")

    def _fault(self, text: str) -> None:
        with self._lock:
            self._faults.append(text)

    # -- frames out -------------------------------------------------------------------------
    def _tx(self, motor_id: int, data: bytes, v3: bool) -> None:
        arb = (V3_COMMAND_BASE | motor_id) if v3 else motor_id
        try:
            self._bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=v3), timeout=0.01)
        except can.CanError as exc:
            self._fault(f"CAN send to motor {motor_id} failed: {exc}")

    def _wait_replies(self, since: float, timeout: float) -> set[int]:
        end = time.monotonic() + timeout
        while True:
            with self._lock:
                got = {i for i, (t, _) in self._latest.items() if t >= since}
            if got >= set(self.motor_ids) or time.monotonic() >= end:
                return got
            time.sleep(0.001)

    def _enter(self, firmware: str) -> set[int]:
        self.params = params_for(firmware) if self.firmware == "auto" else self.params
        since = time.monotonic()
        for mid in self.motor_ids:
            self._tx(mid, ENTER_MOTOR_MODE, v3=firmware == "v3")
        return self._wait_replies(since, self.reply_timeout_s)

    def _reset(self, seed: int | None) -> Observation:
        if self._bus is None:
            self._bus = open_bus(self.channel, self.interface, self.bitrate)
        if self._notifier is None:
            self._notifier = can.Notifier(self._bus, [self._on_message], timeout=0.05)
        with self._lock:
            self._latest.clear()
            self._faults.clear()
        if self.firmware == "auto":
            got: set[int] = set()
            for fw in ("legacy", "v3"):
                got = self._enter(fw)
                if got:
                    self.detected_firmware = fw
                    break
        else:
            got = self._enter(self.params.firmware if self.params else "legacy")
        missing = set(self.motor_ids) - got
        if missing:
            raise BackendError(
                f"no reply from motor id(s) {sorted(missing)} on {self.channel} within {self.reply_timeout_s:g} s "
                f"after 'enter motor mode' (firmware {self.firmware}): powered? right ids? 1 Mbit/s? "
                "try firmware='auto'"
            )
        if self.zero_on_start:
            for mid in self.motor_ids:
                self._tx(mid, SET_ZERO, v3=self.params is not None and self.params.firmware == "v3")
            time.sleep(self.zero_silence_s)
            self._send(TorqueCommand.zero())
            self._wait_replies(time.monotonic(), self.reply_timeout_s)
        self._t0 = time.monotonic()
        self._last_time_s = 0.0
        return self._read()

    def _read(self) -> Observation:
        now = time.monotonic()
        with self._lock:
            faults = tuple(self._faults)
            self._faults.clear()
            latest = dict(self._latest)
        motors = []
        stamps = []
        for k, mid in enumerate(self.motor_ids):
            if mid in latest:
                t, r = latest[mid]
                s = self.signs[k]
                motors.append(
                    MotorReading(
                        s * r.angle_rad - s * self.offsets[k],
                        s * r.velocity_rad_s,
                        s * r.torque_nm,
                        r.temperature_c,
                        r.error_code,
                    )
                )
                stamps.append(t)
            else:
                motors.append(MotorReading(math.nan, math.nan, math.nan))
                stamps.append(-math.inf)
        imus: tuple[ImuReading, ...] = (ImuReading(_NAN3, _NAN3),) * 3
        imu_stamp = -math.inf
        if self.imu_source is not None:
            sample = self.imu_source.latest()
            if sample is not None:
                imu_stamp, imus = sample[0], sample[1]
        else:
            imu_stamp = now  # no IMU-dependent controller may run (require_imu)
            imus = (ImuReading((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),) * 3
        t = max(now - self._t0, self._last_time_s)
        self._last_time_s = t
        return Observation(
            time_s=t,
            thigh_left=imus[0],
            thigh_right=imus[1],
            torso=imus[2],
            hip_left=motors[0],
            hip_right=motors[1],
            imu_stamp_s=max(imu_stamp - self._t0, -1e9),
            motor_stamp_s=max(min(stamps) - self._t0, -1e9),
            device_faults=faults,
        )

    def _send(self, command: TorqueCommand) -> None:
        if self._bus is None or self.params is None:
            return
        v3 = self.params.firmware == "v3"
        for k, mid in enumerate(self.motor_ids):
            tau = self.signs[k] * (command.left_nm if k == 0 else command.right_nm)
            cmd = MitCommand(torque_nm=tau)
            self._tx(mid, pack_command_v3(cmd, self.params) if v3 else pack_command(cmd, self.params), v3)

    def _release(self) -> None:
        try:
            if self._bus is not None and self.params is not None:
                for mid in self.motor_ids:
                    self._tx(mid, EXIT_MOTOR_MODE, v3=self.params.firmware == "v3")
        finally:
            if self._notifier is not None:
                self._notifier.stop()
                self._notifier = None
            if self._own_bus and self._bus is not None:
                self._bus.shutdown()
            self._bus = None


# -- the virtual motor -------------------------------------------------------------------------
@dataclass
class _MotorState:
    angle_rad: float = 0.0
    velocity_rad_s: float = 0.0
    torque_nm: float = 0.0
    motor_mode: bool = False
    temperature_c: float = 30.0
    error_code: int = 0
    muted: bool = False
    silent_until: float = 0.0
    last_t: float = field(default_factory=time.monotonic)
    commands: int = 0


class VirtualAK80:
    """AK80-9 drives on a python-can bus that answer MIT frames the way the drive does.

    Each motor: enters/leaves motor mode on the special frames (and answers them), zeroes its
    angle on "set zero" and then stays quiet for `zero_silence_s`, ignores commands outside
    motor mode, computes ``t = Kp (p - p_m) + Kd (v - v_m) + t_ff`` clamped to +-t_max, integrates
    ``J w' = t - b w`` over the wall time since its last command, and replies. Faults can be
    injected per motor: `set_error`, `set_temperature`, `mute`; and `send_error_frame`.

    Args:
        channel: the python-can virtual channel name shared with the backend.
        motor_ids: ids to answer.
        params: firmware dialect and ranges (legacy or v3).
        inertia_kg_m2, damping_nm_s: the output-side load (0.0156 kg·m², the exo's M).
    """

    def __init__(
        self,
        channel: str,
        motor_ids: Sequence[int] = (1, 2),
        params: AK80Params | None = None,
        inertia_kg_m2: float = 0.0156,
        damping_nm_s: float = 0.05,
        zero_silence_s: float = 1.0,
    ) -> None:
        self.params = params or params_for("legacy")
        self.motors = {int(i): _MotorState() for i in motor_ids}
        self.inertia, self.damping = float(inertia_kg_m2), float(damping_nm_s)
        self.zero_silence_s = float(zero_silence_s)
        self.bus = open_bus(channel, "virtual")
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._serve, name=f"VirtualAK80-{channel}", daemon=True)

    def __enter__(self) -> VirtualAK80:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> VirtualAK80:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.bus.shutdown()

    # fault injection
    def set_error(self, motor_id: int, code: int) -> None:
        with self._lock:
            self.motors[motor_id].error_code = code

    def set_temperature(self, motor_id: int, celsius: float) -> None:
        with self._lock:
            self.motors[motor_id].temperature_c = celsius

    def mute(self, motor_id: int, muted: bool = True) -> None:
        with self._lock:
            self.motors[motor_id].muted = muted

    def send_error_frame(self) -> None:
        self.bus.send(can.Message(is_error_frame=True))

    def state(self, motor_id: int) -> _MotorState:
        with self._lock:
            m = self.motors[motor_id]
            return _MotorState(**m.__dict__)

    def _serve(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.01)
            if msg is None or msg.is_error_frame:
                continue
            v3 = self.params.firmware == "v3"
            if v3 != bool(msg.is_extended_id):
                continue
            mid = (msg.arbitration_id & 0xFF) if v3 else msg.arbitration_id
            if v3 and msg.arbitration_id >> 8 != V3_COMMAND_BASE >> 8:
                continue
            with self._lock:
                m = self.motors.get(mid)
                if m is None:
                    continue
                reply = self._handle(mid, m, bytes(msg.data))
            if reply is not None:
                arb, data = reply
                self.bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=v3))

    def _handle(self, mid: int, m: _MotorState, data: bytes) -> tuple[int, bytes] | None:
        now = time.monotonic()
        p = self.params
        if data == ENTER_MOTOR_MODE:
            m.motor_mode, m.last_t = True, now
        elif data == EXIT_MOTOR_MODE:
            m.motor_mode, m.torque_nm = False, 0.0
        elif data == SET_ZERO:
            m.angle_rad, m.silent_until = 0.0, now + self.zero_silence_s
            return None
        else:
            if not m.motor_mode:
                return None
            try:
                cmd = unpack_command_v3(data, p) if p.firmware == "v3" else unpack_command(data, p)
            except ProtocolError:
                return None
            dt = min(max(now - m.last_t, 0.0), 0.05)
            m.last_t = now
            for _ in range(max(1, round(dt / 0.001))):
                h = dt / max(1, round(dt / 0.001))
                tau = (
                    cmd.kp * (cmd.position_rad - m.angle_rad)
                    + cmd.kd * (cmd.velocity_rad_s - m.velocity_rad_s)
                    + cmd.torque_nm
                )
                tau = min(max(tau, -p.t_max_nm), p.t_max_nm)
                m.velocity_rad_s += h * (tau - self.damping * m.velocity_rad_s) / self.inertia
                m.angle_rad += h * m.velocity_rad_s
                m.torque_nm = tau
            m.commands += 1
        if m.muted or now < m.silent_until:
            return None
        if p.firmware == "v3":
            return pack_servo_reply_v3(
                mid, m.angle_rad, m.velocity_rad_s, m.torque_nm, m.temperature_c, m.error_code, p
            )
        return 0, pack_reply(mid, m.angle_rad, m.velocity_rad_s, m.torque_nm, m.temperature_c, m.error_code, p)
