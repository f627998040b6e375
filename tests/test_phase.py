"""Gait phase from the device's own sensors (exotwin.gait.phase) against known phase.

Most signals are the planner's hip curves with the AK80-9 reply quantisation and a little
seeded noise (no MuJoCo: fast); one short twin run checks the whole chain with the device's
friction and cuff. The bounds are looser than the goals of benchmarks/phase.py (offline 1.5 %,
online 3 %, events 20 ms) so that the tests stay short and stable.
"""

from __future__ import annotations

import numpy as np
import pytest

from exotwin.errors import ConfigError
from exotwin.gait import GaitPlanner, SpeedSchedule, Subject, Terrain, sample_subject
from exotwin.gait.phase import (
    EXTENSION_PHASE,
    OSCILLATOR_PHASE,
    PhaseConfig,
    calibrate_offsets,
    offline_phase,
    stride_events,
)
from exotwin.gait.phase_online import OnlinePhaseEstimator, online_phase
from exotwin.jobs.simulate import simulate
from exotwin.sim import TwinConfig

HIPS = [3, 6]  # hip_left, hip_right in PLAN_JOINTS


def _quantise(x: np.ndarray, span: float, levels: int) -> np.ndarray:
    return np.floor((np.clip(x, -span, span) + span) * levels / (2 * span)) * (2 * span) / levels - span


