"""Model tests in the Menagerie and dm_control manner."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

import exotwin.sim.twin as twin_module
from exotwin.errors import ModelError
from exotwin.gait import Subject, Terrain
from exotwin.sim import CouplingParams, Twin, TwinConfig, build_scene, compile_scene
from exotwin.sim.layout import CONTROL_SPEC, STATE_SPEC, TwinLayout, state_offset
from exotwin.sim.scene import MODELS_DIR, WINTER

EXO_SCENE = MODELS_DIR / "hip_exo" / "scene.xml"
TERRAINS = [Terrain(), Terrain("incline", np.deg2rad(5)), Terrain("stairs-up"), Terrain("stairs-down")]


@pytest.fixture(scope="module")
def exo_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(EXO_SCENE))


@pytest.mark.parametrize("folder", ["hip_exo", "human", "scenes"])
def test_model_folder_has_required_files(folder):
    d = MODELS_DIR / folder
    for name in ("README.md", "CHANGELOG.md"):
        assert (d / name).is_file(), f"models/{folder} lacks {name}"


def test_exo_inertia_about_motor_axis_is_the_papers_m(exo_model):
    d = mujoco.MjData(exo_model)
    d.qpos[:] = 0.0
    mujoco.mj_forward(exo_model, d)
    full = np.zeros((exo_model.nv, exo_model.nv))
    mujoco.mj_fullM(exo_model, d, full)  # MuJoCo 4 signature
    np.testing.assert_allclose(np.diag(full), [0.0156, 0.0156], atol=1e-7)
    assert abs(full[0, 1]) < 1e-12, "the two hips must be decoupled"


@pytest.mark.parametrize("q", [np.pi / 2, np.pi / 3, -0.4, 1.9])
def test_exo_gravity_torque_is_the_papers_g(exo_model, q):
    d = mujoco.MjData(exo_model)
    d.qpos[:] = [q, -q / 2]
    d.qvel[:] = 0.0
    mujoco.mj_forward(exo_model, d)
    # qfrc_bias = C qd + G(q) in M qdd + C qd + G = T; the paper's G(q) = 0.879 sin(q)
    np.testing.assert_allclose(d.qfrc_bias, 0.879 * np.sin([q, -q / 2]), atol=2e-5)


def test_exo_mass_limits_and_sensor_ranges(exo_model):
    m = exo_model
    assert m.body_subtreemass[m.body("waist").id] == pytest.approx(6.8, abs=1e-9)
    for name in ("hip_left", "hip_right"):
        np.testing.assert_allclose(m.actuator(name).ctrlrange, [-18, 18])
        assert m.joint(name).frictionloss[0] == pytest.approx(0.51)
        assert m.dof_armature[m.joint(name).dofadr[0]] == pytest.approx(1118e-7 * 81)
    for imu in ("imu_thigh_left", "imu_thigh_right", "imu_torso"):
        assert m.sensor(f"{imu}_accel").cutoff[0] == pytest.approx(16 * 9.80665, rel=1e-6)
        assert m.sensor(f"{imu}_gyro").cutoff[0] == pytest.approx(np.deg2rad(2000), rel=1e-6)


def test_flexion_is_positive_for_both_legs(exo_model):
    """A positive angle moves each cuff forward (+x), on both sides."""
    d = mujoco.MjData(exo_model)
    mujoco.mj_forward(exo_model, d)
    x0 = [d.site(f"cuff_{s}").xpos[0] for s in ("left", "right")]
    d.qpos[:] = [0.3, 0.3]
    mujoco.mj_forward(exo_model, d)
    for s, x in zip(("left", "right"), x0, strict=True):
        assert d.site(f"cuff_{s}").xpos[0] > x + 0.05, f"hip_{s}: flexion must move the cuff forward"


def test_imu_at_rest_reads_plus_g_on_its_up_axis(exo_model):
    d = mujoco.MjData(exo_model)
    mujoco.mj_forward(exo_model, d)
    for imu in ("imu_thigh_left", "imu_thigh_right", "imu_torso"):
        accel = d.sensor(f"{imu}_accel").data
        R = d.site(imu).xmat.reshape(3, 3)  # site frame -> world
        np.testing.assert_allclose(accel, R.T @ [0, 0, 9.81], atol=1e-9)
        assert np.linalg.norm(accel) == pytest.approx(9.81, abs=1e-9)
        assert accel[2] > 9.7, f"{imu}: its z axis points up at rest and must read about +g"
        np.testing.assert_allclose(d.sensor(f"{imu}_gyro").data, 0.0, atol=1e-12)


@pytest.mark.parametrize("terrain", TERRAINS, ids=str)
@pytest.mark.parametrize("exo", [True, False], ids=["exo", "no-exo"])
def test_every_scene_compiles_and_steps_without_warnings(terrain, exo):
    twin = Twin(TwinConfig(person="sagittal", terrain=terrain, exo=exo, duration_s=1.0))
    twin.reset()
    trace = twin.run_zero_torque(100)
    warnings = {mujoco.mjtWarning(i).name: int(twin.data.warning[i].number) for i in range(len(twin.data.warning))}
    assert not any(warnings.values()), f"scene {terrain} exo={exo} raised MuJoCo warnings {warnings}"
    assert np.all(np.isfinite(trace.human_angle_rad))


def test_every_named_element_exists():
    model = compile_scene(build_scene())
    names = {
        mujoco.mjtObj.mjOBJ_SITE: [f"human/hip_exo/imu_{n}" for n in ("thigh_left", "thigh_right", "torso")]
        + [f"human/hip_exo/cuff_{s}" for s in ("left", "right")]
        + [f"human/strap_{s}" for s in ("left", "right")],
        mujoco.mjtObj.mjOBJ_JOINT: [f"human/hip_exo/hip_{s}" for s in ("left", "right")]
        + [f"human/{j}_{s}" for j in ("hip", "knee", "ankle") for s in ("left", "right")],
        mujoco.mjtObj.mjOBJ_ACTUATOR: [f"human/hip_exo/hip_{s}" for s in ("left", "right")],
        mujoco.mjtObj.mjOBJ_TENDON: [f"human/cuff_{s}" for s in ("left", "right")],
    }
    for obj, wanted in names.items():
        for name in wanted:
            assert mujoco.mj_name2id(model, obj, name) >= 0, f"composed scene lacks {obj.name} {name!r}"


@pytest.mark.parametrize("mass,height", [(55.0, 1.58), (75.0, 1.75), (98.0, 1.92)])
def test_human_segments_follow_winter(mass, height):
    model = compile_scene(build_scene(Subject(body_mass_kg=mass, height_m=height), exo=False))
    torso = model.body("human/torso").id
    assert model.body_subtreemass[torso] == pytest.approx(mass, rel=1e-9)
    for side in ("left", "right"):
        thigh, shank = model.body(f"human/thigh_{side}"), model.body(f"human/shank_{side}")
        assert thigh.mass[0] == pytest.approx(WINTER["thigh"][0] * mass)
        assert shank.pos[2] == pytest.approx(-WINTER["thigh"][1] * height)  # knee at the thigh's length
        assert -thigh.ipos[2] == pytest.approx(WINTER["thigh"][2] * WINTER["thigh"][1] * height)
        i_com = thigh.inertia[0]
        assert i_com == pytest.approx(thigh.mass[0] * (WINTER["thigh"][3] * WINTER["thigh"][1] * height) ** 2)
    assert model.body(torso).pos[2] == pytest.approx(0.530 * height)


def test_cuff_couples_exo_and_human_hips():
    model = compile_scene(build_scene(coupling=CouplingParams(stiffness_nm_rad=150.0, damping_nms_rad=2.0)))
    for side in ("left", "right"):
        t = model.tendon(f"human/cuff_{side}").id
        assert model.tendon_stiffness[t] == 150.0 and model.tendon_damping[t] == 2.0
    with pytest.raises(Exception, match="misalignment"):
        CouplingParams(misalignment_x_m=0.5)


def test_scene_files_exist_for_each_terrain():
    for name in ("treadmill", "incline", "stairs"):
        assert (Path(MODELS_DIR) / "scenes" / f"{name}.xml").is_file()


def _scene_with_a_marker_first(*args, **kwargs):
    """The twin's scene with an extra body, joint and sensor ahead of everything else, so every
    qpos, dof, body and sensordata address of the person and the exoskeleton moves."""
    root = build_scene(*args, **kwargs)
    marker = root.worldbody.insert("body", 0, name="marker", pos=[0.0, 2.0, 1.0])
    slide = marker.add("joint", name="marker_slide", type="slide", axis=[0, 0, 1], damping=1.0)
    marker.add("geom", type="sphere", size=[0.05], mass=1.0)
    root.sensor.insert("jointpos", 0, name="marker_pos", joint=slide)
    return root


def test_twin_finds_its_elements_by_name_not_by_order(monkeypatch):
    plain = TwinLayout.from_model(compile_scene(build_scene()), exo=True)
    shifted = TwinLayout.from_model(compile_scene(_scene_with_a_marker_first()), exo=True)
    np.testing.assert_array_equal(shifted.plan_qpos, plain.plan_qpos + 1)
    np.testing.assert_array_equal(shifted.exo_dof, plain.exo_dof + 1)
    np.testing.assert_array_equal(shifted.feet, plain.feet + 1)
    np.testing.assert_array_equal(shifted.s_ideal, plain.s_ideal + 1)
    np.testing.assert_array_equal(shifted.exo_vel_in_state, plain.exo_vel_in_state + 2)  # after one more qpos
    cfg = TwinConfig(person="sagittal", duration_s=1.5)
    reference = Twin(cfg)
    reference.reset()
    expected = [reference.step(4.0, -2.0) for _ in range(120)]
    monkeypatch.setattr(twin_module, "build_scene", _scene_with_a_marker_first)
    moved = Twin(cfg)
    assert moved.model.nq == reference.model.nq + 1
    moved.reset()
    got = [moved.step(4.0, -2.0) for _ in range(120)]
    for field in ("human_angle_rad", "human_torque_nm", "motor_angle_rad", "accel_imu_m_s2", "body_pos_m"):
        np.testing.assert_allclose(
            [getattr(s, field) for s in got], [getattr(s, field) for s in expected], atol=1e-6, err_msg=field
        )


def test_a_missing_element_is_named():
    root = build_scene()
    root.find("sensor", "human/hip_exo/imu_torso_gyro").remove()
    model = compile_scene(root)
    with pytest.raises(ModelError, match=r"'treadmill' has no sensor 'human/hip_exo/imu_torso_gyro'"):
        TwinLayout.from_model(model, exo=True)
    with pytest.raises(ModelError, match=r"has no joint 'human/hip_exo/hip_left'"):
        TwinLayout.from_model(compile_scene(build_scene(exo=False)), exo=True)


def test_state_and_control_columns_follow_mujocos_layout():
    model = compile_scene(build_scene())
    data = mujoco.MjData(model)
    data.qvel[:] = np.arange(model.nv) + 100.0
    data.ctrl[:] = np.arange(model.nu) + 200.0
    data.xfrc_applied[:] = np.arange(6 * model.nbody).reshape(-1, 6) + 300.0
    state = np.zeros(mujoco.mj_stateSize(model, STATE_SPEC))
    control = np.zeros(mujoco.mj_stateSize(model, CONTROL_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    mujoco.mj_getState(model, data, control, CONTROL_SPEC)
    lay = TwinLayout.from_model(model, exo=True)
    np.testing.assert_array_equal(state[lay.exo_vel_in_state], data.qvel[lay.exo_dof])
    np.testing.assert_array_equal(control[lay.exo_act_in_control], data.ctrl[lay.exo_act])
    np.testing.assert_array_equal(control[lay.plan_act_in_control], data.ctrl[lay.plan_act])
    np.testing.assert_array_equal(control[lay.foot_wrench_in_control], data.xfrc_applied[lay.feet])
    with pytest.raises(ModelError, match="does not hold"):
        state_offset(model, STATE_SPEC, mujoco.mjtState.mjSTATE_CTRL)
