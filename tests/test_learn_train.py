"""Dataset, training and evaluation end to end on a tiny simulated population."""

import json

import numpy as np
import pytest

from exotwin.cli import main
from exotwin.errors import ConfigError, RecordingError
from exotwin.jobs.dataset import build_dataset
from exotwin.jobs.evaluate import evaluate
from exotwin.learn.dataset import load_sequences, split_by_subject
from exotwin.learn.model_folder import load_model
from exotwin.learn.normaliser import Normaliser
from exotwin.learn.train import TrainConfig, train


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("ds")
    build_dataset(d, subjects=4, minutes=0.4, tasks=("walk-1.0", "walk-1.4"), seed=0, jobs=2, progress=False,
                  person="sagittal")  # fmt: skip
    return d


def test_dataset_index_reuse_and_targets(dataset):
    index = json.loads((dataset / "index.json").read_text())
    assert len(index["recordings"]) == 8 and index["t_p"] == 1
    mtime = (dataset / "recordings" / "s001_walk-1.0.mcap").stat().st_mtime_ns
    build_dataset(dataset, subjects=4, minutes=0.4, tasks=("walk-1.0", "walk-1.4"), seed=0, progress=False,
                  person="sagittal")  # fmt: skip
    assert (dataset / "recordings" / "s001_walk-1.0.mcap").stat().st_mtime_ns == mtime  # reused, not redone
    seqs = load_sequences(dataset)
    s = seqs[0]
    from exotwin.io import read_recording

    rec = read_recording(dataset / "recordings" / s.file)
    np.testing.assert_array_equal(s.targets[:-1], rec.label_nm[1:].astype(np.float32))  # a_t = label at t + 1
    train_seqs, test_seqs = split_by_subject(seqs)
    assert {x.subject for x in train_seqs}.isdisjoint({x.subject for x in test_seqs})
    with pytest.raises(ConfigError, match="hold-out"):
        split_by_subject(seqs, (9,))


def test_tiny_training_beats_the_mean_and_is_deterministic(dataset, tmp_path):
    cfg = TrainConfig(epochs=5, lr=1e-3, seed=1, threads=1, model_kwargs={"channels": 32})
    a = train(dataset, tmp_path / "a", cfg, progress=False)
    b = train(dataset, tmp_path / "b", cfg, progress=False)
    curve_a = np.loadtxt(tmp_path / "a" / "curve.csv", delimiter=",", skiprows=1)[:, :3]
    curve_b = np.loadtxt(tmp_path / "b" / "curve.csv", delimiter=",", skiprows=1)[:, :3]
    np.testing.assert_array_equal(curve_a, curve_b)
    assert a["best_val_mse"] == b["best_val_mse"]
    result = evaluate(tmp_path / "a", dataset)
    assert result["overall"]["r2"] > 0.6, "a trained model must clearly beat predicting the mean (R² = 0)"
    assert set(result["per_speed"]) == {"1.0", "1.4"}  # the two walking speeds of this dataset
    assert sum(m["n"] for m in result["per_speed"].values()) == result["overall"]["n"]
    assert 0 < result["latency"]["median_ms"] <= result["latency"]["p99_ms"]
    for f in ("model.pt", "config.json", "normaliser.json", "curve.csv", "checkpoint.pt"):
        assert (tmp_path / "a" / f).is_file()


@pytest.mark.parametrize("arch,kw", [("lstm", {"hidden": 32}), ("transformer", {"d_model": 32, "ff": 64, "layers": 1})])
def test_baselines_train_and_evaluate(dataset, tmp_path, arch, kw):
    train(
        dataset, tmp_path / arch, TrainConfig(arch=arch, epochs=1, lr=1e-3, threads=1, model_kwargs=kw), progress=False
    )
    m = evaluate(tmp_path / arch, dataset)["overall"]
    assert np.isfinite(m["r2"]) and m["n"] > 500


