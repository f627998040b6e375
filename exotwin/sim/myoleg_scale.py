"""Scaling MyoLeg to a subject, after OpenSim's scale tool (docs/references.md#opensim-scale).

Every body of MyoLeg belongs to one segment (`SEGMENTS`); each segment has one length factor s
(isotropic). The rules, applied to an uncompiled `mujoco.MjSpec`:

- Geometry of a body, in its own frame, times its segment's s: centre of mass, geom positions
  and sizes (wrapping surfaces included), mesh scale, site positions and sizes (muscle path
  points and wrapping side sites are sites), joint anchors, frames and cameras.
- Where a body sits in its parent (`body.pos`, the joint location in the parent) and the
  translations of its slide joints (range and the joint-coupling polynomials that drive them,
  the knee's and the patella's) are lengths in the parent's frame: times the parent's s.
- Masses: each body's mass times s³, then all of them times one factor k so that they add up to
  the subject's mass (OpenSim's "preserve mass distribution"). Inertias: times (mass ratio) x s².
- Muscles (`scale_muscles`, after a compile of the scaled geometry): lengthrange (from which
  MuJoCo's muscle derives its optimal fibre length L0 = (lr1 - lr0) / (range1 - range0)) and the
  tendon's rest length times the ratio of the musculotendon length after and before scaling in
  the home pose. Peak isometric forces are not scaled (as in OpenSim's scale tool).
- Passive force (`rajagopal_passive`, applied by `scale_muscles`): each muscle's passive
  force-length curve is the one fitted to Rajagopal et al.'s passive fibre force at the same joint
  angles (`RAJAGOPAL_PASSIVE`, docs/references.md#rajagopal-passive) where MuJoCo's conversion
  made it differ; the active curve is left as it is.

The default factors are uniform: s = H / H0 for every segment, with H0 the height whose Winter
leg length (`exotwin.gait.subject.LEG_LENGTH_PER_HEIGHT` x H0) is MyoLeg's own hip-joint-centre
height above the floor in its home pose. Per-segment factors (for example measured segment
lengths over MyoLeg's) replace the uniform one segment by segment.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from exotwin.errors import ConfigError, ModelError
from exotwin.gait.subject import POPULATION_BMI, POPULATION_HEIGHT_M, Subject

__all__ = [
    "FACTOR_RANGE",
    "KEPT_MYOLEG_PASSIVE",
    "RAJAGOPAL_PASSIVE",
    "SEGMENTS",
    "SUPPORTED_HEIGHT_M",
    "SUPPORTED_MASS_KG",
    "ScaleFactors",
    "check_supported",
    "rajagopal_passive",
    "scale_geometry",
    "scale_muscles",
    "segment_of",
]

SEGMENTS: tuple[str, ...] = (
    "pelvis", "torso", "thigh_left", "thigh_right", "shank_left", "shank_right", "foot_left", "foot_right",
)  # fmt: skip
"""The segments that carry one length factor each (left/right as in the rest of exotwin)."""

SUPPORTED_HEIGHT_M: tuple[float, float] = POPULATION_HEIGHT_M
"""Heights MyoLeg is scaled to, m: the population's (`exotwin.gait.subject.sample_subject`)."""
SUPPORTED_MASS_KG: tuple[float, float] = (
    round(POPULATION_BMI[0] * POPULATION_HEIGHT_M[0] ** 2, 1),
    round(POPULATION_BMI[1] * POPULATION_HEIGHT_M[1] ** 2, 1),
)
"""Body masses MyoLeg is scaled to, kg: the population's BMI range at its extreme heights."""
FACTOR_RANGE: tuple[float, float] = (0.7, 1.4)
"""Per-segment length factors accepted (beyond these the muscle paths are not a person's)."""