def planned(
    subject: Subject | None = None,
    schedule: str = "0:1.0",
    duration: float = 30.0,
    task: str = "walk",
    terrain: str = "level",
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(time, angle (N,2), velocity (N,2), true phase (N,2), speed) of a planned run at 100 Hz as
    the device reports it: AK80-9 quantisation plus white noise 0.1 deg / 0.02 rad/s."""
    planner = GaitPlanner(subject or Subject(), task, Terrain.parse(terrain), SpeedSchedule.parse(schedule),
                          duration, seed)  # fmt: skip
    t = np.round(np.arange(0.0, duration, 0.01), 10)
    plan = planner.evaluate(t)
    rng = np.random.default_rng(seed)
    q = _quantise(plan.q[:, HIPS] + rng.normal(0.0, np.deg2rad(0.1), (t.size, 2)), 12.5, 2**16 - 1)
    v = _quantise(plan.qd[:, HIPS] + rng.normal(0.0, 0.02, (t.size, 2)), 50.0, 2**12 - 1)
    return t, q, v, plan.phase, plan.speed_m_s


def circular_rms_pct(est: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """RMS of the circular error (% of the cycle) where `mask` and the estimate is finite, and
    the share of `mask` with an estimate."""
    e = ((est - truth + 0.5) % 1.0 - 0.5)[mask]
    finite = np.isfinite(e)
    return float(100 * np.sqrt(np.mean(e[finite] ** 2))), float(finite.mean())


def after_three_strides(truth: np.ndarray, walking: np.ndarray) -> np.ndarray:
    """(N, 2) mask: walking, without the first three true strides after each start."""
    onsets = np.flatnonzero(np.diff(np.concatenate([[0], walking.astype(int)])) == 1)
    out = np.repeat(walking[:, None], 2, axis=1)
    for leg in range(2):
        hs = np.flatnonzero(np.diff(truth[:, leg]) < -0.5) + 1
        for o in onsets:
            later = hs[hs > o]
            out[o : later[2] if later.size > 2 else len(out), leg] = False
    return out


def true_heel_strikes(t: np.ndarray, phase: np.ndarray) -> np.ndarray:
    i = np.flatnonzero(np.diff(phase) < -0.5)
    p0, p1 = phase[i], phase[i + 1] + 1.0
    return t[i] + (1.0 - p0) / (p1 - p0) * (t[i + 1] - t[i])


def test_the_constants_come_from_the_normative_curve() -> None:
    planner = GaitPlanner(
        Subject(stride_cv=0.0, amplitude_cv=0.0), schedule=SpeedSchedule.constant(1.0), duration_s=30.0
    )
    t = np.round(np.arange(0.0, 30.0, 0.01), 10)
    q, phase, _ = planner.positions(t)
    for leg, col in enumerate(HIPS):
        ext, osc = calibrate_offsets(t, q[:, col], phase[:, leg])
        assert ext == pytest.approx(EXTENSION_PHASE, abs=2e-4)
        assert osc == pytest.approx(OSCILLATOR_PHASE, abs=2e-4)
    assert 0.45 < EXTENSION_PHASE < 0.6, "peak extension near toe-off, after mid-cycle (heel strike = 0)"


@pytest.mark.parametrize(("speed", "index"), [(0.8, 1), (1.3, 2)])
def test_offline_and_online_track_planned_walking(speed: float, index: int) -> None:
    t, q, v, truth, speed_m_s = planned(sample_subject(index, 4), f"0:{speed}", seed=index)
    walking = speed_m_s >= 0.3
    off_rms, off_cov = circular_rms_pct(offline_phase(t, q, v), truth, np.repeat(walking[:, None], 2, axis=1))
    on_rms, on_cov = circular_rms_pct(online_phase(t, q, v), truth, after_three_strides(truth, walking))
    assert off_rms < 3.0 and off_cov > 0.85, (off_rms, off_cov)
    assert on_rms < 6.0 and on_cov > 0.95, (on_rms, on_cov)
    events = stride_events(t, q, v)
    for leg in range(2):
        ev = events[leg]
        assert ev.start_s.size >= 20
        assert np.all(ev.start_s < ev.heel_strike_s) and np.all(ev.heel_strike_s < ev.end_s)
        np.testing.assert_array_equal(ev.end_s[:-1], ev.start_s[1:])  # one continuous bout
        hs = true_heel_strikes(t, truth[:, leg])
        err_ms = 1e3 * np.min(np.abs(ev.heel_strike_s[:, None] - hs[None, :]), axis=1)
        assert np.median(err_ms) < 25.0, np.median(err_ms)


def test_stop_and_restart_say_no_gait_while_standing() -> None:
    t, q, v, truth, speed = planned(schedule="0:1.1,10:0,16:1.0", duration=26.0, seed=3)
    standing = speed <= 0.05
    on_est = OnlinePhaseEstimator()
    estimates = [on_est.update(float(t[i]), q[i], v[i]) for i in range(len(t))]
    on = np.stack([e.phase for e in estimates])
    walking_flag = np.array([e.walking for e in estimates])
    off = offline_phase(t, q, v)
    settled = standing & (t >= t[np.flatnonzero(standing)[0]] + 0.5)  # half a second into the stop
    assert settled.sum() > 200
    assert np.isnan(on[settled]).all() and not walking_flag[settled].any()
    assert np.isnan(off[standing]).all(), "offline: no stride reaches into the stop"
    restart = np.flatnonzero((speed >= 0.3) & (t > 16.0))[0]
    back = np.flatnonzero(walking_flag[restart:])
    assert back.size and t[restart + back[0]] - t[restart] < 3.0, "the phase comes back within a few strides"
    on_rms, _ = circular_rms_pct(on, truth, after_three_strides(truth, speed >= 0.3))
    assert on_rms < 6.0


@pytest.mark.parametrize("task", ["stand", "sit-to-stand"])
def test_no_gait_without_walking(task: str) -> None:
    t, q, v, _, _ = planned(schedule="0:0", duration=20.0, task=task)
    assert np.isnan(offline_phase(t, q, v)).all()
    assert np.isnan(online_phase(t, q, v)).all()


def test_per_tick_and_vectorised_agree_exactly_and_phases_are_in_range() -> None:
    t, q, v, _, _ = planned(schedule="0:0.9,8:1.4", duration=16.0, seed=5)
    est = OnlinePhaseEstimator()
    ticks = [est.update(float(t[i]), q[i], v[i]) for i in range(len(t))]
    per_tick = np.stack([e.phase for e in ticks])
    np.testing.assert_array_equal(per_tick, online_phase(t, q, v))
    for e in ticks:
        assert e.walking == bool(np.isfinite(e.phase).any())
        assert np.isnan(e.stride_frequency_hz).tolist() == np.isnan(e.phase).tolist()
    for ph in (per_tick, offline_phase(t, q, v)):
        finite = ph[np.isfinite(ph)]
        assert finite.size > 0.7 * ph.size and finite.min() >= 0.0 and finite.max() < 1.0
    est.reset()
    again = np.stack([est.update(float(t[i]), q[i], v[i]).phase for i in range(len(t))])
    np.testing.assert_array_equal(again, per_tick)


def test_online_is_causal() -> None:
    t, q, v, _, _ = planned(schedule="0:1.0", duration=14.0, seed=6)
    base = online_phase(t, q, v)
    rng = np.random.default_rng(7)
    for cut in (350, 700, 1100):
        q2, v2 = q.copy(), v.copy()
        q2[cut:] = rng.normal(0.0, 0.3, q2[cut:].shape)  # the future becomes something else
        v2[cut:] = 0.0
        changed = online_phase(t, q2, v2)
        np.testing.assert_array_equal(changed[:cut], base[:cut])
    assert np.isfinite(base[700:]).all()


def test_short_dropouts_coast_and_long_ones_restart() -> None:
    t, q, v, truth, speed = planned(schedule="0:1.0", duration=20.0, seed=8)
    q2 = q.copy()
    q2[1000:1005, 1] = np.nan  # 50 ms dropped on the right leg
    q2[1500:1560, 0] = np.nan  # 0.6 s dropped on the left leg
    on = online_phase(t, q2, v)
    assert np.isfinite(on[1000:1005, 1]).all(), "a short dropout coasts"
    assert np.isnan(on[1525:1560, 0]).all(), "a long one says no gait"
    on_rms, _ = circular_rms_pct(on, truth, after_three_strides(truth, speed >= 0.3))
    assert on_rms < 6.0
    off = offline_phase(t, q2, v)
    assert np.isnan(off[1500:1560, 0]).all() and np.isfinite(off[1000:1005, 1]).all()


def test_twin_run_with_the_device_dynamics() -> None:
    tr = simulate(TwinConfig(person="sagittal", duration_s=15.0, seed=2), progress=False)
    t, q, v, truth = tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s, tr.phase
    walking = tr.speed_m_s >= 0.3
    off_rms, off_cov = circular_rms_pct(offline_phase(t, q, v), truth, np.repeat(walking[:, None], 2, axis=1))
    on_rms, _ = circular_rms_pct(online_phase(t, q, v), truth, after_three_strides(truth, walking))
    assert off_rms < 1.5 and off_cov > 0.85, off_rms
    assert on_rms < 3.0, on_rms


def test_bad_input_raises_config_error_with_one_line() -> None:
    t, q, v, _, _ = planned(duration=6.0)
    bad_time = t.copy()
    bad_time[10] = np.nan
    backwards = t.copy()
    backwards[10] = backwards[9]
    cases = [
        (t, q[:, 0], v),  # angle not (N, 2)
        (t, q, v[:-1]),  # lengths differ
        (t[:, None], q, v),  # time not (N,)
        (bad_time, q, v),  # non-finite time
        (backwards, q, v),  # time not increasing
        (t[:150], q[:150], v[:150]),  # 1.5 s: too short for three strides
        (t[::10], q[::10], v[::10]),  # 10 Hz: too coarse
    ]
    for f in (offline_phase, online_phase, stride_events):
        for args in cases:
            with pytest.raises(ConfigError) as info:
                f(*args)
            assert "\n" not in str(info.value)
    est = OnlinePhaseEstimator()
    est.update(0.0, q[0], v[0])
    for time_s, angle, velocity in (
        (np.nan, q[1], v[1]),
        (0.0, q[1], v[1]),
        (0.01, q[1, :1], v[1]),
        (0.01, q[1], np.zeros(3)),
    ):
        with pytest.raises(ConfigError) as info:
            est.update(time_s, angle, velocity)
        assert "\n" not in str(info.value)
    with pytest.raises(ConfigError):
        PhaseConfig(stride_range_s=(2.0, 1.0))
    with pytest.raises(ConfigError):
        calibrate_offsets(t, q[:, 0], np.zeros(3))
