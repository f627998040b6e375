"""MyoLeg's passive muscle forces against Rajagopal et al.'s (exotwin.sim.myoleg_scale.rajagopal_passive).

The reference forces are Rajagopal2016.osim's passive fibre force along the tendon, computed with
OpenSim 4.6 (each muscle equilibrated at activation 0.01), right leg, every other coordinate at 0:
docs/references.md#rajagopal-passive. MyoLeg's own curve gives the biceps femoris short head
204 N with the knee straight, six times Rajagopal's 35 N.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from exotwin.gait.subject import Subject
from exotwin.sim.myoleg import build_person3d, load_myoleg
from exotwin.sim.myoleg_scale import KEPT_MYOLEG_PASSIVE, RAJAGOPAL_PASSIVE, rajagopal_passive

pytest.importorskip("myo_sim")

STANDING_DEG = {"hip_flexion": -0.4, "knee_angle": 0.5, "ankle_angle": 2.9}
"""The quiet-standing pose the reference was computed at (degrees; the rest 0)."""

# (muscle, pose in degrees, Rajagopal's passive force along the tendon in N)
RAJAGOPAL_N: tuple[tuple[str, dict[str, float], float], ...] = (
    ("bfsh", {"knee_angle": 0.0}, 34.8),
    ("bfsh", {"knee_angle": 0.5}, 34.3),
    ("bfsh", {"knee_angle": 3.0}, 31.6),
    ("bfsh", {"knee_angle": 5.0}, 29.5),
    ("bfsh", {"knee_angle": 10.0}, 24.8),
    ("psoas", {}, 32.9),
    ("psoas", STANDING_DEG, 33.4),
    ("iliacus", {}, 13.0),
    ("soleus", STANDING_DEG, 141.9),
)


def _pose(model: mujoco.MjModel, home: np.ndarray, angles_deg: dict[str, float], side: str) -> mujoco.MjData:
    """The home pose with `angles_deg` on one leg, the coupled coordinates on their polynomials."""
    d = mujoco.MjData(model)
    d.qpos[:] = home
    for joint, deg in angles_deg.items():
        d.qpos[model.joint(f"{joint}_{side}").qposadr[0]] = np.deg2rad(deg)
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or model.eq_obj2id[e] < 0:
            continue
        a2, a1 = model.jnt_qposadr[model.eq_obj2id[e]], model.jnt_qposadr[model.eq_obj1id[e]]
        x = d.qpos[a2] - model.qpos0[a2]
        d.qpos[a1] = model.qpos0[a1] + np.polyval(model.eq_data[e, :5][::-1], x)
    d.act[:] = 0.0
    mujoco.mj_fwdPosition(model, d)
    mujoco.mj_fwdVelocity(model, d)
    mujoco.mj_fwdActuation(model, d)
    return d


def _passive_n(model: mujoco.MjModel, home: np.ndarray, muscle: str, angles_deg: dict[str, float]) -> float:
    d = _pose(model, home, angles_deg, muscle[-1])
    return float(-d.actuator_force[model.actuator(muscle).id])


@pytest.fixture(scope="module")
def person():  # type: ignore[no-untyped-def]
    return build_person3d()


@pytest.mark.parametrize("side", ["l", "r"])
def test_passive_forces_are_rajagopals(person, side: str) -> None:  # type: ignore[no-untyped-def]
    for muscle, angles, ref in RAJAGOPAL_N:
        got = _passive_n(person.model, person.home, f"{muscle}_{side}", angles)
        tol = 0.15 if muscle == "soleus" else 0.10  # soleus: Rajagopal's compliant tendon, the twin's rigid one
        assert got == pytest.approx(ref, rel=tol), (muscle, angles)


def test_myolegs_own_curve_is_not() -> None:
    """The check can fail: MyoLeg as myo-sim ships it is far from the reference."""
    spec = load_myoleg()
    model = spec.compile()
    home = model.qpos0.copy()
    assert _passive_n(model, home, "bfsh_r", {"knee_angle": 0.0}) > 5 * 34.8
    assert _passive_n(model, home, "psoas_r", {}) > 3 * 32.9
    assert _passive_n(model, home, "soleus_r", STANDING_DEG) < 0.5 * 141.9
    assert set(rajagopal_passive(spec)) == {
        a.name for a in spec.actuators if a.name.rpartition("_")[0] in RAJAGOPAL_PASSIVE
    }
    model = spec.compile()
    assert _passive_n(model, home, "bfsh_r", {"knee_angle": 0.0}) == pytest.approx(34.8, rel=0.1)


def test_only_the_passive_curve_changes_and_twice_is_once(person) -> None:  # type: ignore[no-untyped-def]
    ours, theirs = person.model, load_myoleg().compile()
    for a in range(theirs.nu):
        name = theirs.actuator(a).name
        if theirs.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_MUSCLE:
            continue
        b = ours.actuator(name).id
        np.testing.assert_array_equal(ours.actuator_gainprm[b], theirs.actuator_gainprm[a])  # active curve
        stem = name.rpartition("_")[0]
        if stem in KEPT_MYOLEG_PASSIVE or stem not in RAJAGOPAL_PASSIVE:
            np.testing.assert_array_equal(ours.actuator_biasprm[b], theirs.actuator_biasprm[a])
        else:
            assert not np.array_equal(ours.actuator_biasprm[b], theirs.actuator_biasprm[a]), name
    spec = person.spec.copy()
    before = [np.array(a.biasprm) for a in spec.actuators]
    rajagopal_passive(spec)
    for a, b in zip(spec.actuators, before, strict=True):
        np.testing.assert_array_equal(np.array(a.biasprm), b)


def test_a_scaled_subject_keeps_the_forces(person) -> None:  # type: ignore[no-untyped-def]
    small = build_person3d(Subject(height_m=1.60, body_mass_kg=60.0))
    for muscle, angles, _ in RAJAGOPAL_N:
        ours = _passive_n(small.model, small.home, f"{muscle}_r", angles)
        assert ours == pytest.approx(_passive_n(person.model, person.home, f"{muscle}_r", angles), rel=0.02, abs=0.5)
