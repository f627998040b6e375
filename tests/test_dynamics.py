"""The exoskeleton model: two implementations agree, derivatives are exact, the MJCF is f(y, T)."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from exotwin.dynamics import INTEGRATORS, ExoParams, casadi_step, discrete_velocity_pole, step, step_with_jacobians
from exotwin.errors import ConfigError
from exotwin.sim.scene import MODELS_DIR


@pytest.fixture()
def states(rng):
    return rng.uniform([-0.5, -5.0], [1.8, 5.0], size=(64, 2)), rng.uniform(-15, 15, size=64)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_numpy_and_casadi_models_agree(states, integrator):
    y, T = states
    p = ExoParams(damping_nms_rad=0.05, t0_nm=0.2)
    F = casadi_step(p, 0.01, integrator)
    ours = step(p, y, T, 0.01, integrator)
    for i in range(0, 64, 2):
        yc = F(np.array([y[i, 0], y[i + 1, 0], y[i, 1], y[i + 1, 1]]), np.array([T[i], T[i + 1]])).full().ravel()
        np.testing.assert_allclose(yc, [ours[i, 0], ours[i + 1, 0], ours[i, 1], ours[i + 1, 1]], rtol=0, atol=1e-13)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_jacobians_match_casadi_and_finite_differences(states, integrator):
    y, T = states
    p = ExoParams()
    _, A, B = step_with_jacobians(p, y, T, 0.01, integrator)
    F = casadi_step(p, 0.01, integrator)
    yy, TT = ca.SX.sym("y", 4), ca.SX.sym("T", 2)
    J = ca.Function("J", [yy, TT], [ca.jacobian(F(yy, TT), ca.vertcat(yy, TT))])
    for i in range(4):
        Jc = J(np.array([y[i, 0], 0.0, y[i, 1], 0.0]), np.array([T[i], 0.0])).full()
        np.testing.assert_allclose(A[i], Jc[np.ix_([0, 2], [0, 2])], atol=1e-12)
        np.testing.assert_allclose(B[i], Jc[[0, 2], 4], atol=1e-12)
    eps = 1e-6
    for j in range(2):
        d = np.zeros(2)
        d[j] = eps
        fd = (step(p, y + d, T, 0.01, integrator) - step(p, y - d, T, 0.01, integrator)) / (2 * eps)
        np.testing.assert_allclose(A[..., :, j], fd, atol=1e-7)
    fd = (step(p, y, T + eps, 0.01, integrator) - step(p, y, T - eps, 0.01, integrator)) / (2 * eps)
    np.testing.assert_allclose(B, fd, atol=1e-7)


def test_velocity_poles_of_the_discretisations():
    p = ExoParams()
    exact = np.exp(-0.01 * 3.0 / 0.0156)
    assert discrete_velocity_pole(p, 0.01, "euler") == pytest.approx(1 - 0.01 * 3 / 0.0156)  # -0.92: rings
    assert discrete_velocity_pole(p, 0.01, "semi-implicit") == pytest.approx(0.0156 / (0.0156 + 0.03))
    assert discrete_velocity_pole(p, 0.01, "rk4", substeps=4) == pytest.approx(exact, abs=1e-3)
    assert discrete_velocity_pole(p, 0.01, "rk4") == pytest.approx(exact, abs=1e-2)  # default: 2 sub-steps


def test_gravity_sign_option_flips_the_gravity_term():
    y = np.array([[np.pi / 2, 0.0]])
    down = step(ExoParams(k1_nms_rad=0.0), y, np.zeros(1), 0.001, "euler")
    up = step(ExoParams(k1_nms_rad=0.0, gravity_sign=-1.0), y, np.zeros(1), 0.001, "euler")
    assert down[0, 1] == pytest.approx(-0.001 * 0.879 / 0.0156)  # restoring: pulls the bar back down
    assert up[0, 1] == pytest.approx(+0.001 * 0.879 / 0.0156)
    with pytest.raises(ConfigError, match="gravity_sign"):
        ExoParams(gravity_sign=0.5)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_c_kernel_model_equals_numpy(states, integrator):
    from exotwin.estimate import EstimatorConfig, ckernel

    assert ckernel.available(), "the C kernel must compile on a machine with gcc (the base image has one)"
    y, T = states
    p = ExoParams(damping_nms_rad=0.05, t0_nm=0.2)
    cfg = EstimatorConfig(params=p, integrator=integrator)
    yc, Ac, Bc = ckernel.step(cfg, 0.01, y, T)
    yn, An, Bn = step_with_jacobians(p, y, T, 0.01, integrator, cfg.substeps)
    np.testing.assert_allclose(yc, yn, rtol=0, atol=1e-13)
    np.testing.assert_allclose(Ac, An, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Bc, Bn, rtol=0, atol=1e-12)


def test_params_identified_from_the_mjcf():
    p = ExoParams.from_mjcf()
    assert p.inertia_kg_m2 == pytest.approx(0.0156, abs=1e-7)
    assert p.gravity_nm == pytest.approx(0.879, abs=1e-6)
    assert p.damping_nms_rad == pytest.approx(0.02) and p.friction_nm == pytest.approx(0.51)
    with pytest.raises(Exception, match="no joint"):
        ExoParams.from_mjcf(joint="elbow")


@pytest.mark.parametrize(
    "integrator,mj_integrator",
    [("semi-implicit", mujoco.mjtIntegrator.mjINT_EULER), ("rk4", mujoco.mjtIntegrator.mjINT_RK4)],
)
def test_the_mjcf_is_the_forward_model(rng, integrator, mj_integrator):
    """MuJoCo's step of the exoskeleton-only model equals ours (same integrator) to 1e-9."""
    model = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "hip_exo" / "scene.xml"))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS | mujoco.mjtDisableBit.mjDSBL_LIMIT
    model.opt.integrator = mj_integrator
    model.opt.timestep = 0.01
    data = mujoco.MjData(model)
    p = ExoParams.from_mjcf()
    for _ in range(100):
        q, v, T = rng.uniform(-0.5, 1.8, 2), rng.uniform(-5, 5, 2), rng.uniform(-18, 18, 2)
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, v, T
        mujoco.mj_step(model, data)
        ours = step(p, np.stack([q, v], axis=1), T, 0.01, integrator, substeps=1)
        np.testing.assert_allclose(ours[:, 0], data.qpos, atol=1e-9)
        np.testing.assert_allclose(ours[:, 1], data.qvel, atol=1e-9)
