"""The sliding-window estimator (paper Eq. 6): optimality, fast == reference, chunking,
the paper's qualitative claims, bad inputs."""

import os

import numpy as np
import pytest

from exotwin.dynamics import INTEGRATORS, ExoParams
from exotwin.errors import ConfigError, ConvergenceError
from exotwin.estimate import EstimatorConfig, estimate_labels
from exotwin.estimate.fast import solve_windows, window_cost
from exotwin.estimate.reference import ReferenceSolver


def _windows(trace, L, n, start=200):
    refs = []
    for j in range(2):
        y = np.stack([trace.motor_angle_rad[start:, j], trace.motor_velocity_rad_s[start:, j]], axis=1)
        refs.append(np.lib.stride_tricks.sliding_window_view(y, (L + 1, 2))[:n, 0])
    return np.concatenate(refs)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_fast_equals_reference_to_1e9(walks, integrator):
    cfg = EstimatorConfig(integrator=integrator, window=15)
    tr = walks[1.4]
    n = 60
    q, qd = tr.motor_angle_rad[200 : 200 + n + 15], tr.motor_velocity_rad_s[200 : 200 + n + 15]
    ref = ReferenceSolver(cfg, 0.01).solve_series(q, qd)
    for engine in ("c", "numpy"):
        fast = estimate_labels(tr.time_s[200 : 200 + n + 15], q, qd, cfg, engine=engine)
        assert fast.engine == engine
        assert np.max(np.abs(fast.torque_nm - ref)) <= 1e-9, engine
    assert np.max(np.abs(ref)) > 0.1  # a real signal, not zeros


@pytest.mark.parametrize("speed", [0.6, 1.0])
def test_fast_equals_reference_on_other_trajectories(walks, speed):
    cfg = EstimatorConfig(window=25, params=ExoParams(gravity_sign=-1.0))
    tr = walks[speed]
    q, qd = tr.motor_angle_rad[300:385], tr.motor_velocity_rad_s[300:385]
    ref = ReferenceSolver(cfg, 0.01).solve_series(q, qd)
    for engine in ("c", "numpy"):
        fast = estimate_labels(tr.time_s[300:385], q, qd, cfg, engine=engine).torque_nm
        assert np.max(np.abs(fast - ref)) <= 1e-9, engine


def test_reference_solution_satisfies_kkt_and_fd_gradient(walks):
    """At the reference optimum the gradient of Eq. 6 vanishes; CasADi's gradient agrees with
    finite differences of the independent numpy objective."""
    cfg = EstimatorConfig(window=12)
    tr = walks[1.0]
    rs = ReferenceSolver(cfg, 0.01)
    ref = _windows(tr, 12, 1, start=321)
    p = rs.pack(ref[0], ref[1])
    T, stats = rs.solve_window(p)
    assert stats["success"]
    x = T.reshape(-1, order="F")
    grad = rs.gradient(x, p).full().ravel()
    assert np.max(np.abs(grad)) < 1e-9, "KKT: stationarity at the optimum"
    rng = np.random.default_rng(5)
    x1 = x + rng.normal(0, 0.3, x.shape)
    g1 = rs.gradient(x1, p).full().ravel()

    def numpy_cost(xv):
        Tm = xv.reshape(2, 12, order="F")
        return float(window_cost(cfg, 0.01, ref, Tm).sum())

    eps = 1e-6
    fd = np.array([(numpy_cost(x1 + eps * e) - numpy_cost(x1 - eps * e)) / (2 * eps) for e in np.eye(x.size)])
    np.testing.assert_allclose(g1, fd, rtol=1e-6, atol=1e-6)
    assert float(rs.objective(x, p)) == pytest.approx(numpy_cost(x), rel=1e-12)


def test_fast_solver_converges_and_lowers_the_cost(walks):
    cfg = EstimatorConfig()
    ref = _windows(walks[1.4], 25, 200)
    T, info = solve_windows(cfg, 0.01, ref)
    assert info.converged and info.iterations < 20
    T0 = np.zeros_like(T)
    assert np.all(window_cost(cfg, 0.01, ref, T) < window_cost(cfg, 0.01, ref, T0))
    rng = np.random.default_rng(0)
    for _ in range(3):  # no nearby point is better
        assert np.all(window_cost(cfg, 0.01, ref, T + rng.normal(0, 1e-3, T.shape)) >= window_cost(cfg, 0.01, ref, T))


