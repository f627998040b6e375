"""The command line, end to end, and its one-line errors."""

import subprocess
import sys

import pytest

from exotwin.cli import main
from exotwin.io import read_recording


def test_simulate_then_info(tmp_path, capsys):
    out = tmp_path / "run.mcap"
    args = ["simulate", "--person", "sagittal", "--out", str(out), "--speed", "1.4", "--duration", "4", "--seed", "2",
            "--subject", "3"]  # fmt: skip
    assert main(args) == 0
    assert "wrote" in capsys.readouterr().out
    rec = read_recording(out)
    assert len(rec) == 401 and rec.metadata["subject"]["index"] == 3
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    for needle in ("4.00 s", "100.0 Hz", "cadence", "hip range", "/imu/torso", "subject   #3"):
        assert needle in text, needle


def test_simulate_without_person_records_the_myoleg_person(tmp_path, capsys):
    from exotwin.sim.myoleg import SERVO_JOINTS

    out = tmp_path / "default.mcap"
    assert main(["simulate", "--out", str(out), "--duration", "0.5", "--no-noise"]) == 0
    rec = read_recording(out)
    assert rec.metadata["person"] == "myoleg" and rec.human_joint_names == SERVO_JOINTS
    assert rec.human_angle_rad is not None and rec.human_angle_rad.shape == (51, len(SERVO_JOINTS))
    assert main(["info", str(out)]) == 0
    assert "hip range" in capsys.readouterr().out


def test_simulate_options(tmp_path, capsys):
    out = tmp_path / "s.mcap"
    args = ["simulate", "--person", "sagittal", "--out", str(out), "--schedule", "0:1.0,2:0", "--terrain", "incline:5",
            "--duration", "3", "--rate", "200", "--no-noise"]  # fmt: skip
    assert main(args) == 0
    rec = read_recording(out)
    assert (
        rec.rate_hz == pytest.approx(200.0)
        and rec.metadata["terrain"] == "incline:5"
        and rec.metadata["noise"] is False
    )
    assert (
        main(["simulate", "--person", "sagittal", "--out", str(tmp_path / "n.mcap"), "--no-exo", "--duration", "1"])
        == 0
    )
    assert main(["info", str(tmp_path / "n.mcap"), "--json"]) == 0
    assert '"exo": false' in capsys.readouterr().out


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--speed", "-1"], "outside 0..6"),
        (["--speed", "40"], "outside 0..6"),
        (["--terrain", "lava"], "unknown terrain"),
        (["--schedule", "0:1,bad"], "cannot parse"),
        (["--task", "fly"], "unknown task"),
        (["--rate", "300"], "must divide"),
        (["--duration", "0"], "duration"),
        (["--speed", "1", "--schedule", "0:1"], "not both"),
    ],
)
def test_bad_input_is_one_line_naming_the_fix(tmp_path, capsys, args, needle):
    code = main(["simulate", "--person", "sagittal", "--out", str(tmp_path / "x.mcap"), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and needle in err, err


def test_unwritable_and_wrong_paths(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    code = main(["simulate", "--out", str(blocker / "x.mcap"), "--duration", "1"])  # unwritable even as root
    assert code == 2 and "writable" in capsys.readouterr().err
    assert main(["simulate", "--out", str(tmp_path / "x.bag")]) == 2
    assert "must end in .mcap" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "nothing.mcap")]) == 2
    assert "no such recording" in capsys.readouterr().err


