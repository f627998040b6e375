"""Replay, TCP (against bridge-sim) and CAN (against the virtual AK80-9) backends end to end:
the Backend contract, the closed loop, and fault injection through the real transport, each
fault ending at zero torque on the tick it reaches the controller, logged with a reason."""

from __future__ import annotations

import gc
import itertools
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from exotwin.backends.ak80 import params_for
from exotwin.backends.bridge_sim import BridgeSim
from exotwin.backends.can import CanBackend, CanConfig
from exotwin.backends.imu import StaticImuSource
from exotwin.backends.replay import ReplayBackend
from exotwin.backends.sim import SimBackend
from exotwin.backends.tcp import TcpBackend, parse_address
from exotwin.backends.virtual_ak80 import VirtualAK80
from exotwin.control import AssistController, CallablePolicy, SafetyConfig, run_loop
from exotwin.errors import BackendError, ConfigError, RecordingError
from exotwin.sim import SensorConfig, TwinConfig
from exotwin.testing import check_backend
from exotwin.types import TorqueCommand

_channels = itertools.count()
QUICK = SafetyConfig(soft_start_s=0.05, stop_velocity_rad_s=None)


def channel() -> str:
    return f"exotwin-test-{os.getpid()}-{next(_channels)}"


def wait_for(condition, timeout_s: float = 5.0) -> bool:
    """Poll `condition` until it holds or `timeout_s` passes (threads on a loaded CI machine can
    lag by far more than their nominal period); returns its last value."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return bool(condition())
        time.sleep(0.005)
    return True


def hold_policy(target_rad: float = 0.1) -> CallablePolicy:
    """A spring about target (features 18, 19 are the motor angles): keeps a free motor still."""
    return CallablePolicy(lambda f: (3.0 * (target_rad - f[18]), 3.0 * (target_rad - f[19])), name="hold")


def twin_config(duration: float = 60.0) -> TwinConfig:
    return TwinConfig(person="sagittal", duration_s=duration, sensors=SensorConfig(enabled=False))


# -- replay ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def assisted_recording(tmp_path_factory):
    """A closed-loop twin run recorded by run_loop (commands, predictions and all)."""
    from exotwin.io import Recorder

    path = tmp_path_factory.mktemp("rec") / "assisted.mcap"
    policy = CallablePolicy(lambda f: (0.5 * f[3], -0.5 * f[9]), name="gyro")  # thigh gyro x, a smooth law
    with Recorder(path, {"test": True}) as rec:
        run_loop(SimBackend(twin_config(3.0)), AssistController(policy, QUICK), duration_s=3.0, recorder=rec)
    return path


def test_replay_backend_contract(assisted_recording) -> None:
    check_backend(ReplayBackend(assisted_recording))


def test_replay_reproduces_the_controller_exactly(assisted_recording) -> None:
    from exotwin.io import read_recording

    original = read_recording(assisted_recording)
    backend = ReplayBackend(assisted_recording)
    policy = CallablePolicy(lambda f: (0.5 * f[3], -0.5 * f[9]), name="gyro")
    run_loop(backend, AssistController(policy, QUICK), duration_s=2.99)
    replayed = backend.commands_array
    assert original.command_nm is not None
    np.testing.assert_allclose(replayed, original.command_nm[: len(replayed)], atol=1e-12)


def test_replay_errors(tmp_path, assisted_recording) -> None:
    backend = ReplayBackend(assisted_recording)
    with pytest.raises(BackendError, match="replay ended"):
        run_loop(backend, AssistController(), duration_s=10.0)
    assert backend.closed
    with pytest.raises(RecordingError):
        ReplayBackend(tmp_path / "missing.mcap")


# -- TCP ---------------------------------------------------------------------------------------
@pytest.fixture()
def bridge():
    with BridgeSim(twin_config()) as server:
        yield server


def test_tcp_backend_contract_against_bridge_sim(bridge) -> None:
    check_backend(TcpBackend(port=bridge.port))


def test_tcp_closed_loop_applies_torque_in_the_twin(bridge) -> None:
    applied: list[tuple[float, float]] = []
    ctl = AssistController(CallablePolicy(lambda f: (1.0, 1.0)), QUICK)
    report = run_loop(TcpBackend(port=bridge.port), ctl, duration_s=0.5,
                      on_tick=lambda i, o, c: applied.append(bridge.last_applied_nm))  # fmt: skip
    assert report.ticks == 50 and not report.faults
    assert max(a[0] for a in applied) == pytest.approx(1.0, abs=1e-6)  # float32 on the wire
    assert wait_for(lambda: bridge.last_applied_nm == (0.0, 0.0)), "zero after the session"
    assert gc.get_freeze_count() > 0, "bridge-sim froze the collector's generations (no ~60 ms pauses)"


def test_tcp_errors_are_clean() -> None:
    with pytest.raises(BackendError, match="bridge-sim --port 1"):
        TcpBackend(port=1).reset()
    with pytest.raises(ConfigError, match="HOST:PORT"):
        parse_address("localhost")


def test_tcp_reconnects_after_a_drop_with_the_fault_latched(bridge) -> None:
    backend = TcpBackend(port=bridge.port)
    ctl = AssistController(CallablePolicy(lambda f: (1.0, 1.0)), QUICK)
    seen_after: list[bool] = []

    def on_tick(i: int, o, c) -> None:
        if i == 20:
            bridge.inject.drop_client = True
        if i > 60:
            seen_after.append(o.motor_age_s < 0.05)

    run_loop(backend, ctl, duration_s=2.0, on_tick=on_tick)  # reconnection has 1.4 s (back-off 0.05-0.4 s)
    assert ctl.faults and "disconnected" in ctl.faults[0].reason
    assert bridge.sessions == 2 and any(seen_after), "the link came back with fresh data"


# -- CAN ---------------------------------------------------------------------------------------
def virtual(ch: str, **kw) -> CanConfig:
    """The CAN settings for a virtual channel."""
    return CanConfig(channel=ch, interface="virtual", **kw)


@pytest.mark.parametrize("firmware", ["legacy", "v2.0", "v3", "auto"])
def test_can_backend_contract_against_virtual_motor(firmware: str) -> None:
    ch = channel()
    motor_fw = "legacy" if firmware == "auto" else firmware
    with VirtualAK80(ch, params=params_for(motor_fw)):
        backend = CanBackend(virtual(ch, firmware=firmware), imu_source=StaticImuSource())
        check_backend(backend)
        if firmware == "auto":
            assert backend.detected_firmware == "legacy"


def test_can_torque_reaches_the_motor_with_mounting_signs() -> None:
    ch = channel()
    with VirtualAK80(ch) as motor:
        backend = CanBackend(virtual(ch), imu_source=StaticImuSource())
        backend.reset()
        for _ in range(20):
            backend.command(TorqueCommand(0.5, 0.5))
            time.sleep(0.005)

        def flexing() -> bool:
            backend.command(TorqueCommand(0.5, 0.5))
            obs = backend.read()
            return obs.hip_left.velocity_rad_s > 0 and obs.hip_right.velocity_rad_s > 0

        assert wait_for(flexing), "both hips flex under +0.5 N·m"
        left, right = motor.state(1), motor.state(2)
        assert left.torque_nm == pytest.approx(0.5, abs=0.01) and right.torque_nm == pytest.approx(-0.5, abs=0.01)
        backend.close()
        assert wait_for(lambda: not motor.state(1).motor_mode), "exit motor mode on close"
        assert motor.state(1).torque_nm == pytest.approx(0.0, abs=0.01)


def test_can_refuses_to_start_without_imus_or_motors() -> None:
    with pytest.raises(ConfigError, match="no IMU source"):
        CanBackend(virtual("x"))
    ch = channel()
    backend = CanBackend(virtual(ch, reply_timeout_s=0.05), imu_source=StaticImuSource())
    with pytest.raises(BackendError, match=r"no reply from motor id\(s\) \[1, 2\]"):
        backend.reset()
    backend.close()
    with pytest.raises(ConfigError, match="motor_ids"):
        CanBackend(virtual(ch, motor_ids=(1, 1)), imu_source=StaticImuSource())


# -- fault injection through the transports -----------------------------------------------------
def _fault_run(backend, inject, policy=None, ticks: int = 100, at: int = 25, safety=QUICK):
    """Run `ticks`, call inject() at tick `at`; return (faults, commands, faulted flags)."""
    ctl = AssistController(policy or hold_policy(), safety)
    cmds: list[TorqueCommand] = []
    flags: list[bool] = []

    def on_tick(i: int, o, c) -> None:
        cmds.append(c)
        flags.append(ctl.status.faulted)
        if i == at:
            inject(ctl)

    run_loop(backend, ctl, duration_s=ticks / 100, on_tick=on_tick)
    return ctl.faults, cmds, flags


def _assert_zero_from_fault(faults, cmds, flags, code: str, reason: str) -> None:
    assert faults, "no fault was raised"
    assert faults[0].code.value == code and reason in faults[0].reason, faults[0]
    first = flags.index(True)
    assert any(abs(c.left_nm) > 0 for c in cmds[:first]), "torque was flowing before the fault"
    assert all(c == TorqueCommand.zero() for c in cmds[first:]), "zero torque from the faulted tick on"


CAN_FAULTS = [
    ("mute", lambda m: m.mute(1), "stale_motor", "motor reply"),
    ("error_frame", lambda m: m.send_error_frame(), "device", "CAN error frame"),
    ("error_code", lambda m: m.set_error(2, 2), "motor_error", "code 2"),
    ("hot", lambda m: m.set_temperature(1, 90.0), "over_temperature", "90.0 C"),
]


@pytest.mark.parametrize(("name", "inject", "code", "reason"), CAN_FAULTS, ids=[f[0] for f in CAN_FAULTS])
def test_can_fault_injection(name, inject, code, reason) -> None:
    ch = channel()
    with VirtualAK80(ch) as motor:
        backend = CanBackend(virtual(ch), imu_source=StaticImuSource())
        result = _fault_run(backend, lambda ctl: inject(motor))
    _assert_zero_from_fault(*result, code, reason)


TCP_FAULTS = [
    ("stale_imu", lambda b: setattr(b.inject, "freeze_imu", True), "stale_imu", "IMU sample"),
    ("disconnect", lambda b: setattr(b.inject, "drop_client", True), "device", "TCP disconnected"),
    ("bad_crc", lambda b: setattr(b.inject, "corrupt_next_crc", True), "device", "CRC"),
    ("estop", lambda b: setattr(b.inject, "estop", True), "device", "emergency stop"),
]


@pytest.mark.parametrize(("name", "inject", "code", "reason"), TCP_FAULTS, ids=[f[0] for f in TCP_FAULTS])
def test_tcp_fault_injection(bridge, name, inject, code, reason) -> None:
    result = _fault_run(
        TcpBackend(port=bridge.port), lambda ctl: inject(bridge), policy=CallablePolicy(lambda f: (1.0, 1.0))
    )
    _assert_zero_from_fault(*result, code, reason)


def test_user_stop_through_the_loop(bridge) -> None:
    result = _fault_run(TcpBackend(port=bridge.port), lambda ctl: ctl.emergency_stop("user pressed stop"),
                        policy=CallablePolicy(lambda f: (1.0, 1.0)))  # fmt: skip
    _assert_zero_from_fault(*result, "user_stop", "user pressed stop")


# -- crash safety of a recorded run ---------------------------------------------------------------
def test_run_killed_with_sigkill_is_readable_up_to_its_last_second(tmp_path) -> None:
    from exotwin.io import read_recording

    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "exotwin", "run", "--backend", "tcp:127.0.0.1:1", "--model", "zero", "--duration", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    proc.communicate(timeout=60)
    assert proc.returncode == 2  # refused connection: a clean one-line error
    with BridgeSim(twin_config()) as server:
        proc = subprocess.Popen(
            [sys.executable, "-m", "exotwin", "run", "--backend", f"tcp:127.0.0.1:{server.port}", "--model", "zero",
             "--duration", "60", "--record", str(out), "--quiet"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 60
            while server.ticks < 300 and time.monotonic() < deadline:  # 3 s of loop
                time.sleep(0.05)
            ticks_at_kill = server.ticks
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
    assert not out.exists()  # only a complete run writes the target; a killed one leaves its partial file
    rec = read_recording(out.with_name("killed.partial.mcap"))
    assert rec.truncated
    assert len(rec) >= ticks_at_kill - 100 - 20, "lost more than the last second"  # 100 Hz, flushed every 1 s
    assert rec.command_nm is not None and np.all(rec.command_nm[np.isfinite(rec.command_nm)] == 0.0)
