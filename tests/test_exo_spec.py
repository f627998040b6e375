"""The twin of another device from an `ExoSpec`: the paper's spec changes nothing, another spec
changes exactly what it says, and bad specs are refused with one-line errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from exotwin.cli import main
from exotwin.constants import AK70_10, AK80_9, GRAVITY_M_S2, ActuatorSpec, actuator_by_name
from exotwin.dynamics import ExoParams
from exotwin.errors import ConfigError
from exotwin.io import read_recording
from exotwin.sim import ExoSpec, Twin, TwinConfig, build_scene, compile_scene
from exotwin.sim.exo_spec import ImuMounting, ImuSite
from exotwin.sim.scene import exo_model

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "exo_ak70.toml"
P = "human/hip_exo/"  # the device's elements in the composed scene


def _trace(config: TwinConfig, ticks: int = 60) -> dict[str, np.ndarray]:
    twin = Twin(config)
    twin.reset()
    cmd = 4.0 * np.sin(np.arange(ticks) / 7.0)
    samples = [twin.step(c, -c) for c in cmd]
    return {k: np.stack([np.asarray(getattr(s, k)) for s in samples]) for k in vars(samples[0])}


# -- the paper's device ------------------------------------------------------------------------
def test_paper_spec_reproduces_the_mjcf_exactly():
    assert exo_model(ExoSpec.paper()).to_xml_string() == exo_model().to_xml_string()
    assert build_scene(exo_spec=ExoSpec.paper()).to_xml_string() == build_scene().to_xml_string()
    assert ExoSpec.from_dict({}) == ExoSpec.paper()


def test_paper_spec_twin_is_bit_identical_and_metadata_unchanged():
    default, explicit = (
        TwinConfig(person="sagittal", duration_s=1.0),
        TwinConfig(person="sagittal", duration_s=1.0, exo_spec=ExoSpec.paper()),
    )
    a, b = _trace(default), _trace(explicit)
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    assert "exo_spec" not in default.to_dict()
    assert explicit.to_dict()["exo_spec"]["actuator"]["name"] == "AK80-9"


def test_paper_numbers_follow_from_the_spec():
    spec = ExoSpec.paper()
    assert spec.total_mass_kg == pytest.approx(6.8)
    assert spec.inertia_about_axis_kg_m2 == pytest.approx(0.0156, abs=1e-7)
    assert spec.gravity_nm == pytest.approx(0.879, abs=1e-6)
    assert spec.armature_kg_m2 == 0.0090558 and spec.friction_nm == 0.51 and spec.clip_nm == 18.0
    p = ExoParams.from_spec()
    assert dataclasses.astuple(p) == dataclasses.astuple(ExoParams.from_mjcf())


# -- another device ----------------------------------------------------------------------------
def test_example_spec_changes_mass_inertia_limits_and_sites():
    spec = ExoSpec.from_toml(EXAMPLE)
    assert spec.actuator == AK70_10 and spec.clip_nm == 20.0
    twin = Twin(TwinConfig(person="sagittal", duration_s=1.0, exo_spec=spec))
    m = twin.model
    body = {n: m.body(P + n) for n in ("waist", "thigh_left", "thigh_right")}
    assert body["waist"].mass[0] == pytest.approx(4.0)
    assert body["thigh_left"].mass[0] == body["thigh_right"].mass[0] == pytest.approx(1.2)
    assert body["thigh_left"].ipos[2] == pytest.approx(-0.09)
    assert twin.exo_mass_kg == pytest.approx(6.4)
    for side in ("left", "right"):
        joint = m.joint(P + f"hip_{side}")
        assert joint.armature[0] == pytest.approx(753.4788e-7 * 10**2)
        assert joint.frictionloss[0] == pytest.approx(0.48)
        act = m.actuator(P + f"hip_{side}")
        assert act.ctrlrange.tolist() == [-20.0, 20.0] and act.forcerange.tolist() == [-20.0, 20.0]
        assert m.site(P + f"cuff_{side}").pos[2] == pytest.approx(-0.29)
        assert m.geom(P + f"bar_{side}").size[2] == pytest.approx(0.16)
    assert m.site(P + "imu_thigh_left").pos.tolist() == pytest.approx([0.02, 0.02, -0.18])
    assert m.site(P + "imu_torso").pos.tolist() == pytest.approx([-0.16, 0.0, 0.11])
    # the twin's limits and the motor reply model follow the spec's actuator
    assert twin.torque_limit.peak_nm == 20.0
    assert twin.torque_limit.no_load_speed_rad_s == pytest.approx(480 * 2 * math.pi / 60)
    assert twin._sensor_model.config.encoder.torque_range_nm == 25.0
    assert (
        Twin(TwinConfig(person="sagittal", duration_s=1.0))._sensor_model.config.encoder.torque_range_nm
        == AK80_9.peak_torque_nm
    )


def test_exo_params_of_a_spec_follow_its_thigh_link():
    spec = ExoSpec.from_dict(
        {"thigh_mass_kg": 1.6, "thigh_com_below_axis_m": 0.11, "thigh_inertia_axis_kg_m2": 0.024, "actuator": "AK70-10"}
    )
    p = ExoParams.from_spec(spec)
    assert spec.thigh_inertia_axis_kg_m2 == pytest.approx(0.024, rel=1e-12)
    assert p.inertia_kg_m2 == pytest.approx(0.024 + AK70_10.rotor_inertia_kg_m2 * 10**2, rel=1e-9)
    assert p.gravity_nm == pytest.approx(1.6 * GRAVITY_M_S2 * 0.11, rel=1e-9)
    assert p.friction_nm == pytest.approx(0.48) and p.damping_nms_rad == pytest.approx(0.02)
    assert p.inertia_kg_m2 == pytest.approx(spec.inertia_about_axis_kg_m2, rel=1e-9)
    assert p.gravity_nm == pytest.approx(spec.gravity_nm, rel=1e-9)


def test_twin_runs_with_a_spec_and_clips_to_its_actuator():
    spec = ExoSpec.from_toml(EXAMPLE)
    twin = Twin(TwinConfig(person="sagittal", duration_s=3.0, exo_spec=spec))
    twin.reset()
    trace = twin.run_zero_torque(150)
    assert np.all(np.isfinite(trace.accel_imu_m_s2)) and np.all(np.isfinite(trace.motor_angle_rad))
    assert 0.2 < np.ptp(trace.motor_angle_rad[:, 0]) < 1.5  # the bar follows the walking thigh
    assert twin._limit(np.array([50.0, -50.0]), np.zeros(2)).tolist() == [20.0, -20.0]


def test_round_trip_and_actuator_overrides():
    spec = ExoSpec.from_toml(EXAMPLE)
    assert ExoSpec.from_dict(spec.to_dict()) == spec
    custom = ExoSpec.from_dict({"actuator": {"name": "ak70-10", "backdrive_torque_nm": 0.3}})
    assert custom.friction_nm == 0.3 and custom.actuator.peak_torque_nm == 24.8 and custom.name == "custom"
    assert actuator_by_name(" AK80-9 ") is AK80_9


def test_simulate_with_exo_option_records_the_spec(tmp_path, capsys):
    out = tmp_path / "ak70.mcap"
    args = ["simulate", "--person", "sagittal", "--exo", str(EXAMPLE), "--duration",
            "1", "--no-noise", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    meta = read_recording(out).metadata
    assert meta["exo_spec"]["name"] == "ak70-long-bar" and meta["exo_spec"]["actuator"]["name"] == "AK70-10"
    bad = tmp_path / "bad.toml"
    bad.write_text('[exo]\nthigh_mass_kg = "heavy"\n')
    assert main(["simulate", "--exo", str(bad), "--duration", "1", "--out", str(tmp_path / "b.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "thigh_mass_kg must be a number" in err[0]
    refused = [
        ["run", "--backend", f"replay:{out}", "--model", "zero", "--exo", str(EXAMPLE), "--duration", "1"],
        ["simulate", "--no-exo", "--exo", str(EXAMPLE), "--out", str(tmp_path / "n.mcap")],
    ]
    for argv in refused:
        assert main(argv) == 2, argv
        assert "--exo" in capsys.readouterr().err


# -- refused -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ({"waist_mass_kg": 0.0}, "waist_mass_kg must be in (0, 30] kg"),
        ({"thigh_mass_kg": float("nan")}, "thigh_mass_kg must be a finite number"),
        ({"thigh_com_below_axis_m": float("inf")}, "thigh_com_below_axis_m must be a finite number"),
        ({"thigh_inertia_com_kg_m2": [0.001, 0.0001, 0.01]}, "triangle inequality"),
        ({"thigh_inertia_com_kg_m2": [0.001, 0.001]}, "list of 3 numbers"),
        ({"thigh_inertia_axis_kg_m2": 0.001}, "must exceed m l²"),
        ({"thigh_inertia_axis_kg_m2": 0.01, "thigh_inertia_com_kg_m2": [1e-3, 1e-3, 1e-3]}, "not both"),
        ({"cuff_below_axis_m": 0.35}, "beyond the bar's end"),
        ({"bar_length_m": 2.0}, "bar_length_m must be in [0.05, 0.6] m"),
        ({"hip_range_rad": [0.2, 2.0]}, "extension stop"),
        ({"torque_limit_nm": 19.0}, "torque_limit_nm must be in (0, 18] N·m"),
        ({"actuator": "AK99-1"}, "known are AK80-9, AK70-10"),
        ({"actuator": {"peak_torque_nm": 10.0}}, "needs name"),
        ({"actuator": {"name": "AK70-10", "rated_torque_nm": -1.0}}, "rated_torque_nm must be a positive"),
        ({"actuator": {"name": "AK70-10", "kv": 100}}, "valid keys: name, peak_torque_nm"),
        ({"imu": {"pelvis": {"pos_m": [0, 0, 0]}}}, "valid keys: thigh_left, thigh_right, torso"),
        ({"imu": {"torso": {"euler_rad": [0.0, 4.0, 0.0]}}}, "euler_rad[1] must be in"),
        ({"waist_mass_kg": 0.5, "thigh_mass_kg": 0.2}, "less than its two"),
        ({"waist_mass_kg": True}, "waist_mass_kg must be a number"),
        ({"thigh_mas_kg": 1.0}, "unknown key(s) thigh_mas_kg in [exo]; valid keys: name, waist_mass_kg"),
    ],
)
def test_bad_specs_are_refused_with_one_line(table, needle):
    with pytest.raises(ConfigError) as info:
        ExoSpec.from_dict(table)
    message = str(info.value)
    assert needle in message and "\n" not in message, message


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[exo\n", "is not valid TOML"),
        ("[device]\nname = 'x'\n", "has no [exo] table"),
        ("[exo]\n[other]\n", "unknown key(s) other"),
        ("[exo]\nbar_length_m = nan\n", "bar_length_m must be a finite number"),
    ],
)
def test_bad_files_are_refused_with_one_line(tmp_path, text, needle):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        ExoSpec.from_toml(path)
    assert needle in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="no such exo spec"):
        ExoSpec.from_toml(tmp_path / "missing.toml")


def test_dataclasses_check_their_own_fields():
    with pytest.raises(ConfigError, match="imu pos_m"):
        ImuSite((0.0, 0.0, 0.9))
    with pytest.raises(ConfigError, match="no published rotor_inertia_kg_m2"):
        ExoSpec(actuator=ActuatorSpec("AK60-6", 9.0, 67.0, 3.0, 6.0, 0.38))
    with pytest.raises(ConfigError, match="torque_field_nm"):
        dataclasses.replace(AK70_10, torque_field_nm=20.0)
    assert ExoSpec(imu=ImuMounting()).imu == ExoSpec.paper().imu
    compiled = compile_scene(exo_model(ExoSpec.from_toml(EXAMPLE)))
    assert isinstance(compiled, mujoco.MjModel) and compiled.nu == 2
