"""Regression checks of a controller against simulated gait cycles: `exotwin regress`.

Before powering the motors after retraining a model or editing the controller, a lab wants to
know whether the assistance it will give has changed. The standard suite: level walking at 0.6,
1.0 and 1.4 m/s, a 5-degree incline, stairs up, and a stop (1.0 m/s, then standing), each 12 s,
generated reproducibly by the twin with the default person (MyoLeg; `person="sagittal"` /
`--person sagittal` for the planar one) (seeded; cached as MCAP under ~/.cache/exotwin or
$EXOTWIN_CACHE, per person). Each case runs open loop (the recorded observations replayed through the
controller) and closed loop (the controller driving the twin).

A profile per case and loop: the command against gait phase (50 bins, both legs pooled, each
against its own phase), its peak (99th percentile of |command|), the phases where the mean
profile crosses zero, the safety faults, and for the stop the time from the legs stopping to
zero torque. `compare` checks a profile against a baseline with stated tolerances
(`Tolerances`); `exotwin regress MODEL` prints a pass/fail table and writes a figure of what
moved, `--update` accepts the new behaviour as the baseline. A baseline records the person
whose cycles it was measured on (one without the field: the sagittal person, the only one
before it existed) and is compared only with that person's cycles.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from exotwin import __version__
from exotwin.errors import ConfigError
from exotwin.gait.analysis import phase_binned
from exotwin.io import gait_phase
from exotwin.io.atomic import atomic_output, write_text_atomic
from exotwin.sim.config import DEFAULT_PERSON, PERSONS

if TYPE_CHECKING:
    from exotwin.jobs.executor import Executor

__all__ = [
    "CASES",
    "Profile",
    "Tolerances",
    "baseline_path",
    "check_baseline_person",
    "compare",
    "profile_policy",
    "suite_paths",
]

CASES: dict[str, tuple[str, str]] = {
    "level-0.6": ("level", "0:0.6"),
    "level-1.0": ("level", "0:1.0"),
    "level-1.4": ("level", "0:1.4"),
    "incline-5": ("incline:5", "0:1.0"),
    "stairs-up": ("stairs-up", "0:0.8"),
    "stop": ("level", "0:1.0,6:0"),
}
DURATION_S = 12.0
SUITE_VERSION = 2  # bump when the twin changes what the suite's recordings contain
SKIP_S = 4.0  # controller warm-up and soft start
BINS = 50


@dataclass(frozen=True)
class Tolerances:
    """What counts as "unchanged".

    Attributes:
        profile_rel: RMS difference of the phase profile, relative to the baseline's peak.
        profile_abs_nm: ... or at most this many N·m, whichever is larger.
        peak_rel: relative change of the peak command.
        zero_crossing_phase: shift of each zero crossing, fraction of the cycle.
        stop_decay_s: the assistance must be gone this soon after the legs stop.
    """

    profile_rel: float = 0.10
    profile_abs_nm: float = 0.02
    peak_rel: float = 0.10
    zero_crossing_phase: float = 0.03
    stop_decay_s: float = 0.35


@dataclass
class Profile:
    """One case's behaviour (JSON-serialisable)."""

    case: str
    loop: str
    phase_mean_nm: list[float]
    peak_nm: float
    zero_crossings: list[float]
    faults: list[str] = field(default_factory=list)
    stop_decay_s: float | None = None

    @property
    def key(self) -> str:
        return f"{self.case}/{self.loop}"


def _check_person(person: str) -> str:
    if person not in PERSONS:
        raise ConfigError(f"unknown person {person!r}: choose one of {', '.join(PERSONS)}")
    return person


def _cache_dir(person: str = DEFAULT_PERSON) -> Path:
    root = Path(os.environ.get("EXOTWIN_CACHE", Path.home() / ".cache" / "exotwin"))
    key: list[Any] = [CASES, DURATION_S, SUITE_VERSION, __version__]
    if person != "sagittal":  # the sagittal suite keeps the folder it had before persons
        key.append(person)
    digest = hashlib.sha256(json.dumps(key).encode()).hexdigest()[:10]
    return root / f"regress_suite_{digest}"


def _case_config(name: str, person: str) -> Any:
    from exotwin.gait import SpeedSchedule, Terrain
    from exotwin.sim import TwinConfig

    terrain, schedule = CASES[name]
    return TwinConfig(terrain=Terrain.parse(terrain), schedule=SpeedSchedule.parse(schedule), duration_s=DURATION_S,
                      seed=0, person=person)  # fmt: skip


def _simulate_case(name: str, person: str = DEFAULT_PERSON) -> bytes:
    """One case of the suite with `person`, simulated in a worker: the recording's bytes."""
    import tempfile

    from exotwin.jobs.simulate import simulate

    with tempfile.TemporaryDirectory(prefix="exotwin-regress-") as tmp:
        path = Path(tmp) / f"{name}.mcap"
        simulate(_case_config(name, person), path, progress=False)
        return path.read_bytes()


def _simulate_task(task: tuple[str, str]) -> bytes:
    """`_simulate_case` of a (case, person) task (an executor's function of one task)."""
    return _simulate_case(*task)


