"""The predictors: sizes, causality, streaming == dense == windowed, dense training == windowed."""

import numpy as np
import pytest
import torch

from exotwin.learn import ARCHITECTURES, TCN, StreamingTCN, build_model, count_parameters
from exotwin.types import N_FEATURES

T_O = 250


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    torch.set_num_threads(1)


def test_sizes_and_receptive_fields():
    tcn = build_model("tcn")
    assert 1.4e6 <= count_parameters(tcn) <= 1.6e6
    assert tcn.receptive_field == 249 <= T_O
    for arch in ("lstm", "transformer"):
        assert 1.3e6 <= count_parameters(build_model(arch)) <= 1.7e6, arch
    with pytest.raises(Exception, match="unknown architecture"):
        build_model("mlp")


@pytest.mark.parametrize("arch", list(ARCHITECTURES))
def test_causality(arch):
    """Perturbing the input at time t changes no output before t."""
    model = build_model(arch).eval()
    x = torch.randn(2, N_FEATURES, 120)
    t = 70
    y0 = model(x)
    x2 = x.clone()
    x2[:, :, t] += 5.0 * torch.randn(2, N_FEATURES)
    y1 = model(x2)
    assert torch.equal(y0[:, :, :t], y1[:, :, :t]), f"{arch} leaks the future"
    assert not torch.allclose(y0[:, :, t:], y1[:, :, t:]), f"{arch} ignores its input"


def _small_tcn() -> TCN:
    return TCN(channels=32, dilations=(1, 2, 4, 8, 16)).eval()


def test_tcn_output_depends_on_its_receptive_field_only():
    model = _small_tcn()
    x = torch.randn(1, N_FEATURES, 400)
    y = model(x)
    x2 = x.clone()
    x2[:, :, : 399 - model.receptive_field + 1] = torch.randn(1, N_FEATURES, 399 - model.receptive_field + 1)
    assert torch.allclose(model(x2)[:, :, -1], y[:, :, -1], atol=1e-6)


def test_streaming_equals_dense_from_an_empty_history():
    model = _small_tcn()
    x = torch.randn(1, N_FEATURES, 700)
    with torch.no_grad():
        dense = model(x)[0].T.numpy()
    stream = StreamingTCN(model, dtype=np.float64)
    out = stream.run(x[0].T.numpy().astype(np.float64))
    np.testing.assert_allclose(out, dense, atol=1e-5)
    assert stream.warmed_up
    stream.reset()
    np.testing.assert_allclose(stream.run(x[0, :, :50].T.numpy()), dense[:50], atol=1e-5)  # warm-up is exact too


def test_streaming_equals_windowed_on_long_sequences():
    model = TCN().eval()
    x = torch.randn(1, N_FEATURES, 600)
    stream = StreamingTCN(model)  # float32, as deployed
    out = stream.run(x[0].T.numpy())
    with torch.no_grad():
        for t in (260, 411, 599):
            windowed = model(x[:, :, t - T_O + 1 : t + 1])[0, :, -1].numpy()
            np.testing.assert_allclose(out[t], windowed, atol=1e-5)


def test_dense_training_equals_windowed_training():
    """Scoring every position with a complete receptive field of one long sequence gives the
    windowed model's outputs and the same loss gradient."""
    model = _small_tcn().train(False)
    rf = model.receptive_field
    x = torch.randn(1, N_FEATURES, rf + 40)
    target = torch.randn(1, 2, rf + 40)
    model.zero_grad()
    dense = model(x)[:, :, rf - 1 :]
    loss_dense = ((dense - target[:, :, rf - 1 :]) ** 2).mean()
    loss_dense.backward()
    g_dense = [p.grad.clone() for p in model.parameters()]
    model.zero_grad()
    starts = [max(t - T_O + 1, 0) for t in range(rf - 1, rf + 40)]  # the paper's window O_t ends at t
    outs = torch.stack(
        [model(x[:, :, s : t + 1])[0, :, -1] for s, t in zip(starts, range(rf - 1, rf + 40), strict=True)]
    )
    loss_win = ((outs.T[None] - target[:, :, rf - 1 :]) ** 2).mean()
    loss_win.backward()
    assert torch.allclose(outs.T[None], dense.detach(), atol=1e-5)
    for gd, p in zip(g_dense, model.parameters(), strict=True):
        assert torch.allclose(gd, p.grad, atol=1e-6, rtol=1e-4)
