"""The paper's Q2 in the twin: Assist on / Zero torque / No exo, and online accuracy.

Three conditions, as in the paper (Sec. V-C):

* ``assist``: the exoskeleton worn, the controller (TCN by default) in the loop;
* ``zero``: the exoskeleton worn, motors at zero torque (the data-collection condition);
* ``noexo``: the person alone.

The twin's human-effort measure is the torque its person model's hip servos produce to follow
the planned gait (`TwinSample.human_torque_nm`, PD + inverse-dynamics feedforward). It is a
joint-moment measure, not metabolic cost, heart rate or muscle activation: it sees the
exoskeleton's mass, inertia, friction and assistance at the hip, and nothing of muscle
co-contraction, tendon energy storage or the person adapting their gait (the planned kinematics
are the same in every condition, so only the moments change). Its changes say in which
direction, and roughly how much, the assistance offloads the hip; they do not predict
metabolic percentages.

Metrics per condition (both hips, strides after `skip_s`): RMS and peak human hip torque
(N·m), positive human hip work per stride (J, summed over both hips), the exoskeleton's
positive work on the person per stride (J), and the assistance torque RMS (N·m).

With muscles (`TwinConfig(person="myoleg", muscles=True)`, `exotwin.sim.muscle_twin`) the run
also carries the muscles tick by tick (`ConditionRun.muscles`: activations, gross and net
metabolic power in W/kg), and `physiology_metrics` measures them over the same strides: mean
gross and net metabolic rate, and per muscle group (`MUSCLE_GROUPS`) the peak and the mean
activation. The muscles are computed alongside the servo-driven motion (static optimisation
on the inverse dynamics less the exoskeleton's torque), so the person still does not adapt
their gait: the metabolic changes are upper bounds of the kind docs/physiology.md describes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from exotwin.backends.sim import SimBackend
from exotwin.control import AssistController, Policy, SafetyConfig, run_loop
from exotwin.errors import ConfigError
from exotwin.estimate import EstimatorConfig, estimate_labels
from exotwin.gait.analysis import heel_strikes
from exotwin.io import Recorder
from exotwin.sim import TwinConfig, TwinTrace, make_twin
from exotwin.sim.muscle_twin import MuscleTrace
from exotwin.sim.myoleg import SERVO_JOINTS
from exotwin.types import PERSON3D_HUMAN_JOINTS, FloatArray, Observation, TorqueCommand

__all__ = [
    "CONDITIONS",
    "MUSCLE_GROUPS",
    "ConditionRun",
    "effort_metrics",
    "hip_columns",
    "online_accuracy",
    "physiology_change",
    "physiology_metrics",
    "relative_change",
    "run_condition",
]

CONDITIONS = ("assist", "zero", "noexo")

MUSCLE_GROUPS: dict[str, tuple[str, ...]] = {
    "hip_flexors": ("iliacus", "psoas", "recfem", "sart", "tfl"),
    "hip_extensors": ("glmax1", "glmax2", "glmax3", "bflh", "semimem", "semiten"),
    "gluteus_maximus": ("glmax1", "glmax2", "glmax3"),
    "hamstrings": ("bflh", "semimem", "semiten"),
    "rectus_femoris": ("recfem",),
    "vasti": ("vasint", "vaslat", "vasmed"),
}
"""Muscle groups of the hip and thigh, by MyoLeg muscle name without the side suffix (`_l`,
`_r`): each group is measured on both legs. Hip flexors: iliacus, psoas, rectus femoris,
sartorius, tensor fasciae latae; hip extensors: the three gluteus maximus bundles and the
hamstrings that cross the hip (biceps femoris long head, semimembranosus, semitendinosus);
the vasti (intermedius, lateralis, medialis) are knee extensors only."""


@dataclass
class ConditionRun:
    """One condition's run: the twin's trace, the commands and the effort metrics."""

    condition: str
    trace: TwinTrace
    command_nm: FloatArray
    prediction_nm: FloatArray | None
    metrics: dict[str, float] = field(default_factory=dict)
    faults: list[dict[str, Any]] = field(default_factory=list)
    muscles: MuscleTrace | None = None
    """With muscles on: one row per trace tick (activations, gross_w_kg, net_w_kg); else None."""
    muscle_names: tuple[str, ...] = ()
    """The muscles' names, the columns of `muscles.activation`."""


