"""`exotwin identify` and `exotwin simulate --task identify`: Eq. 1 recovered from the twin's
stand log, the TOML `exotwin estimate --params` reads, and the logs it refuses."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from exotwin.cli import main
from exotwin.dynamics import ExoParams, step
from exotwin.errors import ConfigError
from exotwin.estimate import EstimatorConfig
from exotwin.estimate.identify import identify
from exotwin.io import read_recording
from exotwin.jobs.simulate import simulate
from exotwin.sim import TwinConfig
from exotwin.sim.stand import StandConfig, simulate_stand


@pytest.fixture(scope="module")
def stand_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """20 s of the device on its stand, the twin's sensor models on, from the command line."""
    out = tmp_path_factory.mktemp("identify") / "stand.mcap"
    assert main(["simulate", "--task", "identify", "--out", str(out), "--duration", "20", "--seed", "4"]) == 0
    return out


def test_the_stand_run_stays_inside_the_joint_stops() -> None:
    trace = simulate_stand(StandConfig(duration_s=30.0))
    assert trace.true_angle_rad.min() > -0.45 and trace.true_angle_rad.max() < 2.0  # stops at -0.52 and 2.09 rad
    assert np.abs(trace.true_velocity_rad_s).max() > 5.0  # the fast band swings the bars
    assert np.abs(trace.motor_torque_nm[1:] - trace.command_nm[:-1]).max() < 0.01  # the reply is the held command


