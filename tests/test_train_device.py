"""Device and precision of training: the choices a CUDA machine makes, checked without one, and
the same step code run on the CPU in every precision, so the CUDA path cannot rot unseen."""

import numpy as np
import pytest
import torch

from exotwin.cli import main
from exotwin.errors import ConfigError
from exotwin.jobs.dataset import build_dataset
from exotwin.learn.models import build_model
from exotwin.learn.train import TrainConfig, placement, train, train_step


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("device")
    build_dataset(d, subjects=2, minutes=0.2, tasks=("walk-1.0",), seed=0, jobs=2, progress=False, person="sagittal")
    return d


def test_placement_choices():
    cpu = placement("auto", cuda_available=False)
    assert cpu.device.type == "cpu" and cpu.amp_dtype is None and not cpu.scaled and cpu.scaler() is None
    gpu = placement("auto", cuda_available=True)  # what a CUDA machine picks: fp16 autocast, scaled loss
    assert gpu.device.type == "cuda" and gpu.amp_dtype == torch.float16 and gpu.scaled
    assert placement("cuda", "bf16", cuda_available=True).amp_dtype == torch.bfloat16
    assert not placement("cuda", "bf16", cuda_available=True).scaled
    assert placement("cpu", cuda_available=True).device.type == "cpu"
    with pytest.raises(ConfigError, match="--device cpu"):
        placement("cuda", cuda_available=False)
    with pytest.raises(ConfigError, match="device"):
        TrainConfig(device="tpu")
    with pytest.raises(ConfigError, match="precision"):
        TrainConfig(precision="fp8")


def _batch(seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(2, 20, 60, generator=g), torch.randn(2, 2, 60, generator=g)


def test_fp32_step_is_the_plain_step():
    """On the CPU in float32, `train_step` is exactly the plain forward, backward and Adam step."""
    xb, yb = _batch()
    torch.manual_seed(0)
    a = build_model("tcn", channels=8)
    torch.manual_seed(0)
    b = build_model("tcn", channels=8)
    opt_a, opt_b = torch.optim.Adam(a.parameters(), lr=1e-3), torch.optim.Adam(b.parameters(), lr=1e-3)
    where = placement("cpu")
    for k in range(3):
        torch.manual_seed(k)  # the same dropout masks for both
        la = train_step(a, opt_a, xb, yb, 10, where, where.scaler())
        torch.manual_seed(k)
        loss = torch.mean((b(xb)[:, :, 10:] - yb[:, :, 10:]) ** 2)
        opt_b.zero_grad()
        loss.backward()
        opt_b.step()
        assert la == loss.item()
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))


@pytest.mark.parametrize("precision", ["bf16", "fp16"])
def test_mixed_precision_step_runs_on_the_cpu(precision):
    """The CUDA path's code (autocast, and for fp16 the gradient scaler) on the CPU."""
    xb, yb = _batch(1)
    torch.manual_seed(0)
    model = build_model("tcn", channels=8)
    before = [p.detach().clone() for p in model.parameters()]
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    where = placement("cpu", precision)
    assert where.amp_dtype == {"bf16": torch.bfloat16, "fp16": torch.float16}[precision]
    scaler = where.scaler()
    assert (scaler is not None) == (precision == "fp16")
    losses = [train_step(model, opt, xb, yb, 10, where, scaler) for _ in range(4)]
    assert all(np.isfinite(losses))
    assert any(not torch.equal(p, q) for p, q in zip(before, model.parameters(), strict=True))
    assert all(p.dtype == torch.float32 for p in model.parameters())  # master weights stay float32


def test_training_on_an_explicit_cpu(dataset, tmp_path):
    cfg = dict(epochs=1, lr=1e-3, seed=2, threads=1, model_kwargs={"channels": 16}, stream=False)
    auto = train(dataset, tmp_path / "auto", TrainConfig(**cfg), progress=False)
    cpu = train(dataset, tmp_path / "cpu", TrainConfig(**cfg, device="cpu"), progress=False)
    assert cpu["device"] == "cpu" and cpu["precision"] == "fp32"
    if auto["device"] == "cpu":  # this computer has no CUDA: auto is the CPU, bit for bit
        assert cpu["best_val_mse"] == auto["best_val_mse"]
    bf16 = train(dataset, tmp_path / "bf16", TrainConfig(**cfg, device="cpu", precision="bf16"), progress=False)
    assert bf16["precision"] == "bfloat16" and np.isfinite(bf16["best_val_mse"])


def test_cli_device_cuda_without_cuda(dataset, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert main(["train", str(dataset), "--out", str(tmp_path / "m"), "--epochs", "1", "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--device cpu" in err
    assert not (tmp_path / "m").exists()