RAJAGOPAL_PASSIVE: Mapping[str, tuple[float, float, float]] = {
    "addbrev": (0.0275, 0.12, 21.1),
    "addlong": (0.0375, 0.4, 266.1),
    "addmagIsch": (0.0075, 0.03, 3.5),
    "bflh": (0.0325, 0.5, 862.3),
    "bfsh": (0.15, 0.625, 219.3),
    "edl": (0.0325, 0.15, 20.1),
    "ehl": (0.03, 0.25, 26),
    "fdl": (0.14, 0.115, 1.6),
    "fhl": (0.0825, 0.05, 1.6),
    "glmax1": (0.0675, 0.4, 362.4),
    "glmax2": (0.0725, 1.045, 3342),
    "glmax3": (-0.1875, 0.535, 3699.9),
    "glmed1": (0.0525, 0.055, 12.6),
    "glmed2": (0.0825, 0.4, 202.6),
    "glmed3": (0.0775, 0.53, 433.3),
    "glmin1": (0.0125, 0.035, 2.7),
    "glmin2": (0.02, 0.4, 120.3),
    "glmin3": (-0.1725, 0.465, 367.1),
    "grac": (0.095, 0.5, 88.9),
    "iliacus": (0.0775, 0.59, 612.6),
    "perbrev": (0.2525, 0.135, 2.6),
    "perlong": (0.095, 0.02, 1.4),
    "piri": (-0.1675, 0.27, 362.1),
    "psoas": (0.0375, 0.605, 1420.1),
    "recfem": (0.3275, 0.985, 22744.1),
    "sart": (0.025, 0.065, 3.4),
    "semimem": (-0.03, 0.415, 2000.7),
    "semiten": (0.0625, 1.445, 2337.9),
    "soleus": (0.075, 0.39, 1393),
    "tfl": (-0.1525, 0.19, 85),
    "tibant": (0.0525, 0.18, 59.9),
    "tibpost": (0.1125, 0.255, 46.1),
    "vasint": (0.11, 0.885, 8661.6),
    "vaslat": (0.155, 0.25, 1734.5),
    "vasmed": (0.135, 0.5, 1158.4),
}
"""Muscle (name without its side suffix) -> (shift, width, force_n) of MuJoCo's passive curve fitted
to Rajagopal et al.'s passive fibre force along the tendon (docs/references.md#rajagopal-passive):
F_P = force_n x phi((L + shift - 1) / width) with L MuJoCo's normalised length of the muscle
(`rajagopal_passive`). Shift and width are in MuJoCo's L0 of the muscle, so a muscle scaled with
its musculotendon length keeps them; force_n in N (peak forces are not scaled). Fitted by least
squares to Rajagopal2016.osim's passive force (OpenSim 4.6, each muscle equilibrated at
activation 0.01) at 404 poses of the right leg (hip flexion -20..45 deg, adduction and rotation
-10..10, knee 0..75, ankle -25..20, subtalar -10..10, mtp 0..30, and four standing poses);
docs/physiology.md gives the errors."""
KEPT_MYOLEG_PASSIVE: tuple[str, ...] = ("gaslat", "gasmed")
"""Muscles whose MyoLeg passive curve is kept: MyoLeg's gastrocnemius paths are longer than
Rajagopal's with the knee straight (by up to 0.06 L0 lateralis, 0.10 L0 medialis) and shorter with
it bent, so no curve of length alone follows Rajagopal's force at both, and the fit lies further
from it in the home pose (by 33 and 60 N) than MyoLeg's own curve (3 and 34 N). Three of the
adductor magnus's four parts (addmagDist, addmagMid, addmagProx) have no passive force in either
model over the poses and keep theirs too."""

_SIDES = {"l": "left", "r": "right"}
_PELVIS = {"Full Body", "myolegs_root", "pelvis"}
_THIGH, _SHANK, _FOOT = ("femur", "patella"), ("tibia",), ("talus", "calcn", "toes")


def segment_of(body: str, torso: frozenset[str]) -> str:
    """The segment of MyoLeg's body `body`.

    Args:
        body: the body's name in MyoLeg (e.g. 'femur_r').
        torso: the names of the torso scaffold's bodies (the subtree of 'sacrum').

    Raises:
        ModelError: the body belongs to no known segment (a MyoLeg of another layout).
    """
    if body in _PELVIS:
        return "pelvis"
    if body in torso:
        return "torso"
    stem, _, side = body.rpartition("_")
    if side in _SIDES:
        for names, seg in ((_THIGH, "thigh"), (_SHANK, "shank"), (_FOOT, "foot")):
            if stem in names:
                return f"{seg}_{_SIDES[side]}"
    raise ModelError(f"MyoLeg body {body!r} belongs to no segment of {SEGMENTS}; is myo-sim the pinned version?")


def check_supported(subject: Subject) -> None:
    """Refuse a subject outside the range MyoLeg is scaled to.

    Raises:
        ConfigError: height or mass outside `SUPPORTED_HEIGHT_M` / `SUPPORTED_MASS_KG`.
    """
    (h0, h1), (m0, m1) = SUPPORTED_HEIGHT_M, SUPPORTED_MASS_KG
    if not (h0 <= subject.height_m <= h1 and m0 <= subject.body_mass_kg <= m1):
        raise ConfigError(
            f"MyoLeg is scaled to heights {h0:.2f}..{h1:.2f} m and masses {m0:g}..{m1:g} kg (the population's range); "
            f"subject {subject.index} is {subject.height_m:g} m, {subject.body_mass_kg:g} kg"
        )


