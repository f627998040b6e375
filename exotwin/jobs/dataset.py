"""`exotwin dataset`: a simulated population, labelled, on disk.

`build_dataset(out, subjects, minutes, tasks, seed, jobs)` simulates every subject x task with
the motors at zero torque (the paper's collection condition), labels every recording with the
estimator (Eq. 6) and writes labelled MCAP files plus `index.json`. `person` picks who walks in
the exoskeleton: the 3D musculoskeletal person ('myoleg', the default, docs/person3d.md) or the
sagittal one (planar, the fast option); the index records it (an index without it is of the
sagittal person, the only one before the field existed), and a folder holding another
person's dataset is refused (its recordings would be overwritten). Re-running with the same
arguments reuses what is there, also after an interruption (finished recordings are listed in
`index.partial.jsonl` as they arrive; `index.json` is written last). The recordings run on an
`Executor` (exotwin.jobs.executor: this computer's processes or a Ray cluster); each is a
function of its subject, task and seed only, so every executor writes the same bytes. Workers
return the recording's bytes and this process writes them (temporary file, then `os.replace`),
so a cluster needs no shared file system. `exotwin.learn.load_sequences` reads the folder back.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exotwin.control import load_policy
from exotwin.errors import ConfigError
from exotwin.estimate import estimate_labels
from exotwin.gait import SpeedSchedule, Terrain, sample_subject
from exotwin.io import TOPICS, Recorder
from exotwin.io.atomic import atomic_output, write_text_atomic
from exotwin.jobs.conditions import run_condition
from exotwin.jobs.executor import Executor, make_executor
from exotwin.jobs.simulate import simulate
from exotwin.learn.dataset import T_P
from exotwin.sim import TwinConfig
from exotwin.sim.config import DEFAULT_PERSON, PERSONS
from exotwin.types import FEATURE_NAMES

__all__ = ["DATASET_TASKS", "DEFAULT_TASKS", "build_dataset"]

# name -> (task, terrain, schedule); schedules in m/s, times scaled to the duration
DATASET_TASKS: dict[str, tuple[str, str, str]] = {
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
    file: str
    subject: int
    task: str
    duration_s: float
    seed: int
    controller: str | None = None
    gain: float = 0.0
    person: str = DEFAULT_PERSON


def _run_job(job: _Job) -> tuple[dict[str, Any], bytes]:
    """Simulate, label and record one subject x task (in a worker): (index entry, MCAP bytes)."""
    task, terrain, schedule = DATASET_TASKS[job.task]
    cfg = TwinConfig(
        subject=sample_subject(job.subject, job.seed),
        task=task,
        terrain=Terrain.parse(terrain),
        schedule=SpeedSchedule.parse(_schedule(schedule, job.duration_s)),
        duration_s=job.duration_s,
        seed=job.seed * 1000 + job.subject,
        person=job.person,
    )
    if job.controller is None:
        trace = simulate(cfg, None, progress=False)
        command = np.zeros((len(trace), 2))
    else:  # assisted collection: the controller in the loop (the distribution it will meet online)
        run = run_condition(cfg, "assist", load_policy(job.controller), gain=job.gain, skip_s=0.0)
        trace, command = run.trace, run.command_nm
    labels = estimate_labels(trace.time_s, trace.motor_angle_rad, trace.motor_velocity_rad_s)
    meta = {**cfg.to_dict(), "dataset_task": job.task, "labelled": True, "controller": job.controller, "gain": job.gain}
    joints = None
    if job.person == "myoleg":  # /human/joint_states in MyoLeg's joints (`Twin3D.human_joints`)
        from exotwin.sim.myoleg import SERVO_JOINTS

        joints = SERVO_JOINTS
    with tempfile.TemporaryDirectory(prefix="exotwin-dataset-") as tmpdir:
        tmp = Path(tmpdir) / job.file
        with Recorder(tmp, meta, topics=tuple(TOPICS), human_joints=joints) as rec:
            rec.write_twin(trace, command)
            stamps = np.round(labels.time_s * 1e9).astype(np.int64).tolist()
            for stamp, lab in zip(stamps, labels.torque_nm, strict=True):
                rec.write_joints("/exo/torque_label", stamp, effort=lab)
        data = tmp.read_bytes()
    entry = {
        "file": job.file,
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
    return entry, data


JOURNAL = "index.partial.jsonl"


def _folder_person(index_path: Path, journal_path: Path) -> str | None:
    """The person of the dataset already in a folder (None: none there; an index or journal
    without the field is of the sagittal person, the only one before the field existed)."""
    if index_path.is_file():
        try:
            old = json.loads(index_path.read_text())
        except ValueError:
            old = None
        if isinstance(old, dict):
            return str(old.get("person", "sagittal"))
    if journal_path.is_file():
        for line in journal_path.read_text(errors="replace").splitlines():
            try:
                item = json.loads(line)
            except ValueError:
                continue
            if isinstance(item, dict):
                return str(item.get("person", "sagittal"))
    return None


def _folder_digests(index_path: Path, journal_path: Path, person: str) -> set[str]:
    """The settings digests of the datasets of `person` already in a folder (its index and an
    interrupted run's journal; unreadable lines are skipped)."""
    texts = [index_path.read_text(errors="replace")] if index_path.is_file() else []
    if journal_path.is_file():
        texts += journal_path.read_text(errors="replace").splitlines()
    out = set()
    for text in texts:
        try:
            held = json.loads(text)
        except ValueError:
            continue
        if isinstance(held, dict) and "spec_digest" in held and str(held.get("person", "sagittal")) == person:
            out.add(str(held["spec_digest"]))
    return out


def _read_journal(path: Path, digest: str) -> list[dict[str, Any]]:
    """Entries of recordings an interrupted run finished (a torn last line is ignored)."""
    out = []
    if path.is_file():
        for line in path.read_text(errors="replace").splitlines():
            try:
                item = json.loads(line)
            except ValueError:
                continue
            if isinstance(item, dict) and item.get("spec_digest") == digest and isinstance(item.get("entry"), dict):
                out.append(item["entry"])
    return out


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
    executor: Executor | None = None,
    person: str = DEFAULT_PERSON,
    force: bool = False,
) -> dict[str, Any]:
    """Simulate, label and write a population; returns the index (also `out/index.json`).

    Args:
        out: dataset folder.
        subjects: subjects 1 .. N of the population with this seed.
        minutes: minutes per subject and task.
        tasks: names in DATASET_TASKS.
        seed: population and noise seed.
        jobs: worker processes of the local executor.
        progress: progress bar (None: only on a terminal).
        controller: None (motors at zero torque, the paper's collection condition) or a model
            folder / streaming .onnx to run in the loop while collecting, with a gain drawn
            uniformly from `gain_range` per recording: data from the distribution the model
            meets online (the mitigation of the paper's distribution shift, docs/learn.md).
        subject_ids: which subjects (default 1 .. subjects); e.g. only the training subjects.
        executor: where the recordings run (default: `make_executor(None, jobs)`, i.e.
            `$EXOTWIN_EXECUTOR` or this computer with `jobs` processes); the caller keeps an
            executor it passes (and its `summary()`).
        person: who walks in the exoskeleton, one of `exotwin.sim.config.PERSONS` ('myoleg',
            the default: the 3D musculoskeletal person; or 'sagittal': the planar person,
            about 5x faster); recorded in the index and in every recording's metadata.
        force: rebuild a folder that holds a dataset of this person with other settings (its
            recordings of the same names are replaced); without it such a folder is refused. A
            folder of the same settings is always continued, its recordings kept.

    Raises:
        ConfigError: an unknown task or person, bad sizes, or `out` holds a dataset of
            another person, or of other settings without `force`.
    """
    unknown = [t for t in tasks if t not in DATASET_TASKS]
    if unknown:
        raise ConfigError(f"unknown task(s) {', '.join(unknown)}; known: {', '.join(DATASET_TASKS)}")
    if subjects < 1 or not minutes > 0 or jobs < 1:
        raise ConfigError("need subjects >= 1, minutes > 0 and jobs >= 1")
    if person not in PERSONS:
        raise ConfigError(f"unknown person {person!r}: choose one of {', '.join(PERSONS)}")
    root = Path(out)
    held = _folder_person(root / "index.json", root / JOURNAL)
    if held is not None and held != person:
        raise ConfigError(
            f"{root} holds a dataset of the {held} person, not {person}: choose another --out (or remove that folder)"
        )
    (root / "recordings").mkdir(parents=True, exist_ok=True)
    ids = tuple(range(1, subjects + 1)) if subject_ids is None else tuple(int(i) for i in subject_ids)
    if controller is not None and not gain_range[0] <= gain_range[1]:
        raise ConfigError(f"gain_range must be (low, high) with low <= high, got {gain_range}")
    spec: dict[str, Any] = {"subjects": subjects, "minutes": minutes, "tasks": list(tasks), "seed": seed}
    if controller is not None or subject_ids is not None:
        spec.update(controller=controller, gain_range=list(gain_range), subject_ids=list(ids))
    if person != "sagittal":  # only then: a sagittal dataset keeps the digest it had before persons
        spec["person"] = person
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:12]
    index_path = root / "index.json"
    journal_path = root / JOURNAL
    held_digests = _folder_digests(index_path, journal_path, person)
    if held_digests and digest not in held_digests and not force:
        raise ConfigError(
            f"{root} holds a dataset of other settings: choose another --out, or pass --force (force=True) to "
            "rebuild it with these (its recordings of the same names are replaced)"
        )
    recordings = root / "recordings"
    done: dict[str, dict[str, Any]] = {}
    if index_path.exists():
        old = json.loads(index_path.read_text())
        if old.get("spec_digest") == digest:
            done = {e["file"]: e for e in old["recordings"] if (recordings / e["file"]).exists()}
    for e in _read_journal(journal_path, digest):
        if (recordings / str(e.get("file"))).exists():
            done.setdefault(e["file"], e)
    gains = np.random.default_rng([seed, 7]).uniform(gain_range[0], gain_range[1], size=(max(ids) + 1, len(tasks)))
    work = [
        _Job(
            f"s{s:03d}_{t}.mcap",
            s,
            t,
            60.0 * minutes,
            seed,
            controller,
            float(gains[s, k]) if controller is not None else 0.0,
            person,
        )
        for s in ids
        for k, t in enumerate(tasks)
    ]
    todo = [j for j in work if j.file not in done]
    entries = dict(done)
    if todo:
        owned = executor is None
        ex = make_executor(None, jobs) if executor is None else executor
        try:
            with open(journal_path, "a", encoding="utf-8") as journal:
                for job, (entry, data) in ex.map(_run_job, todo, kind="dataset", progress=progress,
                                                 sim_s=lambda j: j.duration_s, skipped=len(work) - len(todo),
                                                 unit="rec"):  # fmt: skip
                    with atomic_output(recordings / job.file, "wb") as f:
                        f.write(data)
                    entries[job.file] = entry
                    journal.write(json.dumps({"spec_digest": digest, "person": person, "entry": entry}) + "\n")
                    journal.flush()
                    os.fsync(journal.fileno())
        finally:
            if owned:
                ex.close()
    index = {
        "spec": spec,
        "spec_digest": digest,
        "person": person,
        "feature_names": list(FEATURE_NAMES),
        "t_p": T_P,
        "recordings": [entries[j.file] for j in work],
    }
    write_text_atomic(index_path, json.dumps(index, indent=2))
    with contextlib.suppress(FileNotFoundError):
        journal_path.unlink()
    return index
