import numpy as np
import pytest

from exotwin.errors import ConfigError
from exotwin.types import FEATURE_NAMES, ImuReading, MotorReading, Observation, TorqueCommand, features_from_arrays


def _obs(rng: np.random.Generator) -> Observation:
    f = rng.normal(size=20)
    return Observation.from_features(1.25, f, velocity_rad_s=(0.1, -0.2), torque_nm=(1.0, -1.0))


def test_feature_order_is_documented_and_complete():
    assert len(FEATURE_NAMES) == 20
    assert FEATURE_NAMES[0] == "thigh_left_accel_x_m_s2"
    assert FEATURE_NAMES[3] == "thigh_left_gyro_x_rad_s"
    assert FEATURE_NAMES[6] == "thigh_right_accel_x_m_s2"
    assert FEATURE_NAMES[12] == "torso_accel_x_m_s2"
    assert FEATURE_NAMES[18:] == ("hip_left_angle_rad", "hip_right_angle_rad")
    assert len(set(FEATURE_NAMES)) == 20


def test_features_round_trip(rng):
    f = rng.normal(size=20)
    obs = Observation.from_features(0.5, f)
    np.testing.assert_array_equal(obs.features(), f)
    assert obs.thigh_right.accel_imu_m_s2 == tuple(f[6:9])
    assert obs.torso.gyro_imu_rad_s == tuple(f[15:18])
    assert obs.hip_right.angle_rad == f[19]


def test_array_features_match_observation_features(rng):
    acc = rng.normal(size=(5, 3, 3))
    gyr = rng.normal(size=(5, 3, 3))
    q = rng.normal(size=(5, 2))
    feats = features_from_arrays(acc, gyr, q)
    for i in range(5):
        obs = Observation(
            0.0,
            *[ImuReading(tuple(acc[i, k]), tuple(gyr[i, k])) for k in range(3)],
            MotorReading(q[i, 0], 0.0, 0.0),
            MotorReading(q[i, 1], 0.0, 0.0),
        )
        np.testing.assert_array_equal(obs.features(), feats[i])


def test_observation_is_frozen_and_validated(rng):
    obs = _obs(rng)
    with pytest.raises(AttributeError):
        obs.time_s = 3.0  # type: ignore[misc]
    with pytest.raises(ConfigError, match="3 numbers"):
        ImuReading((1.0, 2.0), (0.0, 0.0, 0.0))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="ImuReading"):
        Observation(0.0, obs.thigh_left, obs.thigh_right, "torso", obs.hip_left, obs.hip_right)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="shape"):
        Observation.from_features(0.0, np.zeros(19))


def test_torque_command_rejects_non_finite():
    assert TorqueCommand.zero() == TorqueCommand(0.0, 0.0)
    np.testing.assert_array_equal(TorqueCommand(1.5, -2.0).as_array(), [1.5, -2.0])
    with pytest.raises(ConfigError, match="finite"):
        TorqueCommand(float("nan"), 0.0)
    with pytest.raises(ConfigError, match="number"):
        TorqueCommand("a lot", 0.0)  # type: ignore[arg-type]
