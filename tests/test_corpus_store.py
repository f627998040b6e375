"""The array store: the same arrays as the recordings, rebuilt only when they change, and
training from it gives the in-memory model bit for bit."""

import json
import os
import shutil
from dataclasses import replace

import numpy as np
import pytest
import torch

from exotwin.errors import RecordingError
from exotwin.jobs.dataset import build_dataset
from exotwin.learn import store as store_mod
from exotwin.learn.dataset import load_sequences, read_sequence, split_by_subject
from exotwin.learn.normaliser import Normaliser
from exotwin.learn.store import ARRAYS, CorpusStore, open_store
from exotwin.learn.train import TrainConfig, should_stream, train


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("corpus")
    build_dataset(d, subjects=3, minutes=0.2, tasks=("walk-1.0",), seed=0, jobs=2, progress=False, person="sagittal")
    return d


def test_store_holds_the_recordings_arrays(dataset, tmp_path):
    st = open_store(dataset, tmp_path / "st", progress=False)
    seqs = load_sequences(dataset)
    assert [r.file for r in st.recordings] == [s.file for s in seqs]
    assert st.rows == sum(len(s.features) for s in seqs)
    for i, s in enumerate(seqs):
        got = st.sequence(i)
        for name in ("features", "targets", "speed_m_s", "phase"):
            a, b = getattr(got, name), getattr(s, name)
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
        assert (got.subject, got.task, got.phase_source) == (s.subject, s.task, s.phase_source)
        r = st.recordings[i]
        np.testing.assert_array_equal(st.read("valid", r.start, r.start + r.rows), s.valid)
    for name, (dtype, cols) in ARRAYS.items():
        mm = np.load(tmp_path / "st" / f"{name}.npy", mmap_mode="r")
        assert isinstance(mm, np.memmap) and mm.dtype == np.dtype(dtype)
        assert mm.shape == ((st.rows, cols) if cols else (st.rows,))
    assert st.nbytes < sum(f.stat().st_size for f in (dataset / "recordings").glob("*.mcap"))


def test_store_is_rebuilt_only_when_the_recordings_change(dataset, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(dataset / "recordings", data / "recordings")
    st = open_store(data, progress=False)  # default place: DATA/store
    index = data / "store" / "index.json"
    stamp = index.stat().st_mtime_ns
    assert open_store(data, progress=False).rows == st.rows and index.stat().st_mtime_ns == stamp  # reused
    first = sorted((data / "recordings").glob("*.mcap"))[0]
    os.utime(first, ns=(first.stat().st_atime_ns, first.stat().st_mtime_ns + 10**9))
    open_store(data, progress=False)
    assert index.stat().st_mtime_ns != stamp  # a newer recording: rebuilt
    shutil.copy(first, data / "recordings" / "s009_walk-1.0.mcap")
    bigger = open_store(data, progress=False)
    assert len(bigger.recordings) == len(st.recordings) + 1
    assert json.loads(index.read_text())["key"][-1][0] == "recordings/s009_walk-1.0.mcap"


def test_an_interrupted_conversion_keeps_the_old_store(dataset, tmp_path, monkeypatch):
    data = tmp_path / "data"
    shutil.copytree(dataset / "recordings", data / "recordings")
    before = open_store(data, progress=False)
    first = sorted((data / "recordings").glob("*.mcap"))[0]
    os.utime(first, ns=(first.stat().st_atime_ns, first.stat().st_mtime_ns + 10**9))
    calls = []

    def failing(f):
        calls.append(f)
        if len(calls) == 2:
            raise RecordingError("disk gone")
        return read_sequence(f)

    monkeypatch.setattr(store_mod, "read_sequence", failing)
    with pytest.raises(RecordingError, match="disk gone"):
        open_store(data, progress=False)
    kept = CorpusStore(data / "store")
    assert kept.key == before.key and kept.rows == before.rows
    assert not [p for p in data.iterdir() if p.name.startswith(".store")]  # no half-written folder left


def test_streamed_normaliser_equals_the_in_memory_fit(dataset):
    train_seqs, _ = split_by_subject(load_sequences(dataset))
    whole = Normaliser.fit(train_seqs)
    pieces = Normaliser.fit_chunks(lambda: (s.features[s.valid] for s in train_seqs))
    assert pieces == whole  # bit for bit
    halves = Normaliser.fit_chunks(
        lambda: (part for s in train_seqs for part in np.array_split(s.features[s.valid], 3))
    )
    assert halves == whole


def test_streamed_training_equals_in_memory_training(dataset, tmp_path):
    cfg = TrainConfig(epochs=2, lr=1e-3, seed=3, threads=1, model_kwargs={"channels": 16})
    mem = train(dataset, tmp_path / "mem", replace(cfg, stream=False), progress=False)
    streamed = train(
        dataset,
        tmp_path / "st",
        replace(cfg, stream=True, store_dir=str(tmp_path / "store")),
        progress=False,
    )
    assert not mem["streamed"] and streamed["streamed"]
    curve = [np.loadtxt(tmp_path / m / "curve.csv", delimiter=",", skiprows=1, ndmin=2)[:, :4] for m in ("mem", "st")]
    np.testing.assert_array_equal(curve[0], curve[1])  # the same losses, epoch by epoch
    assert (tmp_path / "mem" / "normaliser.json").read_text() == (tmp_path / "st" / "normaliser.json").read_text()
    a = torch.load(tmp_path / "mem" / "model.pt", weights_only=True)
    b = torch.load(tmp_path / "st" / "model.pt", weights_only=True)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    cfg_mem = json.loads((tmp_path / "mem" / "config.json").read_text())
    cfg_st = json.loads((tmp_path / "st" / "config.json").read_text())
    assert cfg_mem["train_subjects"] == cfg_st["train_subjects"]
    assert cfg_mem["train"]["holdout_subjects"] == cfg_st["train"]["holdout_subjects"]


def test_streaming_is_chosen_by_memory(dataset):
    assert should_stream(dataset, memory_bytes=1_000)
    assert not should_stream(dataset, memory_bytes=10**12)
