"""`exotwin dataset`: the default person (MyoLeg, 3D musculoskeletal) reaches the twin, the
sagittal one is there when asked for, and a folder keeps one person (a folder from before the
person field is the sagittal person's)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exotwin.cli import main
from exotwin.errors import ConfigError
from exotwin.io import read_recording
from exotwin.jobs.dataset import JOURNAL, build_dataset
from exotwin.learn.dataset import load_sequences
from exotwin.sim.myoleg import SERVO_JOINTS

TINY = {"subjects": 1, "minutes": 0.05, "tasks": ("walk-1.0",), "seed": 3, "progress": False}  # 3 s


@pytest.fixture(scope="module")
def myoleg_dataset(tmp_path_factory):
    """One subject, one task, 3 s, of the default person (MyoLeg), built through the command line."""
    out = tmp_path_factory.mktemp("ds3d")
    args = ["dataset", "--out", str(out), "--subjects", "1", "--minutes", "0.05"]  # no --person: the default
    assert main([*args, "--tasks", "walk-1.0", "--seed", "3"]) == 0
    return out


def test_the_default_person_myoleg_reaches_the_twin(myoleg_dataset):
    index = json.loads((myoleg_dataset / "index.json").read_text())
    assert index["person"] == "myoleg" and index["spec"]["person"] == "myoleg"
    rec = read_recording(myoleg_dataset / "recordings" / "s001_walk-1.0.mcap")
    assert rec.metadata["person"] == "myoleg" and rec.metadata["dataset_task"] == "walk-1.0"
    assert rec.human_angle_rad is not None and rec.human_angle_rad.shape[1] == len(SERVO_JOINTS)  # 3D joints
    (seq,) = load_sequences(myoleg_dataset)
    assert seq.valid.sum() > 200 and np.isfinite(seq.targets[seq.valid]).all()
    assert np.isfinite(seq.features).all()
    peak_nm = float(np.abs(seq.targets[seq.valid]).max())
    assert 0.05 < peak_nm < 5.0  # a walking hip's label, not zeros or a blow-up


def test_same_seed_same_files(myoleg_dataset, tmp_path):
    build_dataset(tmp_path, **TINY)  # type: ignore[arg-type]
    name = "recordings/s001_walk-1.0.mcap"
    assert (tmp_path / name).read_bytes() == (myoleg_dataset / name).read_bytes()
    assert (tmp_path / "index.json").read_text() == (myoleg_dataset / "index.json").read_text()


def test_a_folder_of_another_person_is_refused(myoleg_dataset, capsys):
    before = (myoleg_dataset / "recordings" / "s001_walk-1.0.mcap").read_bytes()
    with pytest.raises(ConfigError, match="holds a dataset of the myoleg person, not sagittal"):
        build_dataset(myoleg_dataset, person="sagittal", **TINY)  # type: ignore[arg-type]
    args = ["dataset", "--out", str(myoleg_dataset), "--person", "sagittal", "--subjects", "1", "--minutes", "0.05",
            "--tasks", "walk-1.0"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "choose another --out" in err
    assert (myoleg_dataset / "recordings" / "s001_walk-1.0.mcap").read_bytes() == before  # untouched


def test_an_interrupted_folder_keeps_its_person(tmp_path):
    line = {"spec_digest": "x", "person": "myoleg", "entry": {"file": "s001_walk-1.0.mcap"}}
    (tmp_path / JOURNAL).write_text(json.dumps(line) + "\n")  # a run stopped before its index
    with pytest.raises(ConfigError, match="myoleg person, not sagittal"):
        build_dataset(tmp_path, person="sagittal", **TINY)  # type: ignore[arg-type]
    old = {"spec_digest": "x", "entry": {"file": "s001_walk-1.0.mcap"}}  # from before the person field
    (tmp_path / JOURNAL).write_text(json.dumps(old) + "\n")
    with pytest.raises(ConfigError, match="sagittal person, not myoleg"):
        build_dataset(tmp_path, **TINY)  # type: ignore[arg-type]


def test_sagittal_keeps_its_digest_and_an_old_index_reads_as_sagittal(tmp_path):
    index = build_dataset(tmp_path, person="sagittal", **TINY)  # type: ignore[arg-type]
    assert index["person"] == "sagittal" and "person" not in index["spec"]  # digest as before persons
    assert "person" not in read_recording(tmp_path / "recordings" / "s001_walk-1.0.mcap").metadata
    old = {k: v for k, v in index.items() if k != "person"}  # an index written before the field
    (tmp_path / "index.json").write_text(json.dumps(old))
    with pytest.raises(ConfigError, match="holds a dataset of the sagittal person, not myoleg"):
        build_dataset(tmp_path, **TINY)  # type: ignore[arg-type]
    assert build_dataset(tmp_path, person="sagittal", **TINY)["spec_digest"] == index["spec_digest"]  # reused


def test_unknown_person_is_one_line(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["dataset", "--out", str(out), "--person", "opensim", "--subjects", "1", "--minutes", "0.05"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "invalid choice: 'opensim'" in err and "myoleg" in err
    assert not out.exists()  # refused before any work
    with pytest.raises(ConfigError, match="unknown person"):
        build_dataset(tmp_path / "api", person="Myoleg", **TINY)  # type: ignore[arg-type]