@dataclass(frozen=True)
class ScaleFactors:
    """Length factors per segment and the target mass.

    Attributes:
        length: segment (one of `SEGMENTS`) -> length factor s (scaled / MyoLeg), dimensionless.
        body_mass_kg: the scaled person's total mass, kg.
    """

    length: Mapping[str, float]
    body_mass_kg: float

    @classmethod
    def for_subject(
        cls, subject: Subject, nominal_height_m: float, segments: Mapping[str, float] | None = None
    ) -> ScaleFactors:
        """Uniform factors H / H0, with per-segment replacements.

        Args:
            subject: the person (height, mass).
            nominal_height_m: H0, MyoLeg's height by the project's leg-length rule, m.
            segments: segment -> length factor for the segments to scale on their own.

        Raises:
            ConfigError: the subject is outside the supported range, a segment is unknown or a
                factor is outside `FACTOR_RANGE`.
        """
        check_supported(subject)
        s = subject.height_m / nominal_height_m
        length = dict.fromkeys(SEGMENTS, s)
        lo, hi = FACTOR_RANGE
        for seg, f in (segments or {}).items():
            if seg not in length:
                raise ConfigError(f"unknown segment {seg!r}; segments are {', '.join(SEGMENTS)}")
            if not lo <= float(f) <= hi:
                raise ConfigError(f"length factor of {seg} {f!r} is outside {lo}..{hi}")
            length[seg] = float(f)
        return cls(length=length, body_mass_kg=subject.body_mass_kg)


@dataclass(frozen=True)
class Inertial:
    """One body's inertial in its own frame (MyoLeg's compiled values).

    Attributes:
        mass: kg.
        ipos: (3,) centre of mass, m.
        iquat: (4,) principal axes (w, x, y, z).
        inertia: (3,) principal moments, kg·m².
    """

    mass: float
    ipos: np.ndarray
    iquat: np.ndarray
    inertia: np.ndarray


def _triangle(inertia: np.ndarray) -> np.ndarray:
    """Principal moments with A + B >= C kept exactly after rounding (MyoLeg has bodies at the limit,
    which MuJoCo's balanceinertia would otherwise replace by their mean)."""
    a, b, c = (float(v) for v in inertia)
    return np.array([min(a, b + c), min(b, a + c), min(c, a + b)])


def _scale_of(spec: mujoco.MjSpec, factors: ScaleFactors) -> dict[str, float]:
    torso = frozenset(b.name for b in spec.body("sacrum").find_all(mujoco.mjtObj.mjOBJ_BODY)) | {"sacrum"}
    return {b.name: factors.length[segment_of(b.name, torso)] for b in spec.bodies if b.name != "world"}


def scale_geometry(spec: mujoco.MjSpec, factors: ScaleFactors, inertials: Mapping[str, Inertial]) -> dict[str, float]:
    """Scale MyoLeg's bodies, geoms, sites, joints and couplings in place (module docstring).

    Run it before anything else (the exoskeleton) is attached: every body must be MyoLeg's.

    Args:
        spec: MyoLeg as loaded (its inertials are replaced by explicit, scaled ones).
        factors: the segment factors and the target mass.
        inertials: body name -> MyoLeg's compiled inertial (bodies with mass only).

    Returns:
        body name -> the length factor applied to it.
    """
    scale = _scale_of(spec, factors)
    parent = {b.name: b.parent.name for b in spec.bodies if b.name != "world"}
    ps = {name: scale.get(parent[name], scale[name]) for name in scale}  # the root's parent is the world
    total = sum(i.mass * scale[n] ** 3 for n, i in inertials.items())
    k = factors.body_mass_kg / total
    for body in spec.bodies:
        name = body.name
        if name == "world":
            continue
        s = scale[name]
        body.pos = np.asarray(body.pos) * ps[name]
        nom = inertials.get(name)
        if nom is not None:
            ratio = s**3 * k
            body.explicitinertial = True
            body.mass = nom.mass * ratio
            body.ipos = nom.ipos * s
            body.iquat = nom.iquat
            body.inertia = _triangle(nom.inertia * ratio * s**2)
        for frame in body.frames:
            frame.pos = np.asarray(frame.pos) * s
        for cam in body.cameras:
            cam.pos = np.asarray(cam.pos) * s
    for geom in spec.geoms:
        if geom.parent.name == "world":
            continue
        s = scale[geom.parent.name]
        geom.mass = 0.0  # the bodies' inertials are explicit
        geom.pos = np.asarray(geom.pos) * s
        if not np.isnan(geom.fromto[0]):
            geom.fromto = np.asarray(geom.fromto) * s
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = spec.mesh(geom.meshname)
            mesh.scale = np.asarray(mesh.scale) * s
        else:
            geom.size = np.asarray(geom.size) * s
    for site in spec.sites:
        if site.parent.name != "world":
            s = scale[site.parent.name]
            site.pos = np.asarray(site.pos) * s
            site.size = np.asarray(site.size) * s
    for joint in spec.joints:
        name = joint.parent.name
        joint.pos = np.asarray(joint.pos) * scale[name]
        if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
            joint.range = np.asarray(joint.range) * ps[name]
    slide_body = {j.name: j.parent.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_SLIDE}
    for eq in spec.equalities:
        if eq.type != mujoco.mjtEq.mjEQ_JOINT:
            raise ModelError(f"MyoLeg equality {eq.name!r} is not a joint coupling: its scaling is not defined")
        if eq.name2 in slide_body:
            raise ModelError(f"MyoLeg equality {eq.name!r} is driven by a slide joint: its scaling is not defined")
        if eq.name1 in slide_body:  # y = sum a_i q^i with y a length: every coefficient is a length
            data = np.asarray(eq.data).copy()
            data[:5] *= ps[slide_body[eq.name1]]
            eq.data = data
    return scale


