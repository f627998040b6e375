"""`exotwin convert`: a lab's CSV <-> exotwin's MCAP, column maps, units and the mistakes it names."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from exotwin.cli import main
from exotwin.errors import ConfigError, RecordingError
from exotwin.io import read_recording
from exotwin.io.lab_csv import GROUPS, ColumnMap, read_lab_csv, read_log, write_lab_csv, write_lab_mcap
from exotwin.jobs.simulate import simulate
from exotwin.jobs.stand import record_stand
from exotwin.sim import SensorConfig, TwinConfig
from exotwin.sim.stand import StandConfig

FIELDS = ("time_s", "features", "motor_angle_rad", "motor_velocity_rad_s", "motor_torque_nm", "command_nm",
          "label_nm", "interaction_torque_nm", "human_angle_rad", "human_velocity_rad_s", "human_torque_nm", "phase",
          "prediction_nm", "controller", "body_pos_m", "body_quat_xyzw")  # fmt: skip


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1.5 s walk of the twin with its sensor noise (every topic `exotwin simulate` records)."""
    path = tmp_path_factory.mktemp("convert") / "walk.mcap"
    simulate(
        TwinConfig(person="sagittal", duration_s=1.5, sensors=SensorConfig(enabled=True), seed=3), path, progress=False
    )
    return path


