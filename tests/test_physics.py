"""Physics of the twin: gravity, determinism, the cuff's interaction torque, timing."""

import numpy as np
import pytest

from exotwin.errors import ConfigError
from exotwin.gait import SpeedSchedule, sample_subject
from exotwin.jobs.simulate import simulate
from exotwin.sim import SensorConfig, Twin, TwinConfig
from exotwin.sim.actuators import TorqueLimit

from .conftest import walk_config


def _stand(noise: bool = False, duration: float = 3.0) -> TwinConfig:
    return TwinConfig(person="sagittal", task="stand", duration_s=duration, sensors=SensorConfig(enabled=noise))


def test_imus_read_gravity_while_standing():
    trace = simulate(_stand(), progress=False)
    norms = np.linalg.norm(trace.accel_imu_m_s2, axis=2)  # (T, 3)
    np.testing.assert_allclose(norms[50:], 9.81, atol=0.05)
    assert np.all(trace.accel_imu_m_s2[50:, :, 2] > 9.5), "each IMU's z axis is up when standing"


def test_same_seed_same_run_bit_for_bit():
    cfg = walk_config(duration=3.0, noise=True, seed=7)
    a, b = simulate(cfg, progress=False), simulate(cfg, progress=False)
    for field in vars(a):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    c = simulate(walk_config(duration=3.0, noise=True, seed=8), progress=False)
    assert not np.array_equal(a.accel_imu_m_s2, c.accel_imu_m_s2)


def test_tick_by_tick_equals_block_rollout():
    cfg = walk_config(duration=3.0, noise=True)
    stepped = Twin(cfg)
    stepped.reset()
    samples = [stepped.step(0.0, 0.0) for _ in range(250)]
    block = Twin(cfg)
    block.reset()
    trace = block.run_zero_torque(250)
    for field in ("accel_imu_m_s2", "motor_angle_rad", "human_torque_nm", "interaction_torque_nm", "time_s"):
        np.testing.assert_array_equal(
            np.array([getattr(s, field) for s in samples]), getattr(trace, field), err_msg=field
        )


def test_interaction_torque_zero_when_relaxed_and_signed_when_loaded():
    twin = Twin(_stand(duration=4.0))
    first = twin.reset()
    np.testing.assert_array_equal(first.interaction_torque_nm, 0.0)  # exo and thigh start aligned, at rest
    relaxed = [twin.step(0.0, 0.0) for _ in range(100)]
    # carrying only the bar's weight (0.879 sin(0.05) N·m) and its back-drive friction
    assert np.max(np.abs([s.interaction_torque_nm for s in relaxed[50:]])) < 0.6
    loaded = [twin.step(5.0, -3.0) for _ in range(100)]
    tail = np.array([s.interaction_torque_nm for s in loaded[50:]])
    # the motor pushes the cuff: the torque on the person follows the command's sign
    assert np.all(tail[:, 0] > 3.5) and np.all(tail[:, 0] < 5.6)
    assert np.all(tail[:, 1] < -1.5) and np.all(tail[:, 1] > -3.6)
    measured = np.array([s.motor_torque_nm for s in loaded[50:]])
    np.testing.assert_allclose(measured, np.tile([5.0, -3.0], (50, 1)), atol=0.01)


def test_motor_torque_is_limited_to_the_actuator_rating():
    twin = Twin(_stand(duration=2.0))
    twin.reset()
    s = twin.step(40.0, -40.0)  # from rest: the full rating
    np.testing.assert_allclose(s.motor_torque_nm, [18.0, -18.0], atol=0.01)
    assert twin.torque_limit == TorqueLimit(), "the exo model's ctrlrange is the AK80-9's peak torque"
    # the AK80-9 torque-speed line: no motoring torque beyond 60 rad/s, braking unlimited
    limited = twin.torque_limit.apply(np.array([40.0, 40.0, -10.0, 10.0]), np.array([30.0, -30.0, 59.0, 70.0]))
    np.testing.assert_allclose(limited, [9.0, 18.0, -10.0, 0.0])
    with pytest.raises(ConfigError, match="finite"):
        twin.step(float("nan"), 0.0)


def test_assistance_reduces_the_persons_hip_effort():
    """A flexion push when the hip flexes (swing) lowers the person's hip torque there."""
    cfg = walk_config(duration=6.0)
    base = simulate(cfg, progress=False)
    twin = Twin(cfg)
    twin.reset()
    assisted = []
    for _ in range(600):
        prev = assisted[-1] if assisted else None
        vel = prev.human_velocity_rad_s[:2] if prev is not None else np.zeros(2)
        torque = np.clip(3.0 * vel, -6.0, 6.0)  # push along the motion
        assisted.append(twin.step(*torque))
    effort = np.mean(
        np.abs(
            np.array([s.human_torque_nm[:2] for s in assisted[200:]])
            * np.array([s.human_velocity_rad_s[:2] for s in assisted[200:]])
        )
    )
    base_effort = np.mean(np.abs(base.human_torque_nm[201:601, :2] * base.human_velocity_rad_s[201:601, :2]))
    assert effort < 0.95 * base_effort


def test_rates_must_divide():
    with pytest.raises(ConfigError, match="divide"):
        TwinConfig(person="sagittal", control_hz=300.0)
    assert TwinConfig(person="sagittal", control_hz=200.0).substeps == 5


def test_run_longer_than_planned_is_refused():
    twin = Twin(TwinConfig(person="sagittal", duration_s=0.5, schedule=SpeedSchedule.constant(1.0)))
    twin.reset()
    with pytest.raises(ConfigError, match="duration"):
        twin.run_zero_torque(300)


@pytest.mark.parametrize(("subject", "until_s"), [(4, 10.0), (5, 4.0), (11, 10.5), (12, 25.0)])
def test_stance_knee_does_not_buckle_near_full_extension(subject, until_s):
    # these subjects' knee plans touch the floor at 0 rad in mid-stance; with a sharp corner a
    # feed-forward knot next to it made the stance leg buckle (13-17 rad/s, 17-22 N·m at the cuff)
    cfg = TwinConfig(
        person="sagittal", subject=sample_subject(subject), duration_s=until_s, schedule=SpeedSchedule.constant(1.4)
    )
    twin = Twin(cfg)
    twin.reset()
    trace = twin.run_zero_torque(round(until_s * cfg.control_hz) - 1)
    assert np.abs(trace.human_velocity_rad_s).max() < 8.0
    assert np.abs(trace.interaction_torque_nm).max() < 5.0
