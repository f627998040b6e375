"""Torque labels without motion capture: the sliding-window estimator of the paper's Eq. 6.

`estimate_labels(time_s, angle_rad, velocity_rad_s)` is the entry point; `EstimatorConfig`
holds the window, weights and model; `fast` is the default solver, `reference` (IPOPT) the
ground truth it is tested against.
"""

from exotwin.estimate.api import LabelResult, derive_velocity, estimate_labels
from exotwin.estimate.config import EstimatorConfig

__all__ = ["EstimatorConfig", "LabelResult", "derive_velocity", "estimate_labels"]