@pytest.fixture(scope="module")
def stand(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("convert_stand") / "stand.mcap"
    record_stand(StandConfig(duration_s=4.0, seed=1), path)
    return path


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_round_trip_mcap_csv_mcap_preserves_every_channel(walk: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    csv, back = tmp_path / "walk.csv", tmp_path / "back.mcap"
    assert _cli(["convert", str(walk), "--out", str(csv)], capsys)[0] == 0
    assert _cli(["convert", str(csv), "--out", str(back)], capsys)[0] == 0
    a, b = read_recording(walk), read_recording(back)
    assert a.topics == b.topics
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            # exact: the CSV holds each float's shortest round-trip text, so the quantised sensor
            # values (and the ns time stamps) come back bit for bit
            assert np.array_equal(x, y, equal_nan=True), name
    assert b.metadata["source"] == "csv" and b.metadata["csv_file"] == "walk.csv"
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "time_s" and "thigh_left_accel_x_m_s2" in header and "q_left_rad" in header


def test_a_lab_layout_with_a_map_in_lab_units(stand: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The map's columns, units and delimiter both ways: MCAP -> lab CSV -> MCAP agrees to rounding."""
    cols = {"time_s": "Time", "q_left_rad": "LeftHip", "q_right_rad": "RightHip", "qd_left_rad_s": "LeftVel",
            "qd_right_rad_s": "RightVel", "torque_left_nm": "LeftTau", "torque_right_nm": "RightTau",
            "torso_accel_z_m_s2": "TrunkAz", "torso_gyro_y_rad_s": "TrunkGy"}  # fmt: skip
    lines = ["[columns]", *(f'{k} = "{v}"' for k, v in cols.items()), "[units]", 'time = "ms"', 'angle = "deg"',
             'velocity = "deg/s"', 'accel = "g"', 'gyro = "deg/s"', "[csv]", 'delimiter = ";"']  # fmt: skip
    (tmp_path / "lab.toml").write_text("\n".join(lines) + "\n")
    lab, back = tmp_path / "lab.csv", tmp_path / "back.mcap"
    code, _out, err = _cli(["convert", str(stand), "--out", str(lab), "--columns", str(tmp_path / "lab.toml")], capsys)
    assert code == 0, err
    header = lab.read_text().splitlines()[0].split(";")
    assert header[: len(cols)] == list(cols.values())
    first = [float(x) for x in lab.read_text().splitlines()[2].split(";")[:3]]
    a = read_recording(stand)
    assert first[0] == pytest.approx(a.time_s[1] * 1000) and first[1] == pytest.approx(
        math.degrees(a.motor_angle_rad[1, 0])
    )
    code, _out, err = _cli(["convert", str(lab), "--out", str(back), "--columns", str(tmp_path / "lab.toml")], capsys)
    assert code == 0, err
    b = read_recording(back)
    assert np.array_equal(np.round(a.time_s * 1e9), np.round(b.time_s * 1e9))
    for name in ("features", "motor_angle_rad", "motor_velocity_rad_s", "motor_torque_nm", "command_nm"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12), name


def test_aliases_and_units_in_names_need_no_map(tmp_path: Path) -> None:
    t = np.arange(200) * 10.0  # ms
    q = 20 * np.sin(t / 300)  # deg
    rows = "\n".join(f"{a},{b},{-b},{c},{-c},{d}" for a, b, c, d in zip(t, q, np.gradient(q, t / 1000), 0.1 * q, strict=True))  # fmt: skip
    path = tmp_path / "lab.csv"
    path.write_text("Time_ms,LeftHipAngle_deg,RightHipAngle_deg,LeftHipVel_dps,RightHipVel_dps,battery\n" + rows + "\n")
    log = read_lab_csv(path)
    assert np.allclose(log.time_s, t / 1000)
    assert np.allclose(log.channels["q_left_rad"], np.radians(q))
    assert np.allclose(log.channels["qd_left_rad_s"], np.radians(np.gradient(q, t / 1000)))
    assert "torque_left_nm" not in log.channels and log.ignored == ("battery",)
    # exotwin's own motor CSV (`exotwin estimate`'s input) is a lab CSV too
    (tmp_path / "motors.csv").write_text("time_s,q_left_rad,q_right_rad\n0,0.1,0.2\n0.01,0.11,0.21\n")
    assert read_lab_csv(tmp_path / "motors.csv").groups == ("angle",)


def _write(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize(
    ("header", "rows", "expected"),
    [
        (
            "a,b,c",
            ["0,1,2", "0.01,1,2"],
            "missing time_s, q_left_rad, q_right_rad (columns that name no channel: a, b, c)",
        ),
        ("time_s,q_left_rad,q_right_rad", ["0,0.1,0.1", "10,0.1,0.1", "20,0.1,0.1"], "look like milliseconds"),
        ("time,q_left,q_right", ["0,10,20", "0.01,30,40"], "are they in degrees"),
        (
            "time_s,q_left_rad,q_right_rad,torso_accel_x_m_s2",
            ["0,0,0,1", "0.01,0,0,1"],
            "the imu group has torso_accel_x_m_s2 but not thigh_left_accel_x_m_s2",
        ),
        (
            "time_s,q_left_rad,q_right_rad,qd_left_rad_s",
            ["0,0,0,1", "0.01,0,0,1"],
            "the velocity group has qd_left_rad_s but not qd_right_rad_s",
        ),
        ("time_s,q_left_rad,q_right_rad", ["0,0,0", "0,0,0"], "time repeats at line 3"),
        ("time_s,q_left_rad,q_right_rad", ["0,0,0", "0.01,x,0"], "line 3, column 2 holds 'x'"),
        ("time_s,q_left_rad,tau_left,q_right_rad", ["0,0,0,0"], "not torque_right_nm"),
        ("time_s,q_left_rad,q_right_rad", [], "has a header but no rows"),
    ],
)
def test_csvs_that_cannot_be_read_name_the_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str], header: str, rows: list[str], expected: str) -> None:  # fmt: skip
    src = _write(tmp_path / "lab.csv", header, rows)
    with pytest.raises(RecordingError, match=None) as info:
        read_lab_csv(src)
    assert expected in str(info.value), str(info.value)
    line = _one_line_error(*_cli(["convert", str(src), "--out", str(tmp_path / "out.mcap")], capsys)[::2])
    assert expected in line
    assert not (tmp_path / "out.mcap").exists() and not list(tmp_path.glob("*.partial.mcap"))


def test_imu_units_are_checked(stand: Path, tmp_path: Path) -> None:
    log = read_log(stand)
    g = {**log.channels}
    for name in GROUPS["imu"]:
        g[name] = g[name] / 9.80665 if "_accel_" in name else g[name]
    path = tmp_path / "g.csv"
    write_lab_csv(path, type(log)(log.time_s, g, "x"))
    with pytest.raises(RecordingError, match="look like g"):
        read_lab_csv(path)
    assert read_lab_csv(path, ColumnMap(units={"accel": "g"})).channels["torso_accel_z_m_s2"] == pytest.approx(
        log.channels["torso_accel_z_m_s2"]
    )


@pytest.mark.parametrize(
    ("toml", "expected"),
    [
        ('[units]\nangle = "grad"\n', "unknown angle unit 'grad'"),
        ('[columns]\nknee = "K"\n', "names no exotwin channel 'knee'"),
        ('[colums]\nq_left_rad = "K"\n', "unknown entry 'colums'"),
        ('[columns]\nq_left_rad = "A"\nq_right_rad = "A"\n', "mapped to both"),
        ("[columns\n", "cannot read column map"),
        ('[columns]\nq_left_rad = "Nope"\n', "names column 'Nope' for q_left_rad, but the header has no such column"),
    ],
)
def test_bad_maps_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str], toml: str, expected: str) -> None:  # fmt: skip
    src = _write(tmp_path / "lab.csv", "time_s,q_left_rad,q_right_rad", ["0,0,0", "0.01,0,0"])
    (tmp_path / "map.toml").write_text(toml)
    line = _one_line_error(*_cli(["convert", str(src), "--out", str(tmp_path / "o.mcap"), "--columns", str(tmp_path / "map.toml")], capsys)[::2])  # fmt: skip
    assert expected in line, line