def test_labels_do_not_depend_on_batching_or_chunking(walks):
    tr = walks[1.0]
    t, q, qd = tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s
    # each window is solved on its own; only the last bits of numpy's vectorised sin/cos can
    # differ between batch layouts, so "the same" means to 1e-12 N·m
    whole = estimate_labels(t, q, qd, batch=4096, engine="numpy")
    small = estimate_labels(t, q, qd, batch=37, engine="numpy")
    np.testing.assert_allclose(whole.torque_nm, small.torque_nm, rtol=0, atol=1e-12)
    c = estimate_labels(t, q, qd, engine="c")  # warm-started, stopped on a predicted step: same optimum to 1e-10
    np.testing.assert_allclose(c.torque_nm, whole.torque_nm, rtol=0, atol=1e-10)
    L = 25
    cut = 400
    for engine, tol in (("numpy", 1e-12), ("c", 1e-10)):
        first = estimate_labels(t[: cut + L], q[: cut + L], qd[: cut + L], engine=engine)
        second = estimate_labels(t[cut:], q[cut:], qd[cut:], engine=engine)
        joined = np.concatenate([first.torque_nm, second.torque_nm])
        np.testing.assert_allclose(joined, whole.torque_nm, rtol=0, atol=tol, err_msg=engine)
    assert len(whole.time_s) == len(t) - L and whole.time_s[0] == t[0]


def test_paper_claims_on_level_walking(walks):
    """Labels cross zero near the hip angle's extrema; peak |label| grows with speed (Fig. 4)."""
    peaks = []
    for v in (0.6, 1.0, 1.4):
        tr = walks[v]
        res = estimate_labels(tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s)
        lab = res.torque_nm[:, 1]
        keep = tr.time_s[: len(lab)] >= 2.0
        peaks.append(np.percentile(np.abs(lab[keep]), 99))
        qd = tr.motor_velocity_rad_s[: len(lab), 1]
        extrema = np.flatnonzero(keep[1:] & (np.sign(qd[1:]) != np.sign(qd[:-1])))
        crossings = np.flatnonzero(keep[1:] & (np.sign(lab[1:]) != np.sign(lab[:-1])))
        assert len(extrema) >= 4
        # each extremum of the angle has a zero crossing of the label within 0.12 s
        gaps = np.array([np.min(np.abs(crossings - e)) for e in extrema]) * 0.01
        assert np.median(gaps) <= 0.12, f"{v} m/s: label zero crossings are {gaps} s from the angle's extrema"
        assert np.sign(lab[keep]).std() > 0.5  # it changes sign through the cycle
    assert peaks[0] < peaks[1] < peaks[2], f"peak |label| must grow with speed, got {peaks}"


def test_missing_velocities_are_derived(walks):
    tr = walks[1.0]
    with_v = estimate_labels(tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s)
    derived = estimate_labels(tr.time_s, tr.motor_angle_rad)
    assert np.corrcoef(with_v.torque_nm[:, 0], derived.torque_nm[:, 0])[0, 1] > 0.9


def test_bad_inputs_get_clear_errors_or_documented_repairs(walks):
    tr = walks[1.0]
    t, q, qd = tr.time_s[:300], tr.motor_angle_rad[:300], tr.motor_velocity_rad_s[:300]
    with pytest.raises(ConfigError, match="look like degrees"):
        estimate_labels(t, np.rad2deg(q), qd)
    with pytest.raises(ConfigError, match="shorter than one window"):
        estimate_labels(t[:20], q[:20], qd[:20])
    dup_t = np.insert(t, 100, t[100])
    dup_q = np.insert(q, 100, q[100], axis=0)
    with pytest.raises(ConfigError, match="duplicate timestamps"):
        estimate_labels(dup_t, dup_q)
    repaired = estimate_labels(dup_t, dup_q, repair=True)
    np.testing.assert_allclose(repaired.torque_nm, estimate_labels(t, q).torque_nm, rtol=0, atol=1e-12)
    jitter = t + np.random.default_rng(1).uniform(-0.002, 0.002, t.shape)
    jitter[0], jitter[-1] = t[0], t[-1]
    with pytest.raises(ConfigError, match="not uniform"):
        estimate_labels(jitter, q, qd)
    resampled = estimate_labels(jitter, q, qd, repair=True)
    assert resampled.dt_s == pytest.approx(0.01, rel=0.05) and len(resampled.torque_nm) > 200
    gap = q.copy()
    gap[150:160] = np.nan
    split = estimate_labels(t, gap, qd)
    assert len(split.torque_nm) == (150 - 25) + (300 - 160 - 25)
    assert not np.any(np.isnan(split.torque_nm))
    with pytest.raises(ConfigError, match="backwards"):
        estimate_labels(t[::-1], q, qd)
    with pytest.raises(ConfigError, match=r"\(N, 2\)"):
        estimate_labels(t, q[:, 0], qd)
    with pytest.raises(ConfigError, match="window"):
        EstimatorConfig(window=0)
    with pytest.raises(ConfigError, match="ca must be > 0"):
        EstimatorConfig(ca=0.0)
    with pytest.raises(ConfigError, match="unknown integrator"):
        EstimatorConfig(integrator="leapfrog")
    # explicit Euler with M / (C + K1) below half the step: velocity pole 1 - 10 = -9
    stiff = ExoParams(inertia_kg_m2=0.003)
    with pytest.raises(ConfigError, match=r"euler discretisation .* unstable .* pole is -9.*rk4 --substeps 4"):
        estimate_labels(t, q, qd, EstimatorConfig(integrator="euler", params=stiff))
    # RK4 at 5 ms sub-steps is unstable too (M / K1 = 1 ms); 4 sub-steps of 2.5 ms are not
    with pytest.raises(ConfigError, match=r"rk4 discretisation .* --substeps 4 or more"):
        estimate_labels(t, q, qd, EstimatorConfig(params=stiff))
    for cfg in (EstimatorConfig(params=stiff, substeps=4), EstimatorConfig(params=stiff, integrator="semi-implicit")):
        assert np.all(np.isfinite(estimate_labels(t, q, qd, cfg).torque_nm))