def suite_paths(executor: Executor | None = None, person: str = DEFAULT_PERSON) -> dict[str, Path]:
    """The suite's recordings (simulated on first use, then cached), by case name.

    Args:
        executor: where missing cases are simulated (default: in this process).
        person: whose gait cycles (one of `exotwin.sim.config.PERSONS`; default MyoLeg).
    """
    from exotwin.jobs.executor import LocalExecutor

    d = _cache_dir(_check_person(person))
    d.mkdir(parents=True, exist_ok=True)
    out = {name: d / f"{name}.mcap" for name in CASES}
    missing = [(name, person) for name, p in out.items() if not p.is_file()]
    if missing:
        ex = LocalExecutor(1) if executor is None else executor
        try:
            for (name, _), data in ex.map(_simulate_task, missing, kind="regress-suite", progress=False,
                                          sim_s=lambda _: DURATION_S):  # fmt: skip
                with atomic_output(out[name], "wb") as f:
                    f.write(data)
        finally:
            if executor is None:
                ex.close()
    return out


def _zero_crossings(mean: np.ndarray) -> list[float]:
    m = np.asarray(mean)
    ok = np.isfinite(m)
    c = (np.arange(BINS) + 0.5) / BINS
    out = []
    for i in range(BINS - 1):
        if ok[i] and ok[i + 1] and np.sign(m[i]) != np.sign(m[i + 1]) and m[i] != 0:
            out.append(float(c[i] + (c[i + 1] - c[i]) * m[i] / (m[i] - m[i + 1])))
    return out


def _profile(case: str, loop: str, t: np.ndarray, phase: np.ndarray, cmd: np.ndarray, hip_v: np.ndarray,
             faults: list[str]) -> Profile:  # fmt: skip
    keep = t >= t[0] + SKIP_S
    if case == "stop":
        keep &= t < 6.0  # the walking part of the stop case
    ph = np.concatenate([phase[keep, 0], phase[keep, 1]])
    v = np.concatenate([cmd[keep, 0], cmd[keep, 1]])
    _, mean, _ = phase_binned(ph, v, BINS)
    prof = Profile(
        case, loop, [float(x) for x in mean], float(np.percentile(np.abs(cmd[keep]), 99)), _zero_crossings(mean), faults
    )
    if case == "stop":
        moving = np.abs(hip_v).max(axis=1) > 0.3
        still = float(t[np.flatnonzero(moving)[-1] + 1]) if moving.any() else math.nan
        nz = np.flatnonzero(np.abs(cmd).max(axis=1) > 1e-9)
        last = int(nz[-1]) if len(nz) else -1  # -1: never assisted
        zero_at = still if last < 0 else (float(t[last + 1]) if last + 1 < len(t) else math.inf)
        prof.stop_decay_s = max(0.0, zero_at - still)
    return prof


def profile_policy(
    model: Any,
    safety: Any = None,
    gain: float = 1.0,
    closed_loop: bool = True,
    executor: Executor | None = None,
    suite: str | os.PathLike[str] | None = None,
    person: str = DEFAULT_PERSON,
) -> list[Profile]:
    """Run the suite through a controller with `model` (folder, .onnx, "zero", or a Policy object).

    `executor` simulates the suite's recordings when they are not cached yet (default: in this
    process); the controller runs here. `suite`: a folder of the lab's own recordings to replay
    open loop instead of the standard gait cycles (one case per file, by its name; the gait phase
    is estimated from the hip signals where a recording has no truth). `person`: whose gait
    cycles the standard suite and the closed-loop runs use (`exotwin.sim.config.PERSONS`).
    """
    from exotwin.backends.replay import ReplayBackend
    from exotwin.control import AssistController, load_policy, run_loop
    from exotwin.io import read_recording
    from exotwin.jobs.conditions import run_condition

    _check_person(person)

    def policy() -> Any:
        return load_policy(model) if isinstance(model, (str, os.PathLike)) else model

    if suite is not None:
        if closed_loop:
            raise ConfigError("a suite of your own recordings runs open loop only (there is no twin to close it)")
        files = sorted(p for p in Path(suite).rglob("*.mcap") if not p.name.endswith((".partial.mcap", ".tmp.mcap")))
        if not files:
            raise ConfigError(f"no .mcap recordings under {suite}: give a folder of your recordings")
        cases = {p.stem: p for p in files}
    else:
        cases = suite_paths(executor, person)
    profiles = []
    for case, path in cases.items():
        rec = read_recording(path)
        backend = ReplayBackend(path)
        ctl = AssistController(policy(), safety, rate_hz=1.0 / backend.control_period_s, gain=gain)
        report = run_loop(backend, ctl, duration_s=(len(rec) - 1) / rec.rate_hz)
        cmd = backend.commands_array
        n = len(cmd)
        phase, _ = gait_phase(rec)  # the twin's truth; estimated from the hip signals for a lab's recording
        if phase is None or rec.motor_velocity_rad_s is None:
            raise ConfigError(f"{rec.path} has no hip signals to profile against gait phase")
        profiles.append(_profile(case, "open", rec.time_s[:n], phase[:n], cmd, rec.motor_velocity_rad_s[:n],
                                 [f["code"] for f in report.faults]))  # fmt: skip
        if closed_loop:
            run = run_condition(_case_config(case, person), "assist", policy(), safety, skip_s=0.0, gain=gain)
            tr = run.trace
            profiles.append(_profile(case, "closed", tr.time_s, tr.phase, run.command_nm, tr.motor_velocity_rad_s,
                                     [f["code"] for f in run.faults]))  # fmt: skip
    return profiles


