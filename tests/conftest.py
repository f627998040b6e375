"""Shared fixtures: short, seeded twin runs reused across tests (session scope keeps CI fast)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# caches (compiled C kernel, the regression suite) inside the checkout, not the user's home
os.environ.setdefault(
    "EXOTWIN_CACHE", os.path.join(os.path.dirname(os.path.dirname(__file__)), ".pytest_cache", "exotwin")
)

import numpy as np
import pytest

from exotwin.gait import SpeedSchedule, Terrain
from exotwin.jobs.simulate import simulate
from exotwin.sim import SensorConfig, TwinConfig


def walk_config(speed: float = 1.0, duration: float = 8.0, noise: bool = False, **kw: object) -> TwinConfig:
    """A level walk of the nominal subject, of the sagittal person unless `person` is given (the
    generic mechanics these walks test; the default person is MyoLeg)."""
    kw.setdefault("schedule", SpeedSchedule.constant(speed))
    kw.setdefault("person", "sagittal")
    return TwinConfig(duration_s=duration, sensors=SensorConfig(enabled=noise), **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="session")
def walks() -> dict[float, object]:
    """Noise-free 8 s walks of the sagittal person at 0.6, 1.0 and 1.4 m/s (traces), simulated
    once per session."""
    return {v: simulate(walk_config(v), progress=False) for v in (0.6, 1.0, 1.4)}


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


__all__ = ["SpeedSchedule", "Terrain", "walk_config"]