def test_console_script_and_module_entry_points():
    out = subprocess.run([sys.executable, "-m", "exotwin", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("exotwin ")


def test_demo_quick_end_to_end(tmp_path, capsys):
    assert main(["demo", "--quick", "--out", str(tmp_path / "demo")]) == 0
    text = capsys.readouterr().out
    assert "walk_1.4" in text and "exotwin info" in text
    rec = read_recording(tmp_path / "demo" / "walk_1.0_labelled.mcap")
    assert rec.label_nm is not None and rec.topics["/exo/torque_label"] == len(rec) - 25
    assert (tmp_path / "demo" / "hip_angle_vs_phase.png").stat().st_size > 10_000
    # the learning and closed-loop half: a model, an assisted recording, a Rerun file
    assert (tmp_path / "demo" / "tcn" / "model.pt").is_file()
    assisted = read_recording(tmp_path / "demo" / "assist_walk_1.0.mcap")
    assert assisted.controller is not None and assisted.prediction_nm is not None and assisted.faults == []
    assert (tmp_path / "demo" / "demo.rrd").stat().st_size > 100_000
    for needle in ("Assist on vs Zero torque", "online R²", "Rerun recording", "where everything is"):
        assert needle in text, needle
    # the default person (MyoLeg) with its muscles: gross and net metabolic rate of both conditions
    assert rec.metadata["person"] == "myoleg" and assisted.metabolic_rate_w_kg is not None
    table = text[text.index("gross metabolic") :].splitlines()
    rows = {line.split("  ")[0].strip(): line.split() for line in table[2:4]}
    for name in ("zero torque", "assist on"):
        gross, net = float(rows[name][-3]), float(rows[name][-2])
        assert 1.0 < net < gross < 15.0, (name, gross, net)  # W/kg, walking at 1.0 m/s
    assert "gross metabolic rate by" in text and "net metabolic rate by" in text


def test_estimate_mcap_and_csv(tmp_path, capsys):
    rec_path = tmp_path / "walk.mcap"
    assert main(["simulate", "--person", "sagittal", "--out", str(rec_path), "--duration", "3"]) == 0
    out = tmp_path / "labelled.mcap"
    assert main(["estimate", str(rec_path), "--out", str(out), "--window", "20"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "windows/s" in line and "max |label|" in line
    rec = read_recording(out)
    assert rec.topics["/exo/torque_label"] == 301 - 20
    assert rec.topics["/imu/torso"] == 301  # everything else is copied
    import numpy as np

    from exotwin.estimate import EstimatorConfig, estimate_labels
    from exotwin.io import MotorLog, read_motor_csv, write_motor_csv

    expect = estimate_labels(rec.time_s, rec.motor_angle_rad, rec.motor_velocity_rad_s, EstimatorConfig(window=20))
    np.testing.assert_allclose(rec.label_nm[:281], expect.torque_nm, atol=1e-12)
    assert np.all(np.isnan(rec.label_nm[281:]))
    csv_in = tmp_path / "motors.csv"
    write_motor_csv(csv_in, MotorLog(rec.time_s, rec.motor_angle_rad, rec.motor_velocity_rad_s))
    params = tmp_path / "p.toml"
    params.write_text("[estimator]\nwindow = 20\n[params]\nk1_nms_rad = 3.0\n")
    csv_out = tmp_path / "labels.csv"
    assert main(["estimate", str(csv_in), "--out", str(csv_out), "--params", str(params)]) == 0
    table = np.loadtxt(csv_out, delimiter=",", skiprows=1)
    assert csv_out.read_text().splitlines()[0] == "time_s,tau_left_nm,tau_right_nm"
    np.testing.assert_allclose(table[:, 1:], expect.torque_nm, atol=1e-6)
    del read_motor_csv


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--integrator", "leapfrog"], "unknown integrator"),
        (["--window", "0"], "window"),
        (["--ca", "0"], "ca must be > 0"),
        (["--solver", "magic"], "unknown solver"),
    ],
)
def test_estimate_bad_input(tmp_path, capsys, args, needle):
    import numpy as np

    from exotwin.io import MotorLog, write_motor_csv

    t = np.arange(100) * 0.01
    write_motor_csv(tmp_path / "m.csv", MotorLog(t, np.stack([np.sin(t), np.cos(t)], axis=1)))
    code = main(["estimate", str(tmp_path / "m.csv"), "--out", str(tmp_path / "o.csv"), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and needle in err and len(err.splitlines()) == 1, err