def _strides(trace: TwinTrace, skip_s: float) -> np.ndarray:
    """The left heel strikes after `skip_s` (at least two: one whole stride)."""
    t = np.asarray(trace.time_s)
    ok = t >= t[0] + skip_s
    hs = heel_strikes(np.asarray(trace.phase)[:, 0])
    hs = hs[ok[hs]]
    if len(hs) < 2:
        raise ConfigError(f"fewer than 2 strides after {skip_s:g} s: simulate longer (at least ~{skip_s + 4:g} s)")
    return np.asarray(hs)


_MYOLEG_HIPS = [SERVO_JOINTS.index(PERSON3D_HUMAN_JOINTS[hip]) for hip in ("hip_left", "hip_right")]


def hip_columns(width: int, names: Sequence[str] | None = None) -> list[int]:
    """The left and right hip's columns in a trace's or recording's human_* arrays of `width`
    joints: by `names` when given (a recording's `human_joint_names`: hip_left / hip_right of
    the sagittal person, or the 3D person's same joints, `PERSON3D_HUMAN_JOINTS`), else by the
    width: the first two for the sagittal person (`exotwin.sim.trace.HUMAN_JOINTS`),
    hip_flexion_l and _r of `SERVO_JOINTS` for the 3D person; ConfigError for any other width
    or names without both hips."""
    if names is not None:
        found = [list(names).index(n) if n in names else list(names).index(PERSON3D_HUMAN_JOINTS[n])
                 for n in ("hip_left", "hip_right") if n in names or PERSON3D_HUMAN_JOINTS[n] in names]  # fmt: skip
        if len(found) != 2 or len(names) != width:
            raise ConfigError(f"joints {', '.join(names)} are not {width} joints with both hips of either person")
        return found
    if width == len(SERVO_JOINTS):
        return list(_MYOLEG_HIPS)
    if width == 4:
        return [0, 1]
    raise ConfigError(f"a trace with {width} human joints is neither person's (4 or {len(SERVO_JOINTS)})")


def effort_metrics(trace: TwinTrace, command_nm: FloatArray | None = None, skip_s: float = 4.0) -> dict[str, float]:
    """Human hip effort per stride from a twin trace (see the module docstring).

    Args:
        trace: a `TwinTrace` (human_torque_nm: (T, 4) with the hips first for the sagittal
            person, (T, 23) in `SERVO_JOINTS` order for the 3D person, whose hips are its
            hip_flexion_l, _r; human_velocity_rad_s alike; interaction_torque_nm (T, 2), phase
            (T, 2), time_s (T,)).
        command_nm: (T, 2) commanded torque, for the assistance RMS.
        skip_s: seconds ignored at the start (controller warm-up and soft start).

    Returns:
        dict with strides, hip_torque_rms_nm, hip_torque_peak_nm, hip_positive_work_j
        (per stride, both hips), exo_positive_work_j (per stride, on the person), assist_rms_nm.
    """
    t = np.asarray(trace.time_s)
    hs = _strides(trace, skip_s)
    a, b = hs[0], hs[-1]
    n_strides = len(hs) - 1
    dt = float(np.median(np.diff(t)))
    hips = hip_columns(np.asarray(trace.human_torque_nm).shape[1])
    tau = np.asarray(trace.human_torque_nm)[a:b][:, hips]
    omega = np.asarray(trace.human_velocity_rad_s)[a:b][:, hips]
    inter = np.asarray(trace.interaction_torque_nm)[a:b]
    power = tau * omega
    exo_power = inter * omega
    out = {
        "strides": float(n_strides),
        "hip_torque_rms_nm": float(np.sqrt(np.mean(tau**2))),
        "hip_torque_peak_nm": float(np.mean(np.max(np.abs(tau), axis=0))),
        "hip_positive_work_j": float(np.sum(np.maximum(power, 0.0)) * dt / n_strides),
        "exo_positive_work_j": float(np.sum(np.maximum(exo_power, 0.0)) * dt / n_strides),
        "assist_rms_nm": 0.0,
    }
    if command_nm is not None:
        out["assist_rms_nm"] = float(np.sqrt(np.mean(np.asarray(command_nm)[a:b] ** 2)))
    return out


