"""Torque predictors (paper Sec. IV): a causal TCN and LSTM / Transformer baselines.

All three map a feature sequence x (batch, 20, T) in exotwin.types.FEATURE_NAMES order
(normalised) to a torque sequence (batch, 2, T): output t depends on inputs <= t only. The
paper's predictor uses the last output of a T_o = 250 window; because every model here is
causal, training can score every position of a long sequence at once ("dense" training) and
get exactly the windowed model's outputs wherever the receptive field is complete.

* `TCN`: causal dilated residual blocks (two convolutions each, kernel 5, dilations
  1, 2, 4, 8, 16, 180 channels, ReLU, dropout), causal left padding by (k - 1) d with F.pad, no
  weight norm (nothing that breaks ONNX export). Receptive field 249 <= T_o = 250, about 1.48M
  parameters (the paper: about 1.5M).
* `LSTMPredictor`: 2 layers, 352 hidden units (about 1.5M parameters).
* `CausalTransformer`: 4 layers, d_model 176, 4 heads, feed-forward 704, learned positions, a
  causal attention mask (about 1.5M parameters).
"""

from __future__ import annotations

import math
from typing import Any

import torch
import torch.nn.functional as F  # noqa: N812 - the torch convention
from torch import nn

from exotwin.types import N_FEATURES

__all__ = ["ARCHITECTURES", "TCN", "CausalTransformer", "LSTMPredictor", "build_model", "count_parameters"]

N_OUTPUTS = 2


class CausalConv1d(nn.Module):
    """Conv1d with left padding (k - 1) d: output t sees inputs t - (k - 1) d .. t."""

    def __init__(self, c_in: int, c_out: int, kernel: int, dilation: int) -> None:
        super().__init__()
        self.pad = (kernel - 1) * dilation
        self.conv = nn.Conv1d(c_in, c_out, kernel, dilation=dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(F.pad(x, (self.pad, 0)))


class ResidualBlock(nn.Module):
    """Two causal convolutions with ReLU and dropout, plus a (1x1 if needed) skip path."""

    def __init__(self, c_in: int, c_out: int, kernel: int, dilation: int, dropout: float) -> None:
        super().__init__()
        self.conv1 = CausalConv1d(c_in, c_out, kernel, dilation)
        self.conv2 = CausalConv1d(c_out, c_out, kernel, dilation)
        self.drop = nn.Dropout(dropout)
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.drop(F.relu(self.conv1(x)))
        h = self.drop(F.relu(self.conv2(h)))
        return F.relu(h + (x if self.skip is None else self.skip(x)))


class TCN(nn.Module):
    """Causal dilated residual TCN.

    Args:
        channels: width of every block.
        kernel: convolution kernel size.
        dilations: one residual block per dilation.
        dropout: dropout after each convolution (training only).
    """

    def __init__(
        self, channels: int = 180, kernel: int = 5, dilations: tuple[int, ...] = (1, 2, 4, 8, 16), dropout: float = 0.1
    ) -> None:
        super().__init__()
        self.kernel, self.dilations, self.channels = kernel, tuple(dilations), channels
        blocks = []
        c_in = N_FEATURES
        for d in self.dilations:
            blocks.append(ResidualBlock(c_in, channels, kernel, d, dropout))
            c_in = channels
        self.blocks = nn.ModuleList(blocks)
        self.head = nn.Conv1d(channels, N_OUTPUTS, 1)

    @property
    def receptive_field(self) -> int:
        """Inputs an output depends on: 1 + sum over blocks of 2 (k - 1) d."""
        return 1 + sum(2 * (self.kernel - 1) * d for d in self.dilations)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(batch, 20, T) -> (batch, 2, T)."""
        for block in self.blocks:
            x = block(x)
        return self.head(x)


class LSTMPredictor(nn.Module):
    """Stacked LSTM baseline (causal by construction)."""

    def __init__(self, hidden: int = 352, layers: int = 2, dropout: float = 0.1) -> None:
        super().__init__()
        self.lstm = nn.LSTM(N_FEATURES, hidden, num_layers=layers, batch_first=True, dropout=dropout)
        self.head = nn.Linear(hidden, N_OUTPUTS)

    receptive_field = math.inf  # all of the past

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, _ = self.lstm(x.transpose(1, 2))
        return self.head(h).transpose(1, 2)


class CausalTransformer(nn.Module):
    """Transformer encoder with a causal mask over at most `max_len` steps."""

    def __init__(
        self,
        d_model: int = 176,
        heads: int = 4,
        layers: int = 4,
        ff: int = 704,
        dropout: float = 0.1,
        max_len: int = 250,
    ) -> None:
        super().__init__()
        self.max_len = max_len
        self.inp = nn.Linear(N_FEATURES, d_model)
        self.pos = nn.Parameter(torch.zeros(max_len, d_model))
        nn.init.normal_(self.pos, std=0.02)
        layer = nn.TransformerEncoderLayer(d_model, heads, ff, dropout, batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.head = nn.Linear(d_model, N_OUTPUTS)

    @property
    def receptive_field(self) -> int:
        return self.max_len

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        T = x.shape[2]
        if self.max_len < T:
            raise ValueError(f"the transformer sees at most {self.max_len} steps, got {T}")
        h = self.inp(x.transpose(1, 2)) + self.pos[:T]
        mask = torch.triu(torch.full((T, T), float("-inf"), device=x.device), diagonal=1)
        h = self.encoder(h, mask=mask, is_causal=True)
        return self.head(h).transpose(1, 2)


ARCHITECTURES = {"tcn": TCN, "lstm": LSTMPredictor, "transformer": CausalTransformer}


def build_model(arch: str, **kwargs: Any) -> nn.Module:
    """A model by name ('tcn', 'lstm', 'transformer')."""
    if arch not in ARCHITECTURES:
        from exotwin.errors import ConfigError

        raise ConfigError(f"unknown architecture {arch!r}: choose one of {', '.join(ARCHITECTURES)}")
    model: nn.Module = ARCHITECTURES[arch](**kwargs)
    return model


def count_parameters(model: nn.Module) -> int:
    """Trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