def compare(new: Profile, base: Profile, tol: Tolerances | None = None) -> list[str]:
    """What moved beyond tolerance (empty: unchanged)."""
    tol = tol or Tolerances()
    problems = []
    a, b = np.asarray(new.phase_mean_nm), np.asarray(base.phase_mean_nm)
    ok = np.isfinite(a) & np.isfinite(b)
    rms = float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2))) if ok.any() else math.inf
    allowed = max(tol.profile_rel * base.peak_nm, tol.profile_abs_nm)
    if rms > allowed:
        problems.append(f"profile moved {rms:.3f} N·m RMS (allowed {allowed:.3f})")
    if base.peak_nm > tol.profile_abs_nm and abs(new.peak_nm - base.peak_nm) > tol.peak_rel * base.peak_nm:
        problems.append(f"peak {base.peak_nm:.3f} -> {new.peak_nm:.3f} N·m")
    if len(new.zero_crossings) != len(base.zero_crossings):
        problems.append(f"{len(base.zero_crossings)} -> {len(new.zero_crossings)} zero crossings per cycle")
    else:
        for x, y in zip(new.zero_crossings, base.zero_crossings, strict=True):
            if abs(x - y) > tol.zero_crossing_phase:
                problems.append(f"zero crossing at {100 * y:.0f} % moved to {100 * x:.0f} %")
    if sorted(new.faults) != sorted(base.faults):
        problems.append(f"safety events {base.faults} -> {new.faults}")
    if new.stop_decay_s is not None and new.stop_decay_s > tol.stop_decay_s:
        problems.append(f"assistance lasted {new.stop_decay_s:.2f} s after the stop (allowed {tol.stop_decay_s:g} s)")
    return problems


def baseline_path(folder: Path) -> Path:
    """The baseline file in `folder`: folder/regress_baseline.json."""
    return Path(folder) / "regress_baseline.json"


def save_baseline(profiles: list[Profile], folder: Path, model: str, person: str | None = DEFAULT_PERSON) -> Path:
    """Write `profiles` as folder/regress_baseline.json, with the person whose standard gait
    cycles they were measured on (None: a lab's own recordings, no person). An existing baseline
    is replaced (`exotwin regress --update` refuses one without `--force` before any work)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = baseline_path(folder)
    head: dict[str, Any] = {"exotwin_version": __version__, "model": str(model)}
    if person is not None:
        head["person"] = person
    write_text_atomic(path, json.dumps({**head, "profiles": [asdict(p) for p in profiles]}, indent=1))
    return path


def check_baseline_person(folder: Path, person: str) -> None:
    """Check that the baseline in `folder` was measured on `person`'s gait cycles (a baseline
    without the field: the sagittal person's).

    Raises:
        ConfigError: it was measured on another person's (naming the flag that matches it).
    """
    path = baseline_path(folder)
    if not path.is_file():
        return
    try:
        held = json.loads(path.read_text()).get("person", "sagittal")
    except (ValueError, AttributeError):
        return  # load_baseline names the broken file
    if held != person:
        raise ConfigError(
            f"the baseline in {folder} was measured on the {held} person's gait cycles, not the {person} person's: "
            f"run with --person {held}, or record a new one with --update --force"
        )


def load_baseline(folder: Path) -> dict[str, Profile]:
    path = baseline_path(folder)
    if not path.is_file():
        raise ConfigError(f"no baseline in {folder}: run `exotwin regress MODEL --update` once to record one")
    data = json.loads(path.read_text())
    return {p.key: p for p in (Profile(**d) for d in data["profiles"])}


def figure(results: list[tuple[Profile, Profile | None, list[str]]], path: Path) -> Path:
    """Baseline vs new profile for every case (failing ones titled in red)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    cols = 4
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.6 * rows), squeeze=False)
    x = 100 * (np.arange(BINS) + 0.5) / BINS
    for ax, (new, base, problems) in zip(axes.flat, results, strict=False):
        if base is not None:
            ax.plot(x, base.phase_mean_nm, color="0.5", lw=2, label="baseline")
        ax.plot(x, new.phase_mean_nm, color="C3" if problems else "C0", lw=1.2, label="now")
        ax.axhline(0, color="0.8", lw=0.8)
        ax.set_title(new.key, color="C3" if problems else "k", fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_ylabel("command, N·m")
    fig.supxlabel("gait phase, %", fontsize=9)
    fig.tight_layout()
    with atomic_output(path, "wb") as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)
    return path
