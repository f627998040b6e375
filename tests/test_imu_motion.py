"""The accelerometers from the integrated motion: maths, and convergence with the physics step."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from exotwin.gait import SpeedSchedule
from exotwin.sim import TwinConfig, make_twin
from exotwin.sim.imu_motion import quat_to_matrix, specific_force
from exotwin.sim.sensors import SensorConfig


def test_quaternion_matrices_are_mujocos():
    rng = np.random.default_rng(7)
    quats = rng.normal(size=(20, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    ours = quat_to_matrix(quats)
    for q, r in zip(quats, ours, strict=True):
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, q)
        np.testing.assert_allclose(r, ref.reshape(3, 3), atol=1e-12)


def test_constant_acceleration_reads_a_minus_g_in_the_site_frame():
    """A site accelerating at a = (2, 0, 1) m/s^2, turned 90 deg about z: its x axis points along
    the world's y, so the reading is R'(a - g) = (0, -2, 1 + 9.81)."""
    dt, steps = 0.001, 5
    a, g = np.array([2.0, 0.0, 1.0]), np.array([0.0, 0.0, -9.81])
    t = np.arange(steps) * dt
    v = (a[None] * t[:, None])[:, None, :]  # (C, 1, 3)
    quat = np.tile([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)], (steps, 1, 1))
    force = specific_force(v[1:], quat[1:], v[0, :], dt, g)
    np.testing.assert_allclose(force[:, 0], np.tile([0.0, -2.0, 10.81], (steps - 1, 1)), atol=1e-9)
    # at the start of a run: no acceleration on the first step, gravity alone
    first = specific_force(v[:2], quat[:2], None, dt, g)
    np.testing.assert_allclose(first[0, 0], [0.0, 0.0, 9.81], atol=1e-12)


def test_accelerometers_converge_with_the_physics_step():
    """The sagittal twin's accelerometers at 1 kHz and 2 kHz against 4 kHz: within 3 % and 1.5 %
    of each channel's signal (std), the error shrinking with the step (MuJoCo's accelerometer
    sensor under implicitfast was 16 % off at 1 kHz)."""
    walk = TwinConfig(
        person="sagittal", duration_s=2.5, schedule=SpeedSchedule.constant(1.0), sensors=SensorConfig(enabled=False)
    )
    runs = {}
    for hz in (1000.0, 2000.0, 4000.0):
        twin = make_twin(replace(walk, physics_hz=hz))
        twin.reset()
        runs[hz] = twin.run_zero_torque(180).accel_imu_m_s2[80:].reshape(100, 9)
    ref = runs[4000.0]
    err = {hz: np.sqrt(np.mean((runs[hz] - ref) ** 2, axis=0)) / ref.std(axis=0) for hz in (1000.0, 2000.0)}
    assert err[1000.0].max() < 0.03 and err[2000.0].max() < 0.015, err
    assert np.all(err[2000.0] < err[1000.0])