def physiology_metrics(run: ConditionRun, skip_s: float = 4.0) -> dict[str, Any]:
    """The muscles of a run with muscles, over the whole strides after `skip_s` (the strides of
    `effort_metrics`).

    Per group of `MUSCLE_GROUPS` and leg, the group's activation at a tick is the mean of its
    muscles' activations; "peak" is its largest value in each stride, averaged over the strides
    and both legs; "mean" (the integrated activation) is its mean over time, averaged over both
    legs.

    Returns:
        dict with strides, metabolic_gross_w_kg and metabolic_net_w_kg (mean rates, W/kg of
        body mass) and activation: {group: {"peak": .., "mean": ..}} (0..1).

    Raises:
        ConfigError: the run has no muscles (`TwinConfig(person="myoleg", muscles=True)`), or
            fewer than two strides after `skip_s`.
    """
    mt = run.muscles
    if mt is None or not run.muscle_names:
        raise ConfigError('physiology metrics need a run with muscles: TwinConfig(person="myoleg", muscles=True)')
    if len(mt) != len(run.trace):
        raise ConfigError(f"the muscle trace has {len(mt)} ticks, the twin trace {len(run.trace)}")
    hs = _strides(run.trace, skip_s)
    a, b = int(hs[0]), int(hs[-1])
    names = list(run.muscle_names)
    groups: dict[str, dict[str, float]] = {}
    for group, members in MUSCLE_GROUPS.items():
        peaks, means = [], []
        for side in ("l", "r"):
            cols = [names.index(f"{m}_{side}") for m in members if f"{m}_{side}" in names]
            if not cols:
                continue
            act = np.asarray(mt.activation)[:, cols].mean(axis=1)
            peaks.append(np.mean([act[i:j].max() for i, j in itertools.pairwise(hs)]))
            means.append(act[a:b].mean())
        if peaks:
            groups[group] = {"peak": float(np.mean(peaks)), "mean": float(np.mean(means))}
    return {
        "strides": float(len(hs) - 1),
        "metabolic_gross_w_kg": float(np.mean(np.asarray(mt.gross_w_kg)[a:b])),
        "metabolic_net_w_kg": float(np.mean(np.asarray(mt.net_w_kg)[a:b])),
        "activation": groups,
    }


def physiology_change(value: dict[str, Any], baseline: dict[str, Any]) -> dict[str, Any]:
    """`relative_change` of every number of two `physiology_metrics` results (percent), strides
    left out: metabolic_gross_w_kg, metabolic_net_w_kg and activation {group: {peak, mean}}."""
    out: dict[str, Any] = {
        k: relative_change(value[k], baseline[k]) for k in ("metabolic_gross_w_kg", "metabolic_net_w_kg")
    }
    out["activation"] = {
        g: {k: relative_change(v[k], baseline["activation"][g][k]) for k in v}
        for g, v in value["activation"].items()
        if g in baseline["activation"]
    }
    return out


def relative_change(value: float, baseline: float) -> float:
    """(value - baseline) / |baseline| in percent (NaN for a zero baseline)."""
    return float("nan") if baseline == 0 else 100.0 * (value - baseline) / abs(baseline)


