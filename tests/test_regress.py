"""`exotwin regress` and the pytest fixtures labs use: a changed controller is caught, an
unchanged one passes, the stop is checked, the table and figure are written."""

from __future__ import annotations

import json

import pytest

from exotwin.cli import main
from exotwin.control import CallablePolicy
from exotwin.errors import ConfigError
from exotwin.jobs import regress
from exotwin.testing import assert_assistance_unchanged


def law(scale: float = 1.0, shift: float = 0.0) -> CallablePolicy:
    """A hand-written assistance law: torque along each thigh's pitch rate (gyro y), N·m."""
    return CallablePolicy(lambda f: (scale * 0.2 * f[4] + shift, scale * 0.2 * f[10] + shift), name="law")


def test_suite_is_generated_once_and_reused(exotwin_suite) -> None:
    assert set(exotwin_suite) == set(regress.CASES)
    mtime = exotwin_suite["stop"].stat().st_mtime_ns
    assert regress.suite_paths()["stop"].stat().st_mtime_ns == mtime


def test_unchanged_passes_and_changes_are_caught(exotwin_regression, tmp_path) -> None:
    exotwin_regression(law(), tmp_path)  # first call records the baseline
    baseline = json.loads((tmp_path / "regress_baseline.json").read_text())
    assert len(baseline["profiles"]) == len(regress.CASES)
    exotwin_regression(law(), tmp_path)  # same behaviour: passes
    with pytest.raises(AssertionError, match="peak"):
        exotwin_regression(law(scale=1.3), tmp_path)
    with pytest.raises(AssertionError, match=r"zero crossing|profile moved"):
        exotwin_regression(law(shift=0.1), tmp_path)


def test_compare_rules() -> None:
    base = regress.Profile("level-1.0", "open", [1.0] * 25 + [-1.0] * 25, 1.0, [0.5], [])
    same = regress.Profile("level-1.0", "open", [1.0] * 25 + [-1.0] * 25, 1.0, [0.5], [])
    assert regress.compare(same, base) == []
    moved = regress.Profile("level-1.0", "open", [1.0] * 25 + [-1.0] * 25, 1.0, [0.56], [])
    assert any("zero crossing" in p for p in regress.compare(moved, base))
    faulty = regress.Profile("level-1.0", "open", base.phase_mean_nm, 1.0, [0.5], ["overrun"])
    assert any("safety events" in p for p in regress.compare(faulty, base))
    slow = regress.Profile("stop", "open", base.phase_mean_nm, 1.0, [0.5], [], stop_decay_s=0.8)
    assert any("after the stop" in p for p in regress.compare(slow, base))


def test_stop_case_measures_the_decay() -> None:
    profiles = regress.profile_policy(law(), closed_loop=False)
    stop = next(p for p in profiles if p.case == "stop")
    assert stop.stop_decay_s is not None and stop.stop_decay_s <= regress.Tolerances().stop_decay_s


def test_cli_regress_update_then_check(tmp_path, capsys) -> None:
    assert main(["regress", "zero", "--baseline", str(tmp_path), "--open-loop-only"]) == 2
    assert "no baseline" in capsys.readouterr().err
    assert main(["regress", "zero", "--baseline", str(tmp_path), "--update", "--open-loop-only"]) == 0
    assert main(["regress", "zero", "--baseline", str(tmp_path), "--open-loop-only"]) == 0
    out = capsys.readouterr().out
    assert "6/6 unchanged" in out and "PASS" in out
    assert (tmp_path / "regress.png").stat().st_size > 10_000


def test_a_baseline_is_checked_only_against_its_own_persons_cycles(tmp_path, capsys) -> None:
    sagittal = ["regress", "zero", "--baseline", str(tmp_path), "--open-loop-only", "--person", "sagittal"]
    assert main([*sagittal, "--update"]) == 0
    baseline = json.loads((tmp_path / "regress_baseline.json").read_text())
    assert baseline["person"] == "sagittal"
    assert main(sagittal) == 0
    capsys.readouterr()
    assert main(["regress", "zero", "--baseline", str(tmp_path), "--open-loop-only"]) == 2  # the default: MyoLeg
    err = capsys.readouterr().err.strip()
    assert (
        len(err.splitlines()) == 1
        and "sagittal person's gait cycles, not the myoleg" in err
        and "--person sagittal" in err
    )
    del baseline["person"]  # a baseline from before the field: the sagittal person's
    (tmp_path / "regress_baseline.json").write_text(json.dumps(baseline))
    with pytest.raises(ConfigError, match="measured on the sagittal person's"):
        assert_assistance_unchanged("zero", tmp_path)  # the default person's cycles
    assert main(sagittal) == 0
