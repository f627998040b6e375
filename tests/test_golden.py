"""Regression against the stored golden gait cycles (see tests/golden.py to regenerate)."""

import numpy as np
import pytest

from .golden import CHANNELS, GOLDEN, SPEEDS, cycles, tolerance


@pytest.mark.parametrize("speed", SPEEDS)
def test_golden_cycles(walks, speed):
    stored = np.load(GOLDEN)
    assert tuple(stored["channels"]) == CHANNELS, (
        "golden file layout changed: regenerate with python -m tests.golden --update"
    )
    now = cycles(walks[speed])
    diff = np.abs(now - stored[f"v{speed:.1f}"])
    bad = np.flatnonzero(np.any(diff > tolerance(), axis=0))
    assert bad.size == 0, (
        f"twin drifted at {speed} m/s in {[CHANNELS[i] for i in bad]} (max diff {diff.max(axis=0)[bad].round(3).tolist()}); "
        "if intended: .venv/bin/python -m tests.golden --update"
    )


def test_golden_cycles_would_catch_a_drift(walks):
    """The check is sharp: a 1 deg offset of the hip angle fails it."""
    stored = np.load(GOLDEN)["v1.0"]
    now = cycles(walks[1.0])
    now[:, 1] += 1.0
    assert np.any(np.abs(now - stored) > tolerance())