def scale_muscles(spec: mujoco.MjSpec, scaled_length: Mapping[str, float], nominal_length: Mapping[str, float]) -> None:
    """Scale each muscle's length parameters by its musculotendon length ratio, in place, then give
    the muscles Rajagopal's passive curves (`rajagopal_passive`; its shift and width are in L0, so
    they hold for any ratio).

    Args:
        spec: the spec after `scale_geometry`.
        scaled_length: tendon name -> its length in the home pose of the scaled geometry, m.
        nominal_length: tendon name -> its length in MyoLeg's home pose, m.
    """
    for act in spec.actuators:
        if act.gaintype != mujoco.mjtGain.mjGAIN_MUSCLE:
            continue
        tendon = act.target
        ratio = scaled_length[tendon] / nominal_length[tendon]
        act.lengthrange = np.asarray(act.lengthrange) * ratio
        ten = spec.tendon(tendon)
        if ten.springlength[0] >= 0:  # -1: MuJoCo takes the length in qpos0
            ten.springlength = np.asarray(ten.springlength) * ratio
    rajagopal_passive(spec)


def rajagopal_passive(spec: mujoco.MjSpec) -> list[str]:
    """Give each muscle of `RAJAGOPAL_PASSIVE` its fitted passive curve, in place (idempotent).

    MuJoCo's muscle bias (`mju_muscleBias`, docs/references.md#mujoco-muscle) reads its own
    parameters `biasprm`, which MyoLeg sets equal to `gainprm`: with L_b = biasprm[0] +
    (l - lengthrange[0]) / L0, L0 = (lengthrange[1] - lengthrange[0]) / (biasprm[1] - biasprm[0]),
    b = (1 + biasprm[5]) / 2 and x = (L_b - 1) / (b - 1), the passive force is
    F0 biasprm[7] x phi(x), phi = 0 (x <= 0), x^2 / 2 (x <= 1), x - 1/2 beyond, N. So
    biasprm[0:2] = gainprm[0:2] + shift (the same L0, L_b = L + shift), biasprm[5] = 1 + 2 width
    and biasprm[7] = force_n / F0 (F0 = gainprm[2]) give `RAJAGOPAL_PASSIVE`'s curve; `gainprm`
    (the active force-length-velocity curve) is not touched.

    Args:
        spec: MyoLeg's spec (scaled or not: shift and width are in the muscle's L0).

    Returns:
        The actuators changed.

    Raises:
        ModelError: a listed muscle's peak force is not explicit (gainprm[2] <= 0).
    """
    changed = []
    for act in spec.actuators:
        if act.gaintype != mujoco.mjtGain.mjGAIN_MUSCLE:
            continue
        stem = act.name.rpartition("_")[0]
        fit = RAJAGOPAL_PASSIVE.get(stem)
        if fit is None:
            continue
        shift, width, force_n = fit
        gain = np.asarray(act.gainprm, dtype=float)
        if not gain[2] > 0:
            raise ModelError(
                f"muscle {act.name!r} has no explicit peak force (gainprm[2] = {gain[2]:g}); is myo-sim the pinned version?"
            )
        bias = gain.copy()
        bias[0:2] = gain[0:2] + shift
        bias[5] = 1.0 + 2.0 * width
        bias[7] = force_n / gain[2]
        act.biasprm = bias
        changed.append(act.name)
    return changed