def test_bad_inputs(dataset, tmp_path):
    unlabelled = tmp_path / "raw"
    unlabelled.mkdir()
    from exotwin.jobs.simulate import simulate
    from tests.conftest import walk_config

    simulate(walk_config(duration=1.0), unlabelled / "r.mcap", progress=False)
    with pytest.raises(RecordingError, match="no /exo/torque_label"):
        load_sequences(unlabelled)
    with pytest.raises(RecordingError, match=r"no \.mcap"):
        load_sequences(tmp_path / "nothing")
    norm = Normaliser.fit(load_sequences(dataset)).to_dict()
    norm["feature_names"] = list(reversed(norm["feature_names"]))
    with pytest.raises(ConfigError, match="feature order"):
        Normaliser.from_dict(norm)
    model_dir = tmp_path / "m"
    train(dataset, model_dir, TrainConfig(epochs=1, threads=1, model_kwargs={"channels": 16}), progress=False)
    cfg = json.loads((model_dir / "config.json").read_text())
    cfg["format_version"] = 99
    (model_dir / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ConfigError, match="format 99"):
        load_model(model_dir)
    with pytest.raises(ConfigError, match="not a model folder"):
        load_model(tmp_path)


def test_cli_dataset_train_evaluate(tmp_path, capsys):
    d = tmp_path / "ds"
    args = ["dataset", "--person", "sagittal", "--out", str(d), "--subjects",
            "2", "--minutes", "0.2", "--tasks", "walk-1.4"]  # fmt: skip
    assert main(args) == 0
    assert main(["train", str(d), "--out", str(tmp_path / "m"), "--epochs", "1", "--lr", "1e-3"]) == 0
    assert main(["evaluate", str(tmp_path / "m"), str(d), "--json", str(tmp_path / "e.json")]) == 0
    assert main(["export", str(tmp_path / "m"), "--out", str(tmp_path / "w.onnx")]) == 0
    assert main(["export", str(tmp_path / "m"), "--out", str(tmp_path / "s.onnx"), "--streaming"]) == 0
    assert (tmp_path / "s.onnx").stat().st_size > 100_000
    out = capsys.readouterr().out
    assert "R²" in out and json.loads((tmp_path / "e.json").read_text())["overall"]["n"] > 0
    assert main(["dataset", "--out", str(d), "--tasks", "flying"]) == 2
    assert "unknown task" in capsys.readouterr().err


def test_training_summary_reports_throughput(dataset, tmp_path):
    s = train(dataset, tmp_path / "t", TrainConfig(epochs=1, threads=1, model_kwargs={"channels": 16}), progress=False)
    assert s["train_targets_per_s"] > 0 and s["epochs"] == 1


def test_time_budget_is_checked_every_step(dataset, tmp_path):
    """A 3 s budget ends training within about a step and a validation pass of it."""
    cfg = TrainConfig(epochs=1000, max_minutes=0.05, threads=1, model_kwargs={"channels": 16})
    s = train(dataset, tmp_path / "budget", cfg, progress=False)
    assert s["epochs"] < 1000 and s["seconds"] < 3.0 + 5.0


def test_assisted_collection_and_fine_tuning(dataset, tmp_path):
    """Collecting with a model in the loop records its commands and gains, and fine-tuning from a
    model keeps its architecture and normaliser."""
    from exotwin.io import read_recording

    base = tmp_path / "base"
    train(dataset, base, TrainConfig(epochs=1, threads=1, model_kwargs={"channels": 16}), progress=False)
    assisted = tmp_path / "assisted"
    index = build_dataset(assisted, subjects=1, minutes=0.1, tasks=("walk-1.0",), seed=0, progress=False,
                          controller=str(base), gain_range=(2.0, 2.0), subject_ids=(2,), person="sagittal")  # fmt: skip
    entry = index["recordings"][0]
    assert entry["subject"] == 2 and entry["gain"] == 2.0 and entry["controller"] == str(base)
    rec = read_recording(assisted / "recordings" / entry["file"])
    assert rec.label_nm is not None and rec.command_nm is not None
    assert rec.metadata["gain"] == 2.0
    tuned = tmp_path / "tuned"
    train(dataset, tuned, TrainConfig(epochs=1, threads=1, init_from=str(base)), progress=False)
    a, b = json.loads((base / "normaliser.json").read_text()), json.loads((tuned / "normaliser.json").read_text())
    assert a == b and json.loads((tuned / "config.json").read_text())["model_kwargs"] == {"channels": 16}
