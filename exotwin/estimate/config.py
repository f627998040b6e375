"""Settings of the sliding-window torque estimator (paper Eq. 6)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from exotwin.dynamics import INTEGRATORS, ExoParams
from exotwin.errors import ConfigError

__all__ = ["EstimatorConfig"]


@dataclass(frozen=True)
class EstimatorConfig:
    """Window, weights and model of the estimator.

    For each time t, with the measured states y_t .. y_{t+L} of one hip (y = [q, qd]):

        minimise over T_1..T_L   sum_{k=1}^{L-1} Cq (q_{t+k} - qhat_k)^2 + Cv (qd_{t+k} - qdhat_k)^2
                                 + Cp |y_{t+L} - yhat_L|^2 + Ca sum_{k=1}^{L} T_k^2
        subject to               yhat_0 = y_t,  yhat_k = f(yhat_{k-1}, T_k)

    and the label of time t is T_1. The hips are decoupled (diagonal M, Q, P), so each is solved
    on its own; together this is exactly the paper's Eq. 6 with Q_{1:L-1} = diag(Cq I, Cv I),
    Q_L = Cp I, P = Ca I.

    Attributes:
        window: L, steps per window (the paper gives none; see docs/estimation.md).
        cq: angle error weight, 1/rad^2 (paper: 10).
        cv: velocity error weight, 1/(rad/s)^2 (paper: 0.1).
        cp: terminal error weight on angle and velocity (the paper gives none).
        ca: torque weight, 1/(N·m)^2 (paper: 0.5).
        params: the exoskeleton model.
        integrator: 'euler' (the paper's), 'semi-implicit' or 'rk4' (default: labels within
            0.1 % RMS of the continuous model's, where explicit Euler's differ by 130 %;
            docs/estimation.md).
        substeps: RK4 sub-steps per sample (default 2).
    """

    window: int = 25
    cq: float = 10.0
    cv: float = 0.1
    cp: float = 10.0
    ca: float = 0.5
    params: ExoParams = field(default_factory=ExoParams)
    integrator: str = "rk4"
    substeps: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.window, int) or self.window < 1:
            raise ConfigError(f"window L must be a whole number >= 1, got {self.window!r}")
        for name in ("cq", "cv", "cp"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"weight {name} must be >= 0, got {value}")
        if not (math.isfinite(self.ca) and self.ca > 0):
            raise ConfigError(
                f"torque weight ca must be > 0 (it keeps each window's problem well posed), got {self.ca}"
            )
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"unknown integrator {self.integrator!r}: choose one of {', '.join(INTEGRATORS)}")
        if self.substeps < 1:
            raise ConfigError(f"substeps must be >= 1, got {self.substeps}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["params"] = self.params.to_dict()
        return d

    @classmethod
    def from_toml(cls, path: str | Path, **overrides: Any) -> EstimatorConfig:
        """Read `[estimator]` and `[params]` tables (keys as the field names) from a TOML file;
        keyword overrides win. Unknown keys are an error."""
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"cannot read parameters file {path}: {exc}") from exc
        est = dict(data.get("estimator", {}))
        par = dict(data.get("params", {}))
        known_e = {f.name for f in fields(cls)} - {"params"}
        known_p = {f.name for f in fields(ExoParams)}
        for key in est:
            if key not in known_e:
                raise ConfigError(f"{path}: unknown [estimator] key {key!r}; known: {', '.join(sorted(known_e))}")
        for key in par:
            if key not in known_p:
                raise ConfigError(f"{path}: unknown [params] key {key!r}; known: {', '.join(sorted(known_p))}")
        params = ExoParams(**{**par, **overrides.pop("params", {})})
        return cls(**{**est, **overrides}, params=params)
