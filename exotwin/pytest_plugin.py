"""pytest fixtures for labs testing their own models and controllers (registered as a pytest11
entry point, so they exist in any test suite once exotwin is installed).

    def test_my_model_still_assists_the_same(exotwin_regression, tmp_path):
        exotwin_regression("models/tcn", baseline_dir="tests/baselines/tcn")

Fixtures: `exotwin_suite` (the standard gait cycles, MCAP paths by case) and
`exotwin_regression` (`exotwin.testing.assert_assistance_unchanged`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest


@pytest.fixture(scope="session")
def exotwin_suite() -> dict[str, Path]:
    """The standard simulated gait cycles (cached after the first run)."""
    from exotwin.testing import regression_suite

    return regression_suite()


@pytest.fixture()
def exotwin_regression() -> Callable[..., None]:
    """`assert_assistance_unchanged(model, baseline_dir, closed_loop=False, ...)`."""
    from exotwin.testing import assert_assistance_unchanged

    def check(model: Any, baseline_dir: Any, **kw: Any) -> None:
        assert_assistance_unchanged(model, baseline_dir, **kw)

    return check
