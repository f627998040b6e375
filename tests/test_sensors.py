"""The IMU sensor model (exotwin.sim.sensors): the MPU-9250's DLPF before the sample, its noise
bandwidth, its settings and their one-line errors, and the twin sampling through it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from exotwin.errors import ConfigError
from exotwin.gait.schedule import SpeedSchedule
from exotwin.sim import TwinConfig, TwinTrace, make_twin
from exotwin.sim.sensors import ACCEL_DLPF_HZ, GYRO_DLPF_HZ, ImuModel, SensorConfig, SensorModel

INSTANT = ImuModel(gyro_dlpf_hz=None, accel_dlpf_hz=None)


def _sines(freq_hz: float, physics_hz: float = 1000.0, seconds: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(round(seconds * physics_hz)) / physics_hz
    return t, np.repeat(np.sin(2 * np.pi * freq_hz * t)[:, None], 18, axis=1)


@pytest.mark.parametrize("freq_hz", [5.0, 41.0, 44.8, 200.0])
def test_the_dlpf_has_the_register_maps_bandwidth(freq_hz: float) -> None:
    """Gain of a sine after the filter, read every step after the start-up: 1 well below the
    bandwidth, 1/sqrt(2) at it (gyro 41 Hz, accelerometer 44.8 Hz), small far above it."""
    model = SensorModel(SensorConfig(), 100.0, 1000.0)
    t, x = _sines(freq_hz)
    y = model.sample_imu(x, np.arange(t.size))[t >= 0.5]
    gain = np.sqrt(2.0) * y.std(axis=0)
    gyro_expected = 1.0 / np.sqrt(1.0 + (freq_hz / 41.0) ** 4)  # second-order Butterworth
    accel_expected = 1.0 / np.sqrt(1.0 + (freq_hz / 44.8) ** 4)
    if freq_hz > 100.0:  # the discrete filter (a zero at the physics Nyquist) falls faster than the analogue one
        assert (gain[:9] <= accel_expected).all() and (gain[9:] <= gyro_expected).all() and (gain < 0.06).all()
        return
    np.testing.assert_allclose(gain[:9], accel_expected, rtol=0.02, atol=2e-3)
    np.testing.assert_allclose(gain[9:], gyro_expected, rtol=0.02, atol=2e-3)


def test_the_dlpf_delays_a_slow_signal_as_the_register_map_says() -> None:
    """Low-frequency group delay sqrt(2) / (2 pi f): 5.5 ms (gyro, stated 5.9 ms) and 5.0 ms
    (accelerometer, stated 4.88 ms)."""
    model = SensorModel(SensorConfig(), 100.0, 2000.0)
    t, x = _sines(2.0, physics_hz=2000.0)
    y = model.sample_imu(x, np.arange(t.size))
    keep = t >= 0.5
    for sl, stated_ms in ((slice(0, 9), 4.88), (slice(9, 18), 5.9)):
        shifts = np.arange(0.0, 0.01, 0.0001)
        err = [np.abs(np.interp(t[keep] - s, t, x[:, 0]) - y[keep, sl.start]).max() for s in shifts]
        delay_ms = shifts[int(np.argmin(err))] * 1e3
        assert abs(delay_ms - stated_ms) < 0.6, (delay_ms, stated_ms)


def test_the_filter_carries_its_state_between_calls() -> None:
    """Tick by tick or in one block: the same numbers, bit for bit; reset restarts it."""
    whole, parts = SensorModel(SensorConfig(), 100.0, 500.0), SensorModel(SensorConfig(), 100.0, 500.0)
    x = np.random.default_rng(3).normal(size=(501, 18))
    rows = np.arange(0, 501, 5)
    a = whole.sample_imu(x, rows)
    b = np.concatenate([parts.sample_imu(x[:1], np.array([0]))] + [
        parts.sample_imu(x[1 + 5 * k : 6 + 5 * k], np.array([4])) for k in range(100)
    ])  # fmt: skip
    np.testing.assert_array_equal(a, b)
    parts.reset(np.random.default_rng(0))
    np.testing.assert_allclose(parts.sample_imu(x[:1], np.array([0])), x[:1], rtol=1e-12)  # at rest at its first value


def test_without_the_dlpf_the_sample_is_the_instantaneous_value() -> None:
    x = np.random.default_rng(4).normal(size=(50, 18))
    rows = np.arange(4, 50, 5)
    np.testing.assert_array_equal(SensorModel(SensorConfig(imu=INSTANT), 100.0, 500.0).sample_imu(x, rows), x[rows])


def test_the_noise_is_drawn_over_the_filters_noise_bandwidth() -> None:
    density_g = np.deg2rad(0.01)  # rad/s/sqrt(Hz)
    filtered = SensorModel(SensorConfig(), 100.0, 1000.0).noise_rms
    np.testing.assert_allclose(filtered[9:], density_g * np.sqrt(1.1107 * 41.0), rtol=1e-4)
    np.testing.assert_allclose(filtered[:9], 300e-6 * 9.80665 * np.sqrt(1.1107 * 44.8), rtol=1e-4)
    instant = SensorModel(SensorConfig(imu=INSTANT), 100.0, 1000.0).noise_rms
    np.testing.assert_allclose(instant[9:], density_g * np.sqrt(50.0), rtol=1e-12)


def test_dlpf_settings_are_the_register_maps_and_bad_ones_are_one_line_errors() -> None:
    for hz in GYRO_DLPF_HZ:
        ImuModel(gyro_dlpf_hz=hz)
    for hz in ACCEL_DLPF_HZ:
        ImuModel(accel_dlpf_hz=hz)
    with pytest.raises(ConfigError, match="gyro_dlpf_hz must be None or one of the MPU-9250's 250, 184") as err:
        ImuModel(gyro_dlpf_hz=40.0)
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="accel_dlpf_hz"):
        ImuModel(accel_dlpf_hz=41.0)
    with pytest.raises(ConfigError, match="needs a physics rate above 500 Hz, got 500 Hz"):
        SensorModel(SensorConfig(imu=ImuModel(gyro_dlpf_hz=250.0)), 100.0, 500.0)
    with pytest.raises(ConfigError, match="physics rate"):
        make_twin(
            TwinConfig(
                person="sagittal",
                duration_s=1.0,
                physics_hz=200.0,
                sensors=SensorConfig(imu=ImuModel(gyro_dlpf_hz=184.0)),
            )
        )


def test_the_twin_samples_the_imus_through_the_dlpf() -> None:
    """The sagittal twin's thigh pitch rate with the DLPF is the instantaneous one delayed by
    about the filter's 5.5 ms (and smoothed); stepping and rolling out give the same samples."""
    walk = TwinConfig(
        person="sagittal", duration_s=3.0, schedule=SpeedSchedule.constant(1.0), sensors=SensorConfig(enabled=False)
    )
    runs = {}
    for name, imu in (("dlpf", ImuModel()), ("instant", INSTANT)):
        twin = make_twin(replace(walk, sensors=replace(walk.sensors, imu=imu)))
        twin.reset()
        runs[name] = twin.run_zero_torque(250).gyro_imu_rad_s[50:, 0, 1]
    t = np.arange(runs["dlpf"].size) * 0.01
    shifts = np.arange(0.0, 0.012, 0.0002)
    err = [np.sqrt(np.mean((np.interp(t[5:-5] - s, t, runs["instant"]) - runs["dlpf"][5:-5]) ** 2)) for s in shifts]
    assert 4.5e-3 < shifts[int(np.argmin(err))] < 6.5e-3
    assert min(err) < 0.2 * np.sqrt(np.mean((runs["instant"] - runs["dlpf"]) ** 2))
    twin = make_twin(replace(walk, sensors=SensorConfig()))
    twin.reset()
    rolled = twin.run_zero_torque(30)
    twin.reset()
    stepped = TwinTrace.from_samples([twin.step(0.0, 0.0) for _ in range(30)])
    np.testing.assert_array_equal(rolled.accel_imu_m_s2, stepped.accel_imu_m_s2)
    np.testing.assert_array_equal(rolled.gyro_imu_rad_s, stepped.gyro_imu_rad_s)