def test_pure_numpy_path_works_without_a_c_compiler(tmp_path):
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from exotwin.estimate import ckernel, estimate_labels\n"
        "assert not ckernel.available()\n"
        "t = np.arange(200) * 0.01\n"
        "q = 0.3 * np.stack([np.sin(2 * t), np.cos(2 * t)], axis=1)\n"
        "r = estimate_labels(t, q)\n"
        "assert r.engine == 'numpy' and r.torque_nm.shape == (175, 2)\n"
        "print('ok')\n"
    )
    env = {"EXOTWIN_NO_C": "1", "PATH": "/nonexistent", "HOME": str(tmp_path), "EXOTWIN_CACHE": str(tmp_path / "c")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_mujoco_backed_transition(walks):
    """The MJCF as f: without friction it is the paper's model (to its discretisation); with the
    AK80-9's back-drive friction the labels move."""
    from exotwin.dynamics import ExoParams, step_with_jacobians
    from exotwin.estimate.mujoco_f import MujocoTransition

    f = MujocoTransition(0.01, friction=False)
    rng = np.random.default_rng(3)
    y, T = rng.uniform([-0.5, -4], [1.5, 4], (6, 2)), rng.uniform(-5, 5, 6)
    y_mj, _, B = f(y, T)
    p = ExoParams.from_mjcf(k1_nms_rad=3.0)
    yy = y.copy()
    for _ in range(10):  # MuJoCo's Euler = our semi-implicit, ten 1 ms steps
        yy = step_with_jacobians(p, yy, T, 0.001, "semi-implicit")[0]
    np.testing.assert_allclose(y_mj, yy, atol=1e-12)
    eps = 1e-5
    fd = (f(y, T + eps, False)[0] - f(y, T - eps, False)[0]) / (2 * eps)
    np.testing.assert_allclose(B, fd, atol=1e-6)

    tr = walks[1.0]
    sl = slice(300, 340)
    t, q, qd = tr.time_s[sl], tr.motor_angle_rad[sl], tr.motor_velocity_rad_s[sl]
    cfg = EstimatorConfig(window=10, params=ExoParams(damping_nms_rad=0.02))
    smooth = estimate_labels(t, q, qd, cfg, transition=MujocoTransition(0.01, friction=False), tol_nm=1e-6, max_iter=30)
    assert smooth.engine == "numpy"
    model = estimate_labels(t, q, qd, replace_integrator(cfg))
    rel = np.sqrt(np.mean((smooth.torque_nm - model.torque_nm) ** 2) / np.mean(model.torque_nm**2))
    assert rel < 0.03, f"friction-free MJCF labels must match the simple model's, rel. RMS {rel:.3f}"
    with pytest.raises(ConvergenceError, match="did not converge in 2"):  # never silently
        estimate_labels(t[:13], q[:13], qd[:13], cfg, transition=MujocoTransition(0.01, friction=True), tol_nm=1e-4,
                        max_iter=2)  # fmt: skip
    with pytest.warns(UserWarning, match="not converged in 8"):
        rough = estimate_labels(t, q, qd, cfg, transition=MujocoTransition(0.01, friction=True), tol_nm=1e-4,
                                max_iter=8, allow_unconverged=True)  # fmt: skip
    moved = np.sqrt(np.mean((rough.torque_nm - model.torque_nm) ** 2) / np.mean(model.torque_nm**2))
    assert moved > 2 * rel


def replace_integrator(cfg):
    from dataclasses import replace

    return replace(cfg, integrator="rk4", substeps=8)


def _numpy_labels(t, q, qd, cfg):
    return estimate_labels(t, q, qd, cfg, engine="numpy").torque_nm


@pytest.mark.parametrize("n_windows", [1, 2, 3, 5, 9, 17])
def test_c_kernel_lanes_on_short_series(walks, n_windows):
    """The C kernel splits a series into one chunk per SIMD lane and hip; series with fewer
    windows than lanes (some lanes idle) give the numpy solver's labels."""
    cfg = EstimatorConfig(window=10)
    tr = walks[1.4]
    sl = slice(250, 250 + n_windows + 10)
    t, q, qd = tr.time_s[sl], tr.motor_angle_rad[sl], tr.motor_velocity_rad_s[sl]
    c = estimate_labels(t, q, qd, cfg, engine="c").torque_nm
    assert c.shape == (n_windows, 2)
    np.testing.assert_allclose(c, _numpy_labels(t, q, qd, cfg), rtol=0, atol=1e-10)


@pytest.mark.parametrize("fast_speed", [30.0, 300.0])
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_c_kernel_fast_sin_and_libm_fallback_agree_with_numpy(integrator, fast_speed):
    """The C rollout carries sin/cos by angle addition with short series for increments below
    0.12 rad, longer ones below 0.2 rad, and redoes a rollout with libm above (at RK4's 5 ms
    sub-step: 24 and 40 rad/s): a swing at 30 rad/s takes the longer series with RK4 (libm with
    Euler's 10 ms), one at 300 rad/s libm (where the series would be off by 1e-4); all give
    numpy's labels."""
    cfg = EstimatorConfig(window=12, integrator=integrator)
    t = np.arange(160) * 0.01
    speed = np.where(t < 0.8, 3.0, fast_speed)  # slow, then far beyond a hip's speed
    q = np.stack([0.4 * np.sin(speed * t / 0.4), 0.3 * np.cos(speed * t / 0.3)], axis=1)
    qd = np.stack([speed * np.cos(speed * t / 0.4), -speed * np.sin(speed * t / 0.3)], axis=1)
    c = estimate_labels(t, q, qd, cfg, engine="c", repair=False).torque_nm
    ref = _numpy_labels(t, q, qd, cfg)
    assert np.max(np.abs(ref)) > 1.0
    np.testing.assert_allclose(c, ref, rtol=1e-12, atol=1e-9)


def test_c_kernel_model_at_high_speed_equals_numpy():
    from exotwin.dynamics import step_with_jacobians
    from exotwin.estimate import ckernel

    rng = np.random.default_rng(8)
    y = rng.uniform([-3.0, -90.0], [3.0, 90.0], size=(37, 2))  # 37: not a multiple of any lane count
    T = rng.uniform(-15, 15, size=37)
    for integrator in INTEGRATORS:
        cfg = EstimatorConfig(integrator=integrator)
        yc, Ac, Bc = ckernel.step(cfg, 0.01, y, T)
        yn, An, Bn = step_with_jacobians(cfg.params, y, T, 0.01, integrator, cfg.substeps)
        np.testing.assert_allclose(yc, yn, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(Ac, An, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Bc, Bn, rtol=1e-12, atol=1e-12)


def test_labels_do_not_depend_on_the_simd_width(walks, tmp_path):
    """The kernel built for 2 lanes (what a machine without AVX gets) gives the labels of the
    native build (8 lanes with AVX-512, 4 with AVX2) to the solver's tolerance."""
    import subprocess
    import sys

    tr = walks[1.0]
    np.savez(tmp_path / "in.npz", t=tr.time_s, q=tr.motor_angle_rad, qd=tr.motor_velocity_rad_s)
    code = (
        "import numpy as np\n"
        "from exotwin.estimate import ckernel, estimate_labels\n"
        f"d = np.load({str(tmp_path / 'in.npz')!r})\n"
        "r = estimate_labels(d['t'], d['q'], d['qd'], engine='c')\n"
        f"np.save({str(tmp_path / 'out.npy')!r}, r.torque_nm)\n"
        "print(ckernel.lanes())\n"
    )
    env = {**os.environ, "EXOTWIN_CFLAGS": "-DEXO_W=2", "EXOTWIN_CACHE": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "2"
    native = estimate_labels(tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s, engine="c").torque_nm
    np.testing.assert_allclose(np.load(tmp_path / "out.npy"), native, rtol=0, atol=1e-10)


def test_c_engine_blocks_do_not_change_labels(walks, monkeypatch):
    """Long logs go to the C kernel in blocks (so the progress bar moves); block edges start
    cold, which must not change the labels beyond the solver's tolerance."""
    from exotwin.estimate import api

    tr = walks[1.4]
    t, q, qd = tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s
    whole = estimate_labels(t, q, qd, engine="c")
    monkeypatch.setattr(api, "C_BLOCK", 37)
    blocks = estimate_labels(t, q, qd, engine="c")
    assert blocks.windows == whole.windows == len(t) - 25
    np.testing.assert_allclose(blocks.torque_nm, whole.torque_nm, rtol=0, atol=1e-10)


def test_c_kernel_equals_numpy_on_random_problems():
    """Property check over the settings space: random smooth two-hip trajectories, windows,
    weights, integrators, model parameters and gravity signs; the C kernel (warm-started SIMD
    lanes, Taylor sin/cos, tail-keeping warm start) gives the numpy solver's labels."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=40, deadline=None, derandomize=True)
    @given(
        seed=st.integers(0, 2**31 - 1),
        L=st.integers(1, 40),
        integrator=st.sampled_from(INTEGRATORS),
        substeps=st.integers(1, 4),
        sign=st.sampled_from([1.0, -1.0]),
        cq=st.floats(0.0, 100.0),
        cv=st.floats(0.0, 10.0),
        cp=st.floats(0.0, 100.0),
        ca=st.floats(0.01, 10.0),
        inertia=st.floats(0.005, 0.05),
        k1=st.floats(0.0, 6.0),
        t0=st.floats(-1.0, 1.0),
    )
    def check(seed, L, integrator, substeps, sign, cq, cv, cp, ca, inertia, k1, t0):
        rng = np.random.default_rng(seed)
        n = L + int(rng.integers(1, 60))
        t = np.arange(n) * 0.01
        f = rng.uniform(0.5, 2.0, 2)
        amp = rng.uniform(0.1, 0.8, 2)
        phase = rng.uniform(0, 2 * np.pi, 2)
        q = amp * np.sin(2 * np.pi * f * t[:, None] + phase) + rng.normal(0, 0.002, (n, 2))
        qd = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t[:, None] + phase) + rng.normal(0, 0.05, (n, 2))
        params = ExoParams(inertia_kg_m2=inertia, k1_nms_rad=k1, t0_nm=t0, gravity_sign=sign)
        cfg = EstimatorConfig(window=L, integrator=integrator, substeps=substeps, cq=cq, cv=cv, cp=cp, ca=ca,
                              params=params)  # fmt: skip
        try:
            c = estimate_labels(t, q, qd, cfg, engine="c").torque_nm
        except ConfigError as exc:  # an unstable discretisation is refused, by both engines
            assert "unstable" in str(exc)
            with pytest.raises(ConfigError, match="unstable"):
                _numpy_labels(t, q, qd, cfg)
            return
        ref = _numpy_labels(t, q, qd, cfg)
        scale = max(1.0, float(np.max(np.abs(ref))))
        np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9 * scale)

    check()


@pytest.mark.parametrize(
    ("status", "perturb", "ok"),
    [
        ("Search_Direction_Becomes_Too_Small", 0.0, True),  # IPOPT at double precision's limit
        ("Search_Direction_Becomes_Too_Small", 1e-3, False),  # the same status away from the optimum
        ("Maximum_Iterations_Exceeded", 0.0, False),
    ],
)
def test_reference_solver_accepts_only_a_vanishing_gradient(walks, monkeypatch, status, perturb, ok):
    from exotwin.errors import ConvergenceError

    cfg = EstimatorConfig(window=10)
    tr = walks[1.0]
    q, qd = tr.motor_angle_rad[300:315], tr.motor_velocity_rad_s[300:315]
    rs = ReferenceSolver(cfg, 0.01)
    truth = rs.solve_series(q, qd)
    real = rs.solve_window

    def ended_early(p, x0=None):
        T, stats = real(p, x0)
        return T + perturb, {**stats, "success": False, "return_status": status}

    monkeypatch.setattr(rs, "solve_window", ended_early)
    if ok:
        np.testing.assert_array_equal(rs.solve_series(q, qd), truth)
    else:
        with pytest.raises(ConvergenceError, match=f"IPOPT failed on window 0: {status}"):
            rs.solve_series(q, qd)