def test_identify_recovers_the_mjcf(stand_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The goal: M and G within 2 % of `ExoParams.from_mjcf()`, the viscous term within 10 %."""
    out = tmp_path / "exo.toml"
    assert main(["identify", str(stand_log), "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert "R²" in report and "condition number" in report and "±" in report
    true = ExoParams.from_mjcf()
    cfg = EstimatorConfig.from_toml(out)  # the form `exotwin estimate --params` reads
    got = cfg.params
    assert got.inertia_kg_m2 == pytest.approx(true.inertia_kg_m2, rel=0.02)
    assert got.gravity_nm == pytest.approx(true.gravity_nm, rel=0.02)
    assert got.viscous_nms_rad == pytest.approx(true.viscous_nms_rad, rel=0.10)  # C + K1 = 0.02 N·m·s/rad
    assert got.friction_nm == pytest.approx(true.friction_nm, rel=0.05)
    assert got.gravity_sign == 1.0 and got.k1_nms_rad == 0.0 and abs(got.t0_nm) < 0.01
    data = tomllib.loads(out.read_text())
    fit = data["identify"]["both"]
    assert fit["r2"] > 0.999 and fit["condition"] < 50 and 0.3 < fit["torque_lag_samples"] < 0.5
    assert fit["inertia_kg_m2"][1] < 0.001 * true.inertia_kg_m2  # value, standard error
    assert set(data["identify"]) >= {"left", "right", "both", "window", "min_speed_rad_s"}
    # the labels run with it
    assert main(["estimate", str(stand_log), "--params", str(out), "--out", str(tmp_path / "labels.csv")]) == 0


def test_command_torque_and_a_csv_give_the_same_model(stand_log: Path, tmp_path: Path) -> None:
    csv = tmp_path / "stand.csv"
    assert main(["convert", str(stand_log), "--out", str(csv)]) == 0
    for argv in (["--torque", "command"], ["--hip", "left"], ["--window", "11", "--min-speed", "1.5"]):
        out = tmp_path / f"exo{len(argv)}{argv[0]}.toml"
        assert main(["identify", str(csv), "--out", str(out), *argv]) == 0, argv
        p = EstimatorConfig.from_toml(out).params
        assert p.inertia_kg_m2 == pytest.approx(0.0156, rel=0.03), argv
        assert p.gravity_nm == pytest.approx(0.879, rel=0.03), argv
    lag = tomllib.loads((tmp_path / "exo2--torque.toml").read_text())["identify"]["both"]["torque_lag_samples"]
    assert -0.7 < lag < -0.5  # the command of sample k acts from 1 ms after it


def _synthetic(p: ExoParams, torque: object, duration_s: float = 20.0, q0: float = 0.0) -> tuple[np.ndarray, ...]:
    """The numpy model under a zero-order-hold torque (RK4, 8 sub-steps per 10 ms sample)."""
    n, h = round(duration_s * 100), 0.01
    t = np.arange(n + 1) * h
    tau = np.array([torque(x) for x in t])  # type: ignore[operator]
    y = np.empty((n + 1, 2))
    y[0] = (q0, 0.0)
    for k in range(n):
        y[k + 1] = step(p, y[k], np.array(tau[k]), h, "rk4", 8)
    return t, y[:, 0], y[:, 1], tau


def test_exact_model_data_either_gravity_sign() -> None:
    for sign in (1.0, -1.0):
        p = ExoParams(inertia_kg_m2=0.02, damping_nms_rad=0.05, gravity_nm=1.2, gravity_sign=sign, k1_nms_rad=0.0, t0_nm=0.03)  # fmt: skip
        t, q, v, tau = _synthetic(p, lambda x: 0.8 * np.sin(2 * np.pi * (0.2 + 0.1 * x) * x))
        r = identify(t, q, tau, v, friction=False)
        got = r.params()
        assert got.gravity_sign == sign
        assert got.inertia_kg_m2 == pytest.approx(0.02, rel=2e-3) and got.gravity_nm == pytest.approx(1.2, rel=2e-3)
        assert got.damping_nms_rad == pytest.approx(0.05, rel=1e-2) and got.t0_nm == pytest.approx(0.03, abs=1e-3)
        assert r.pooled.lag_samples == pytest.approx(-0.5, abs=0.02)  # torque sample k holds over [k, k + 1]


def test_a_free_swing_needs_the_inertia() -> None:
    p = ExoParams(inertia_kg_m2=0.02, damping_nms_rad=0.05, gravity_nm=1.2, k1_nms_rad=0.0)
    t, q, v, tau = _synthetic(p, lambda x: 0.0, duration_s=10.0, q0=1.2)
    with pytest.raises(ConfigError, match=r"zero throughout .*--inertia"):
        identify(t, q, tau, v, friction=False)
    got = identify(t, q, tau, v, friction=False, inertia_kg_m2=0.02, min_speed_rad_s=0.1).params()
    assert got.gravity_nm == pytest.approx(1.2, rel=1e-2) and got.damping_nms_rad == pytest.approx(0.05, rel=2e-2)


def test_refusals_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    walk = tmp_path / "walk.mcap"
    simulate(TwinConfig(person="sagittal", duration_s=1.0), walk, progress=False)  # motors at zero torque, worn
    t = np.arange(3000) * 0.01
    w, a = 2 * np.pi, 0.15
    single = a * np.sin(w * t)  # one frequency, a small swing: inertia and gravity move together
    single_tau = 0.0156 * -(w**2) * single + 0.879 * np.sin(single) + 0.5 * np.sign(np.cos(w * t))
    cases = {
        "still.csv": (
            "time_s,q_left_rad,q_right_rad,torque_left_nm,torque_right_nm",
            [f"{x:.2f},0.1,0.1,0.5,0.5" for x in t[:500]],
            "hardly moves",
        ),
        "notorque.csv": (
            "time_s,q_left_rad,q_right_rad",
            [f"{x:.2f},{np.sin(x)},{np.cos(x)}" for x in t],
            "no measured motor torque",
        ),
        "single.csv": (
            "time_s,q_left_rad,q_right_rad,qd_left_rad_s,qd_right_rad_s,torque_left_nm,torque_right_nm",
            [
                f"{x},{q},{q},{a * w * np.cos(w * x)},{a * w * np.cos(w * x)},{f},{f}"
                for x, q, f in zip(t.tolist(), single.tolist(), single_tau.tolist(), strict=True)
            ],
            "ill-conditioned",
        ),
    }
    for name, (header, rows, _) in cases.items():
        (tmp_path / name).write_text(header + "\n" + "\n".join(rows) + "\n")
    runs = [(["identify", str(tmp_path / n), "--out", str(tmp_path / "o.toml"), "--min-speed", "0.2"], e) for n, (_, _, e) in cases.items()]  # fmt: skip
    runs += [
        (["identify", str(walk), "--out", str(tmp_path / "o.toml"), "--min-speed", "0.1"], "zero throughout"),
        (["identify", str(walk), "--out", str(tmp_path / "o.toml"), "--window", "8"], "odd number"),
        (["identify", str(walk), "--out", str(walk)], "must end in .toml"),
        (
            ["identify", str(walk), "--out", str(tmp_path / "o.toml"), "--columns", str(walk)],
            "a .mcap recording needs none",
        ),
    ]
    for argv, expected in runs:
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2, (argv, err)
        assert len(err.strip().splitlines()) == 1 and expected in err, (argv, err)
    assert not (tmp_path / "o.toml").exists()


def test_simulate_identify_refuses_walking_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", "--task", "identify", "--out", str(tmp_path / "s.mcap"), "--speed", "1.2", "--no-exo"])
    err = capsys.readouterr().err
    assert code == 2 and "drop --speed, --no-exo" in err and len(err.strip().splitlines()) == 1
    assert main(["simulate", "--task", "identify", "--out", str(tmp_path / "s.mcap"), "--duration", "2", "--no-noise"]) == 0  # fmt: skip
    rec = read_recording(tmp_path / "s.mcap")
    assert rec.metadata["task"] == "identify" and rec.metadata["noise"] is False
    assert rec.features is not None and rec.command_nm is not None and rec.human_angle_rad is None
