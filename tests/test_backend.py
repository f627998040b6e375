"""The Backend contract: SimBackend passes check_backend; broken backends are caught with
messages that name the cause."""

import dataclasses

import numpy as np
import pytest

from exotwin.backends import Backend
from exotwin.backends.sim import SimBackend
from exotwin.errors import BackendClosedError, BackendError, ContractError
from exotwin.sim import TwinConfig
from exotwin.testing import check_backend
from exotwin.types import ImuReading, MotorReading, Observation, TorqueCommand


def test_sim_backend_passes_the_contract():
    check_backend(SimBackend(TwinConfig(person="sagittal", duration_s=2.0)))


def test_sim_backend_applies_commands_and_ends_at_zero():
    with SimBackend(TwinConfig(person="sagittal", task="stand", duration_s=2.0)) as backend:
        obs = backend.reset(seed=1)
        assert obs.time_s == 0.0
        for _ in range(30):
            backend.command(TorqueCommand(4.0, 4.0))
        obs = backend.read()
        assert obs.time_s == pytest.approx(0.3)
        assert obs.hip_left.torque_nm == pytest.approx(4.0, abs=0.01)
        assert backend.ground_truth.interaction_torque_nm[0] > 2.0
    assert backend.closed and backend.last_command == TorqueCommand.zero()
    with pytest.raises(BackendClosedError):
        backend.command(TorqueCommand.zero())


def test_sim_backend_zero_torque_on_exception_exit():
    backend = SimBackend(TwinConfig(person="sagittal", task="stand", duration_s=1.0))
    with pytest.raises(RuntimeError), backend:
        backend.reset()
        backend.command(TorqueCommand(3.0, 3.0))
        raise RuntimeError("controller crashed")
    assert backend.last_command == TorqueCommand.zero()


def test_sim_backend_refuses_without_exo_and_past_its_duration():
    with pytest.raises(BackendError, match="exoskeleton"):
        SimBackend(TwinConfig(person="sagittal", exo=False))
    backend = SimBackend(TwinConfig(person="sagittal", duration_s=0.05))
    backend.reset()
    for _ in range(5):
        backend.command(TorqueCommand.zero())
    with pytest.raises(BackendError, match="longer duration_s"):
        backend.command(TorqueCommand.zero())
    backend.close()


class FakeBackend(Backend):
    """A scripted backend whose observations a test can spoil."""

    def __init__(self, spoil=lambda obs, k: obs, zero_on_close=True) -> None:
        """zero_on_close=False mimics a subclass that overrides close() without super()."""
        super().__init__()
        self.k = 0
        self.spoil = spoil
        self.zero_on_close = zero_on_close
        self.sent = []

    @property
    def control_period_s(self) -> float:
        return 0.01

    def _obs(self) -> Observation:
        imu = ImuReading((0.0, 0.0, 9.81), (0.0, 0.01 * self.k, 0.0))
        motor = MotorReading(0.1, 0.2, 0.0)
        return self.spoil(Observation(0.01 * self.k, imu, imu, imu, motor, motor), self.k)

    def _reset(self, seed):
        self.k = 0
        return self._obs()

    def _read(self):
        return self._obs()

    def _send(self, command):
        self.sent.append(command)
        self.k += 1

    def close(self):
        if self.zero_on_close:
            super().close()
        else:
            self._closed = True
            self._release()

    def _release(self):
        pass


def _with_motor(obs, **changes):
    return dataclasses.replace(obs, hip_left=dataclasses.replace(obs.hip_left, **changes))


def _with_imu(obs, accel=None, gyro=None):
    imu = obs.torso
    return dataclasses.replace(
        obs,
        torso=ImuReading(
            accel if accel is not None else imu.accel_imu_m_s2, gyro if gyro is not None else imu.gyro_imu_rad_s
        ),
    )


@pytest.mark.parametrize(
    "spoil,match",
    [
        (lambda o, k: _with_motor(o, angle_rad=45.0), "degrees not converted"),
        (lambda o, k: _with_motor(o, velocity_rad_s=300.0), "rpm or deg/s"),
        (lambda o, k: _with_motor(o, torque_nm=float("nan")), "motor answering"),
        (lambda o, k: _with_imu(o, gyro=(0.0, 90.0, 0.0)), "deg/s not converted"),
        (lambda o, k: dataclasses.replace(o, time_s=-0.01 * k), "time went backwards"),
        (lambda o, k: dataclasses.replace(o, time_s=0.0), "did not advance"),
    ],
)
def test_check_backend_names_the_likely_cause(spoil, match):
    with pytest.raises(ContractError, match=match):
        check_backend(FakeBackend(spoil))


def test_check_backend_catches_g_units():
    def in_g(obs, k):
        imu = ImuReading((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        return dataclasses.replace(obs, thigh_left=imu, thigh_right=imu, torso=imu)

    with pytest.raises(ContractError, match="report g"):
        check_backend(FakeBackend(in_g))


def test_check_backend_requires_zero_torque_on_close():
    with pytest.raises(ContractError, match="not zero torque"):
        check_backend(FakeBackend(zero_on_close=False))
    good = FakeBackend()
    check_backend(good)
    assert good.sent[-1] == TorqueCommand.zero()
    assert np.all([isinstance(c, TorqueCommand) for c in good.sent])