def test_outputs_never_overwrite_an_input_and_fail_atomically(stand: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    csv = tmp_path / "stand.csv"
    assert _cli(["convert", str(stand), "--out", str(csv)], capsys)[0] == 0
    before = csv.read_bytes()
    link = tmp_path / "link.mcap"
    link.symlink_to(csv)
    line = _one_line_error(*_cli(["convert", str(csv), "--out", str(link)], capsys)[::2])
    assert "also an input" in line and csv.read_bytes() == before
    (tmp_path / "map.toml").write_text('[columns]\nlabel_left_nm = "L"\nlabel_right_nm = "R"\n')
    csv.write_text("earlier\n")
    line = _one_line_error(*_cli(["convert", str(stand), "--out", str(csv), "--columns", str(tmp_path / "map.toml"), "--force"], capsys)[::2])  # fmt: skip
    assert "has no label_left_nm" in line and csv.read_text() == "earlier\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.mcap", "map.toml", "stand.csv"]
    line = _one_line_error(*_cli(["convert", str(csv), "--out", str(tmp_path / "x.csv")], capsys)[::2])
    assert "both .csv" in line or "must end in .mcap" in line


def test_negative_time_and_missing_samples(tmp_path: Path) -> None:
    src = _write(tmp_path / "lab.csv", "time_s,q_left_rad,q_right_rad,torque_left_nm,torque_right_nm",
                 ["0,0.1,0.2,1,", "0.01,0.1,0.2,,", "0.02,0.1,0.2,1,2"])  # fmt: skip
    log = read_lab_csv(src)
    assert np.isnan(log.channels["torque_right_nm"][0]) and np.isnan(log.channels["torque_left_nm"][1])
    write_lab_mcap(tmp_path / "o.mcap", log)
    rec = read_recording(tmp_path / "o.mcap")
    assert rec.motor_torque_nm is not None and np.isnan(rec.motor_torque_nm[1]).all()
    assert rec.motor_torque_nm[2].tolist() == [1.0, 2.0]
    shifted = type(log)(log.time_s - 1.0, log.channels, "shifted.csv")
    with pytest.raises(RecordingError, match="MCAP log times are >= 0"):
        write_lab_mcap(tmp_path / "neg.mcap", shifted)
    with pytest.raises(ConfigError, match="kinds"):
        ColumnMap(units={"speed": "m/s"})