def run_condition(
    config: TwinConfig,
    condition: str,
    policy: Policy | None = None,
    safety: SafetyConfig | None = None,
    skip_s: float = 4.0,
    recorder: Recorder | None = None,
    gain: float = 1.0,
) -> ConditionRun:
    """Run one condition in the twin and measure it.

    Args:
        config: the `TwinConfig` (person, task, terrain, speeds, duration).
        condition: "assist", "zero" or "noexo".
        policy: the assist policy (`exotwin.control` policy); required for "assist".
        safety: `SafetyConfig` for "assist" (default limits).
        skip_s: warm-up excluded from the metrics, s.
        recorder: an optional `Recorder` for the assisted run.
        gain: the controller's assistance gain.
    """
    if condition not in CONDITIONS:
        raise ConfigError(f"condition must be one of {CONDITIONS}, got {condition!r}")
    ticks = round(config.duration_s * config.control_hz)
    if condition == "noexo" or condition == "zero":
        twin = make_twin(replace(config, exo=condition == "zero"))
        first = TwinTrace.from_samples([twin.reset()])
        m_first = getattr(twin, "muscle_trace", None)
        trace = TwinTrace.concatenate([first, twin.run_zero_torque(ticks)])
        command = np.zeros((len(trace), 2))
        run = ConditionRun(condition, trace, command, None)
        if config.muscles and m_first is not None:
            rest = twin.muscle_trace  # type: ignore[attr-defined]
            run.muscles = MuscleTrace.concatenate([m_first, rest]) if ticks > 0 else m_first
            run.muscle_names = tuple(twin.muscles.names)  # type: ignore[attr-defined]
    else:
        if policy is None:
            raise ConfigError("the assist condition needs a policy (a trained model)")
        backend = SimBackend(config)
        controller = AssistController(policy, safety, rate_hz=config.control_hz, gain=gain)
        samples = []
        commands: list[tuple[float, float]] = []
        preds: list[tuple[float, float]] = []
        muscles: list[MuscleTrace] = []

        def on_tick(i: int, obs: Observation, cmd: TorqueCommand) -> None:
            samples.append(backend.ground_truth)
            if config.muscles:
                mt = getattr(backend.twin, "muscle_trace", None)
                if mt is not None:
                    muscles.append(mt)
            commands.append((cmd.left_nm, cmd.right_nm))
            info = controller.last
            preds.append(info.raw_nm if info is not None else (math.nan, math.nan))

        report = run_loop(backend, controller, duration_s=ticks / config.control_hz, recorder=recorder, on_tick=on_tick)
        # on_tick sees the sample *before* the command acts; the command of tick k acts on k -> k+1
        trace = TwinTrace.from_samples(samples)
        run = ConditionRun(condition, trace, np.asarray(commands), np.asarray(preds), faults=report.faults)
        if muscles:
            run.muscles = MuscleTrace.concatenate(muscles)
            run.muscle_names = tuple(backend.muscle_names or ())
    run.metrics = effort_metrics(run.trace, run.command_nm, skip_s)
    return run


def online_accuracy(
    run: ConditionRun, estimator_config: EstimatorConfig | None = None, skip_s: float = 4.0
) -> dict[str, float]:
    """The paper's online protocol (Fig. 9): labels computed by Eq. 6 from the closed-loop
    run's own motor angles and velocities, against what the TCN predicted during the run.

    The policy's output at tick t predicts the label at t + 1 (T_p = 1).

    Returns:
        r2, rmse_nm, n (targets scored).
    """
    if run.prediction_nm is None:
        raise ConfigError("online accuracy needs an assisted run (predictions)")
    tr = run.trace
    res = estimate_labels(tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s, estimator_config, progress=False)
    labels = np.full((len(tr), 2), np.nan)
    idx = np.searchsorted(tr.time_s, res.time_s)
    labels[idx] = res.torque_nm
    target = labels[1:]
    pred = run.prediction_nm[:-1]
    ok = (
        (tr.time_s[:-1] >= tr.time_s[0] + skip_s)
        & np.all(np.isfinite(target), axis=1)
        & np.all(np.isfinite(pred), axis=1)
    )
    y, p = target[ok], pred[ok]
    ss_res = float(np.sum((y - p) ** 2))
    ss_tot = float(np.sum((y - y.mean(axis=0)) ** 2))
    return {"r2": 1.0 - ss_res / ss_tot, "rmse_nm": math.sqrt(ss_res / y.size), "n": int(ok.sum())}
