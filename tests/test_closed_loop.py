"""Closed-loop conditions in the twin: effort metrics as physics, and the online protocol."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from exotwin.control import CallablePolicy, SafetyConfig
from exotwin.errors import ConfigError
from exotwin.estimate import estimate_labels
from exotwin.gait import SpeedSchedule
from exotwin.jobs.conditions import ConditionRun, effort_metrics, online_accuracy, relative_change, run_condition
from exotwin.sim import SensorConfig, TwinConfig


def _synthetic(n_strides: int = 10, period_s: float = 1.0, rate: float = 100.0, a: float = 50.0, b: float = 2.0):
    t = np.arange(int((n_strides + 5) * period_s * rate)) / rate
    w = 2 * np.pi / period_s
    phase = (t / period_s) % 1.0
    tau = a * np.sin(w * t)
    om = b * np.sin(w * t)
    return SimpleNamespace(
        time_s=t,
        phase=np.stack([phase, (phase + 0.5) % 1], axis=1),
        human_torque_nm=np.stack([tau, tau, 0 * t, 0 * t], axis=1),
        human_velocity_rad_s=np.stack([om, om, 0 * t, 0 * t], axis=1),
        interaction_torque_nm=np.stack([-0.1 * tau, -0.1 * tau], axis=1),
    )


def test_effort_metrics_match_closed_forms() -> None:
    a, b, period = 50.0, 2.0, 1.0
    m = effort_metrics(_synthetic(a=a, b=b, period_s=period), skip_s=2.0)
    # power a b sin^2 >= 0: positive work per stride per hip = a b T / 2; two hips
    assert m["hip_positive_work_j"] == pytest.approx(2 * a * b * period / 2, rel=1e-3)
    assert m["hip_torque_rms_nm"] == pytest.approx(a / np.sqrt(2), rel=1e-3)
    assert m["hip_torque_peak_nm"] == pytest.approx(a, rel=1e-3)
    assert m["exo_positive_work_j"] == 0.0  # the interaction here only ever absorbs
    assert m["strides"] >= 10


def test_effort_metrics_take_the_3d_persons_hips_by_name() -> None:
    """A 3D trace's human columns are MyoLeg's 23 servo joints: the hips are hip_flexion_l, _r,
    not the first two columns (the pelvis's translations)."""
    from exotwin.jobs.conditions import hip_columns
    from exotwin.sim.myoleg import SERVO_JOINTS

    a, b, period = 50.0, 2.0, 1.0
    flat = _synthetic(a=a, b=b, period_s=period)
    wide = {k: np.zeros((len(flat.time_s), len(SERVO_JOINTS))) for k in ("human_torque_nm", "human_velocity_rad_s")}
    for name, col in (("hip_flexion_l", 0), ("hip_flexion_r", 1)):
        wide["human_torque_nm"][:, SERVO_JOINTS.index(name)] = flat.human_torque_nm[:, col]
        wide["human_velocity_rad_s"][:, SERVO_JOINTS.index(name)] = flat.human_velocity_rad_s[:, col]
    wide["human_torque_nm"][:, :2] = 1e3  # the pelvis servos: must not be read as hips
    trace3d = SimpleNamespace(**{**vars(flat), **wide})
    assert effort_metrics(trace3d, skip_s=2.0) == effort_metrics(flat, skip_s=2.0)
    assert hip_columns(4) == [0, 1]
    with pytest.raises(ConfigError, match="neither person"):
        hip_columns(7)


def test_effort_metrics_need_strides_and_relative_change() -> None:
    with pytest.raises(ConfigError, match="fewer than 2 strides"):
        effort_metrics(_synthetic(n_strides=1, period_s=1.0), skip_s=5.5)
    assert relative_change(90.0, 100.0) == pytest.approx(-10.0)
    assert np.isnan(relative_change(1.0, 0.0))


@pytest.fixture(scope="module")
def runs():
    cfg = TwinConfig(
        person="sagittal", duration_s=8.0, schedule=SpeedSchedule.constant(1.0), sensors=SensorConfig(enabled=False)
    )
    law = CallablePolicy(lambda f: (0.0, 0.0), name="none")
    return {
        "noexo": run_condition(cfg, "noexo", skip_s=3.0),
        "zero": run_condition(cfg, "zero", skip_s=3.0),
        "assist-none": run_condition(cfg, "assist", law, SafetyConfig(soft_start_s=0.1), skip_s=3.0),
    }


def test_assist_with_a_zero_policy_equals_zero_torque(runs) -> None:
    """Two independent paths (block rollout vs the controller loop tick by tick) agree."""
    a, z = runs["assist-none"].metrics, runs["zero"].metrics
    for k in ("hip_torque_rms_nm", "hip_positive_work_j", "hip_torque_peak_nm"):
        assert a[k] == pytest.approx(z[k], rel=1e-9), k
    assert runs["noexo"].metrics["exo_positive_work_j"] == 0.0


def test_run_condition_rejects_unknown_conditions() -> None:
    with pytest.raises(ConfigError, match="condition must be one of"):
        run_condition(TwinConfig(person="sagittal", duration_s=1.0), "maybe")
    with pytest.raises(ConfigError, match="needs a policy"):
        run_condition(TwinConfig(person="sagittal", duration_s=1.0), "assist")


def test_online_accuracy_is_one_for_a_perfect_one_step_predictor(runs) -> None:
    base = runs["zero"]
    tr = base.trace
    res = estimate_labels(tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s, progress=False)
    labels = np.full((len(tr), 2), np.nan)
    labels[np.searchsorted(tr.time_s, res.time_s)] = res.torque_nm
    pred = np.full_like(labels, np.nan)
    pred[:-1] = labels[1:]  # the output at t predicts the label at t + 1
    perfect = ConditionRun("assist", tr, base.command_nm, pred)
    m = online_accuracy(perfect, skip_s=3.0)
    assert m["r2"] == pytest.approx(1.0) and m["n"] > 400
    late = ConditionRun("assist", tr, base.command_nm, labels)  # one tick late
    assert online_accuracy(late, skip_s=3.0)["r2"] < 0.999
