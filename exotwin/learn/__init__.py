"""The torque predictor (issue 4, in progress): causal TCN with LSTM and Transformer baselines,
and a streaming TCN. Imports torch."""

from exotwin.learn.models import ARCHITECTURES, TCN, CausalTransformer, LSTMPredictor, build_model, count_parameters
from exotwin.learn.streaming import StreamingTCN

__all__ = [
    "ARCHITECTURES",
    "TCN",
    "CausalTransformer",
    "LSTMPredictor",
    "StreamingTCN",
    "build_model",
    "count_parameters",
]
