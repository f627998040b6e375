"""Checks a user can run against their own backend, and pytest helpers.

`check_backend(backend)` turns the Backend contract into assertions, the way Gymnasium's
`check_env` does: types, plausible units, monotonic time, zero torque after close, repeated
close, no use after close. Each failure raises ContractError with the likely cause. The backend
ends closed. Run it in CI against every simulated backend and on the bench before a hardware
session (with the motors free to move).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from exotwin.backends.base import Backend
from exotwin.constants import AK80_9, STANDARD_GRAVITY_M_S2
from exotwin.errors import BackendClosedError, ContractError, ExotwinError
from exotwin.types import IMU_NAMES, MOTOR_NAMES, Observation, TorqueCommand

__all__ = ["assert_assistance_unchanged", "check_backend", "check_observation", "regression_suite"]

_ACCEL_MAX_M_S2 = 16 * STANDARD_GRAVITY_M_S2 * math.sqrt(3) * 1.05  # MPU-9250 full scale on all three axes
_GYRO_MAX_RAD_S = math.radians(2000) * math.sqrt(3) * 1.05
_ANGLE_MAX_RAD = 2 * math.pi
_VELOCITY_MAX_RAD_S = AK80_9.no_load_speed_rad_s  # the AK80-9's no-load output speed
_TORQUE_MAX_NM = 30.0


def check_observation(obs: object, where: str = "read()") -> Observation:
    """Check one observation's type and the plausibility of its units.

    Raises:
        ContractError: naming the field and the likely unit mistake.
    """
    if not isinstance(obs, Observation):
        raise ContractError(f"{where} must return an exotwin.types.Observation, got {type(obs).__name__}")
    if not math.isfinite(obs.time_s):
        raise ContractError(f"{where}: time_s is {obs.time_s}; use a monotonic clock in seconds")
    for name in IMU_NAMES:
        imu = getattr(obs, name)
        a = np.asarray(imu.accel_imu_m_s2)
        g = np.asarray(imu.gyro_imu_rad_s)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(g))):
            raise ContractError(f"{where}: IMU {name} reports non-finite values {a}, {g}; is the IMU source connected?")
        if np.linalg.norm(a) > _ACCEL_MAX_M_S2:
            raise ContractError(
                f"{where}: |accel| of {name} is {np.linalg.norm(a):.1f} m/s^2, beyond 16 g: are the raw counts scaled?"
            )
        if np.linalg.norm(g) > _GYRO_MAX_RAD_S:
            raise ContractError(
                f"{where}: |gyro| of {name} is {np.linalg.norm(g):.1f} rad/s: deg/s not converted to rad/s?"
            )
    for name in MOTOR_NAMES:
        m = getattr(obs, name)
        values = (m.angle_rad, m.velocity_rad_s, m.torque_nm)
        if not all(math.isfinite(v) for v in values):
            raise ContractError(f"{where}: motor {name} reports non-finite values {values}; is the motor answering?")
        if abs(m.angle_rad) > _ANGLE_MAX_RAD:
            raise ContractError(
                f"{where}: {name} angle {m.angle_rad:.2f} rad is beyond 2 pi: degrees not converted to radians?"
            )
        if abs(m.velocity_rad_s) > _VELOCITY_MAX_RAD_S:
            raise ContractError(
                f"{where}: {name} velocity {m.velocity_rad_s:.1f} rad/s exceeds the AK80-9's 60 rad/s: rpm or deg/s?"
            )
        if abs(m.torque_nm) > _TORQUE_MAX_NM:
            raise ContractError(
                f"{where}: {name} torque {m.torque_nm:.1f} N·m is beyond the AK80-9: motor-side or current units?"
            )
    return obs


def check_backend(backend: Backend, ticks: int = 20, seed: int = 0, probe_torque_nm: float = 0.5) -> None:
    """Run the Backend contract against `backend` (it ends closed).

    Args:
        backend: the backend under test (not yet reset).
        ticks: control periods to exercise (zero torque, then one probe tick).
        seed: passed to reset().
        probe_torque_nm: torque of the last tick before close(), so that the check can see
            close() bring it back to zero; 0 never sends torque (then a close() that forgets
            zero torque cannot be detected).

    Raises:
        ContractError: the first broken rule, with its likely cause.
    """
    if not isinstance(backend, Backend):
        raise ContractError(f"{type(backend).__name__} does not derive from exotwin.backends.Backend")
    period = backend.control_period_s
    if not (isinstance(period, float) and math.isfinite(period) and period > 0):
        raise ContractError(f"control_period_s must be a positive float in seconds, got {period!r}")
    obs = check_observation(backend.reset(seed=seed), "reset()")
    times = [obs.time_s]
    accel_norms: list[float] = []
    for k in range(ticks):
        again = backend.read()
        if again.time_s < times[-1]:
            raise ContractError(f"read() went back in time ({again.time_s} < {times[-1]}): use a monotonic clock")
        backend.command(TorqueCommand.zero())
        obs = check_observation(backend.read(), f"read() at tick {k}")
        if obs.time_s < times[-1]:
            raise ContractError(
                f"time went backwards at tick {k}: {obs.time_s} s after {times[-1]} s; use a monotonic clock, not wall time"
            )
        times.append(obs.time_s)
        accel_norms.extend(float(np.linalg.norm(getattr(obs, n).accel_imu_m_s2)) for n in IMU_NAMES)
    if times[-1] <= times[0]:
        raise ContractError(
            f"time did not advance over {ticks} ticks (stuck at {times[0]} s): is the sensor stream live?"
        )
    mean_accel = float(np.mean(accel_norms))
    if 0.5 < mean_accel < 1.5:
        raise ContractError(f"mean |accel| is {mean_accel:.2f}: the IMUs report g, convert to m/s^2 (x 9.80665)")
    if not 2.0 < mean_accel < 40.0:
        raise ContractError(
            f"mean |accel| is {mean_accel:.2f} m/s^2, far from gravity's 9.81: check accelerometer scaling"
        )
    backend.command(TorqueCommand(probe_torque_nm, probe_torque_nm))
    try:
        backend.command(1.5)  # type: ignore[arg-type]
    except ExotwinError:
        pass
    else:
        raise ContractError("command() accepted a bare float: it must take only TorqueCommand")
    backend.close()
    if backend.last_command != TorqueCommand.zero():
        raise ContractError(f"after close() the last command is {backend.last_command}, not zero torque")
    try:
        backend.close()
    except Exception as exc:
        raise ContractError(f"a second close() raised {type(exc).__name__}: {exc}; close() must be idempotent") from exc
    try:
        backend.read()
    except BackendClosedError:
        pass
    else:
        raise ContractError("read() after close() did not raise BackendClosedError")


def regression_suite(person: str | None = None) -> dict[str, Any]:
    """The standard simulated gait cycles (`exotwin.jobs.regress.CASES`) as MCAP paths, by case,
    of `person` (None: the default person, MyoLeg; 'sagittal': the planar, faster one)."""
    from exotwin.jobs.regress import suite_paths
    from exotwin.sim.config import DEFAULT_PERSON

    return dict(suite_paths(person=DEFAULT_PERSON if person is None else person))


def assert_assistance_unchanged(
    model: Any,
    baseline_dir: str | os.PathLike[str],
    closed_loop: bool = False,
    tolerances: Any = None,
    update: bool = False,
    person: str | None = None,
    **controller: Any,
) -> None:
    """The `exotwin regress` check inside a user's own test suite.

    Args:
        model: a model folder, streaming .onnx, "zero", or a Policy object.
        baseline_dir: where regress_baseline.json lives (written when `update` or missing).
        closed_loop: also run each case in the twin (slower).
        tolerances: an `exotwin.jobs.regress.Tolerances`.
        update: record the current behaviour as the baseline instead of checking.
        person: whose gait cycles (None: the default person, MyoLeg; 'sagittal': the planar,
            faster one); a baseline is checked only against its own person's cycles.
        controller: `safety=` and `gain=` for the controller.

    Raises:
        AssertionError: listing every case that moved beyond tolerance.
        ConfigError: the baseline was measured on another person's gait cycles.
    """
    from pathlib import Path

    from exotwin.jobs import regress
    from exotwin.sim.config import DEFAULT_PERSON

    folder = Path(baseline_dir)
    who = DEFAULT_PERSON if person is None else person
    if not update:
        regress.check_baseline_person(folder, who)
    profiles = regress.profile_policy(
        model, controller.get("safety"), controller.get("gain", 1.0), closed_loop, person=who
    )
    if update or not (folder / "regress_baseline.json").is_file():
        regress.save_baseline(profiles, folder, str(model), who)
        return
    base = regress.load_baseline(folder)
    failures = []
    for p in profiles:
        b = base.get(p.key)
        problems = ["no baseline"] if b is None else regress.compare(p, b, tolerances)
        failures += [f"{p.key}: {x}" for x in problems]
    if failures:
        raise AssertionError("assistance changed:\n  " + "\n  ".join(failures))
