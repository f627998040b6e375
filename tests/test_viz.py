"""Rerun views: the saved .rrd holds the expected entities, and the phase chart is right."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from exotwin.cli import main
from exotwin.jobs.simulate import simulate
from tests.conftest import walk_config


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("view")
    out = []
    for v in (0.6, 1.4):
        p = d / f"walk_{v}.mcap"
        simulate(walk_config(v, duration=4.0), p, progress=False)
        lab = d / f"walk_{v}_labelled.mcap"
        assert main(["estimate", str(p), "--out", str(lab)]) == 0
        out.append(lab)
    return out


def _entities(rrd: Path) -> str:
    rerun = shutil.which("rerun") or str(Path(__file__).resolve().parents[1] / ".venv" / "bin" / "rerun")
    env = {"RERUN_ANALYTICS": "false", "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [rerun, "rrd", "print", "-v", str(rrd)], capture_output=True, text=True, check=True, env=env
    ).stdout


def test_view_writes_an_rrd_with_the_expected_entities(recordings, tmp_path, capsys) -> None:
    rrd = tmp_path / "v.rrd"
    assert main(["view", *map(str, recordings), "--save", str(rrd)]) == 0
    assert "wrote" in capsys.readouterr().out and rrd.stat().st_size > 100_000
    text = _entities(rrd)
    for entity in (
        "/phase/axes",
        "/phase/walk_0_6/label/mean",
        "/phase/walk_1_4/label/band",
        "/signals/walk_0_6/hip_angle_deg/left",
        "/signals/walk_0_6/hip_velocity_rad_s/right",
        "/signals/walk_1_4/torque_nm/label_right",
        "/imu/walk_1_4/torso/gyro_z",
        "/body/thigh_left",
        "/body/exo_thigh_right",
    ):
        assert entity in text, entity


def test_phase_series_pools_both_legs_against_their_own_phase(recordings) -> None:
    from exotwin.io import read_recording
    from exotwin.viz.rerun_view import _phase_series

    rec = read_recording(recordings[1])
    series = _phase_series(rec)
    assert set(series) == {"label"}  # zero-torque data: no command or prediction to show
    c, mean, std = series["label"]
    assert c.shape == (50,) and np.all(np.diff(c) > 0) and c[0] == pytest.approx(1.0)
    assert np.all(np.isfinite(mean)) and np.all(std >= 0)
    # the left leg's label at its phase equals the right leg's at its phase (symmetric gait)
    ph_l, ph_r = rec.phase[:, 0], rec.phase[:, 1]
    ok = np.isfinite(rec.label_nm[:, 0])
    from exotwin.gait.analysis import phase_binned

    _, ml, _ = phase_binned(ph_l[ok], rec.label_nm[ok, 0])
    _, mr, _ = phase_binned(ph_r[ok], rec.label_nm[ok, 1])
    assert np.corrcoef(ml, mr)[0, 1] > 0.95


def test_view_bad_input(tmp_path, capsys) -> None:
    assert main(["view", str(tmp_path / "x.bag")]) == 2
    assert ".mcap" in capsys.readouterr().err


@pytest.mark.browser
def test_the_view_renders_in_a_real_browser(recordings, tmp_path) -> None:
    """Serve the .rrd with Rerun's web viewer on loopback, screenshot it in headless Chromium,
    and check the phase chart is drawn: the series colours are on screen, not a blank page."""
    import matplotlib.pyplot as plt

    from exotwin.viz.rerun_view import PALETTE, build_view
    from exotwin.viz.screenshot import screenshot_rrd

    rrd = tmp_path / "v.rrd"
    build_view([str(p) for p in recordings], save=rrd)
    png = screenshot_rrd(rrd, tmp_path / "v.png", wait_s=25.0)
    img = plt.imread(png)[:, :, :3]
    h, w, _ = img.shape
    assert (h, w) == (900, 1400)
    top = (img[: int(h * 0.4)] * 255).astype(int)  # the phase chart's row
    for colour in PALETTE[:2]:  # one per recording
        near = np.all(np.abs(top - np.array(colour)) < 40, axis=2)
        assert near.sum() > 200, f"series colour {colour} not drawn ({near.sum()} px)"
    assert len(np.unique(top.reshape(-1, 3), axis=0)) > 50, "the chart region is nearly uniform: nothing drawn"


def test_run_streams_a_live_view(tmp_path) -> None:
    rrd = tmp_path / "live.rrd"
    args = ["run", "--person", "sagittal", "--model", "zero", "--duration", "1", "--quiet", "--rerun-save", str(rrd)]
    assert main(args) == 0
    text = _entities(rrd)
    for entity in ("/live/hip_angle_deg/left", "/live/torque_nm/command_right", "/live/controller/gain"):
        assert entity in text, entity
