"""Datasets for the predictor: a simulated population, labelled, on disk; and its arrays.

`build_dataset(out, subjects, minutes, tasks, seed, jobs)` (the `exotwin dataset` command)
simulates every subject x task with the motors at zero torque (the paper's collection
condition), labels every recording with the estimator (Eq. 6) and writes labelled MCAP files
plus `index.json`. Re-running with the same arguments reuses what is there.

`load_sequences(dir)` reads any folder of labelled recordings (simulated, or real MCAP from a
hardware run after `exotwin estimate`) into per-recording arrays: features (N, 20) in
FEATURE_NAMES order and targets a_t = label at t + T_p (paper Sec. IV-A, T_p = 1).
Splits are by subject (leave-subjects-out), never by time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from exotwin.errors import ConfigError, RecordingError
from exotwin.types import FEATURE_NAMES, N_FEATURES

__all__ = ["TASKS", "Normaliser", "Sequence", "build_dataset", "load_sequences", "split_by_subject"]

FloatArray = npt.NDArray[np.float64]
T_P = 1

# name -> (task, terrain, schedule); schedules in m/s, times scaled to the duration
TASKS: dict[str, tuple[str, str, str]] = {
    "walk-0.6": ("walk", "level", "0:0.6"),
    "walk-1.0": ("walk", "level", "0:1.0"),
    "walk-1.4": ("walk", "level", "0:1.4"),
    "incline-5": ("walk", "incline:5", "0:1.0"),
    "decline-5": ("walk", "incline:-5", "0:1.0"),
    "stairs-up": ("walk", "stairs-up", "0:0.8"),
    "stairs-down": ("walk", "stairs-down", "0:0.8"),
    "run-2.5": ("run", "level", "0:2.5"),
    "sit-to-stand": ("sit-to-stand", "level", "0:0"),
    "speed-changes": ("walk", "level", "0:0.8,0.25:1.4,0.5:0,0.65:1.0"),
}
DEFAULT_TASKS = ("walk-0.6", "walk-1.0", "walk-1.4", "incline-5", "stairs-up", "speed-changes")


def _schedule(text: str, duration_s: float) -> str:
    """Scale a schedule whose times are fractions of the run to seconds."""
    parts = []
    for item in text.split(","):
        t, v = item.split(":")
        parts.append(f"{float(t) * duration_s:g}:{v}")
    return ",".join(parts)


@dataclass(frozen=True)
class _Job:
    out: str
    subject: int
    task: str
    duration_s: float
    seed: int
    controller: str | None = None
    gain: float = 0.0


def _run_job(job: _Job) -> dict[str, Any]:
    from exotwin.estimate import estimate_labels
    from exotwin.gait import SpeedSchedule, Terrain, sample_subject
    from exotwin.io import Recorder
    from exotwin.io.mcap_io import TOPICS
    from exotwin.sim import TwinConfig
    from exotwin.simulate import simulate

    task, terrain, schedule = TASKS[job.task]
    cfg = TwinConfig(
        subject=sample_subject(job.subject, job.seed),
        task=task,
        terrain=Terrain.parse(terrain),
        schedule=SpeedSchedule.parse(_schedule(schedule, job.duration_s)),
        duration_s=job.duration_s,
        seed=job.seed * 1000 + job.subject,
    )
    if job.controller is None:
        trace = simulate(cfg, None, progress=False)
        command = np.zeros((len(trace), 2))
    else:  # assisted collection: the controller in the loop (the distribution it will meet online)
        from exotwin.closed_loop import run_condition
        from exotwin.control import load_policy

        run = run_condition(cfg, "assist", load_policy(job.controller), gain=job.gain, skip_s=0.0)
        trace, command = run.trace, run.command_nm
    labels = estimate_labels(trace.time_s, trace.motor_angle_rad, trace.motor_velocity_rad_s)
    path = Path(job.out)
    tmp = path.with_suffix(".tmp.mcap")
    meta = {**cfg.to_dict(), "dataset_task": job.task, "labelled": True, "controller": job.controller, "gain": job.gain}
    with Recorder(tmp, meta, topics=tuple(TOPICS)) as rec:
        rec.write_twin(trace, command)
        for stamp, lab in zip(np.round(labels.time_s * 1e9).astype(np.int64).tolist(), labels.torque_nm, strict=True):
            rec.write_joints("/exo/torque_label", stamp, effort=lab)
    os.replace(tmp, path)
    return {
        "file": path.name,
        "subject": job.subject,
        "task": job.task,
        "mean_speed_m_s": float(np.mean(trace.speed_m_s)),
        "duration_s": job.duration_s,
        "samples": len(trace),
        "body_mass_kg": cfg.subject.body_mass_kg,
        "height_m": cfg.subject.height_m,
        "controller": job.controller,
        "gain": job.gain,
    }


def build_dataset(
    out: str | os.PathLike[str],
    subjects: int = 8,
    minutes: float = 1.0,
    tasks: tuple[str, ...] = DEFAULT_TASKS,
    seed: int = 0,
    jobs: int = 1,
    progress: bool | None = None,
    controller: str | None = None,
    gain_range: tuple[float, float] = (0.0, 4.0),
    subject_ids: tuple[int, ...] | None = None,
) -> dict[str, Any]:
    """Simulate, label and write a population; returns the index (also `out/index.json`).

    Args:
        out: dataset folder.
        subjects: subjects 1 .. N of the population with this seed.
        minutes: minutes per subject and task.
        tasks: names in TASKS.
        seed: population and noise seed.
        jobs: worker processes.
        progress: progress bar (None: only on a terminal).
        controller: None (motors at zero torque, the paper's collection condition) or a model
            folder / streaming .onnx to run in the loop while collecting, with a gain drawn
            uniformly from `gain_range` per recording: data from the distribution the model
            meets online (the mitigation of the paper's distribution shift, docs/learn.md).
        subject_ids: which subjects (default 1 .. subjects); e.g. only the training subjects.
    """
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        raise ConfigError(f"unknown task(s) {', '.join(unknown)}; known: {', '.join(TASKS)}")
    if subjects < 1 or not minutes > 0 or jobs < 1:
        raise ConfigError("need subjects >= 1, minutes > 0 and jobs >= 1")
    root = Path(out)
    (root / "recordings").mkdir(parents=True, exist_ok=True)
    ids = tuple(range(1, subjects + 1)) if subject_ids is None else tuple(int(i) for i in subject_ids)
    if controller is not None and not gain_range[0] <= gain_range[1]:
        raise ConfigError(f"gain_range must be (low, high) with low <= high, got {gain_range}")
    spec: dict[str, Any] = {"subjects": subjects, "minutes": minutes, "tasks": list(tasks), "seed": seed}
    if controller is not None or subject_ids is not None:
        spec.update(controller=controller, gain_range=list(gain_range), subject_ids=list(ids))
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:12]
    index_path = root / "index.json"
    done: dict[str, dict[str, Any]] = {}
    if index_path.exists():
        old = json.loads(index_path.read_text())
        if old.get("spec_digest") == digest:
            done = {e["file"]: e for e in old["recordings"] if (root / "recordings" / e["file"]).exists()}
    gains = np.random.default_rng([seed, 7]).uniform(gain_range[0], gain_range[1], size=(max(ids) + 1, len(tasks)))
    work = [
        _Job(
            str(root / "recordings" / f"s{s:03d}_{t}.mcap"),
            s,
            t,
            60.0 * minutes,
            seed,
            controller,
            float(gains[s, k]) if controller is not None else 0.0,
        )
        for s in ids
        for k, t in enumerate(tasks)
    ]
    todo = [j for j in work if Path(j.out).name not in done]
    entries = dict(done)
    with tqdm(
        total=len(work), initial=len(work) - len(todo), unit="rec", disable=(None if progress is None else not progress)
    ) as bar:
        if jobs == 1:
            for j in todo:
                e = _run_job(j)
                entries[e["file"]] = e
                bar.update(1)
        else:
            # spawn, not fork: a parent that already ran torch (OpenMP threads) deadlocks forked children
            with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
                for e in pool.map(_run_job, todo):
                    entries[e["file"]] = e
                    bar.update(1)
    index = {
        "spec": spec,
        "spec_digest": digest,
        "feature_names": list(FEATURE_NAMES),
        "t_p": T_P,
        "recordings": [entries[Path(j.out).name] for j in work],
    }
    index_path.write_text(json.dumps(index, indent=2))
    return index


@dataclass(frozen=True)
class Sequence:
    """One labelled recording as training arrays.

    Attributes:
        features: (N, 20) float32, FEATURE_NAMES order (not normalised).
        targets: (N, 2) float32: target a_t = label at t + T_p; NaN where no label exists.
        subject, task: from the recording's metadata (-1 / '' when absent).
        speed_m_s: (N,) treadmill speed when known (else NaN).
    """

    features: npt.NDArray[np.float32]
    targets: npt.NDArray[np.float32]
    subject: int
    task: str
    speed_m_s: FloatArray
    file: str

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """Rows with finite features and targets."""
        return np.all(np.isfinite(self.features), axis=1) & np.all(np.isfinite(self.targets), axis=1)


def load_sequences(folder: str | os.PathLike[str]) -> list[Sequence]:
    """Every labelled recording under `folder` (recursively), in file-name order.

    Raises:
        RecordingError: no recordings, or a recording without labels or IMU features.
    """
    from exotwin.io import read_recording

    files = sorted(Path(folder).rglob("*.mcap"))
    files = [f for f in files if not f.name.endswith(".tmp.mcap")]
    if not files:
        raise RecordingError(f"no .mcap recordings under {folder}; build one with `exotwin dataset --out {folder}`")
    out = []
    for f in files:
        rec = read_recording(f)
        if rec.label_nm is None:
            raise RecordingError(
                f"{f} has no /exo/torque_label: label it first with `exotwin estimate {f} --out LABELLED.mcap`"
            )
        if rec.features is None:
            raise RecordingError(f"{f} lacks the IMU topics, so it has no 20-feature input")
        targets = np.full_like(rec.label_nm, np.nan)
        targets[:-T_P] = rec.label_nm[T_P:]
        meta = rec.metadata
        subject = int(meta.get("subject", {}).get("index", -1))
        speed = np.full(len(rec), np.nan)
        if "schedule" in meta:
            from exotwin.gait import SpeedSchedule

            with contextlib.suppress(ConfigError):  # a schedule this version cannot parse: speed unknown
                speed = SpeedSchedule.parse(meta["schedule"]).speed(rec.time_s)
        out.append(
            Sequence(
                rec.features.astype(np.float32),
                targets.astype(np.float32),
                subject,
                str(meta.get("dataset_task", meta.get("task", ""))),
                speed,
                f.name,
            )
        )
    return out


def split_by_subject(
    seqs: list[Sequence], holdout: tuple[int, ...] | None = None
) -> tuple[list[Sequence], list[Sequence]]:
    """(train, test) by subject. Default holdout: the last fifth of the subjects (at least one)."""
    subjects = sorted({s.subject for s in seqs})
    if holdout is None:
        k = max(1, len(subjects) // 5)
        holdout = tuple(subjects[-k:])
    missing = [h for h in holdout if h not in subjects]
    if missing:
        raise ConfigError(f"hold-out subjects {missing} are not in the data; subjects: {subjects}")
    train = [s for s in seqs if s.subject not in holdout]
    test = [s for s in seqs if s.subject in holdout]
    if not train or not test:
        raise ConfigError(f"need subjects on both sides of the split; subjects {subjects}, hold-out {list(holdout)}")
    return train, test


@dataclass(frozen=True)
class Normaliser:
    """Per-channel normalisation fitted on training subjects only (saved with the model)."""

    mean: tuple[float, ...]
    std: tuple[float, ...]
    feature_names: tuple[str, ...] = FEATURE_NAMES

    @classmethod
    def fit(cls, seqs: list[Sequence]) -> Normaliser:
        x = np.concatenate([s.features[s.valid] for s in seqs]).astype(np.float64)
        std = x.std(axis=0)
        return cls(tuple(x.mean(axis=0).tolist()), tuple(np.where(std > 1e-9, std, 1.0).tolist()))

    def __call__(self, features: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        if features.shape[-1] != N_FEATURES:
            raise ConfigError(f"expected {N_FEATURES} features in FEATURE_NAMES order, got {features.shape[-1]}")
        return ((features - np.asarray(self.mean)) / np.asarray(self.std)).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Normaliser:
        if tuple(d["feature_names"]) != FEATURE_NAMES:
            raise ConfigError("the model was trained on another feature order than this exotwin's FEATURE_NAMES")
        return cls(tuple(d["mean"]), tuple(d["std"]), tuple(d["feature_names"]))
