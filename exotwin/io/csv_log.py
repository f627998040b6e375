"""CSV motor logs for users whose data comes from their own microcontroller.

Format (header required, SI units, radians):

    time_s,q_left_rad,q_right_rad[,qd_left_rad_s,qd_right_rad_s]
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from exotwin.errors import RecordingError

__all__ = ["CSV_COLUMNS", "MotorLog", "read_motor_csv", "write_motor_csv"]

FloatArray = npt.NDArray[np.float64]
CSV_COLUMNS = ("time_s", "q_left_rad", "q_right_rad", "qd_left_rad_s", "qd_right_rad_s")


@dataclass(frozen=True)
class MotorLog:
    """Motor angles (and velocities if logged).

    Attributes:
        time_s: (N,) s.
        angle_rad: (N, 2) left, right, flexion positive.
        velocity_rad_s: (N, 2) or None when the log has no velocity columns.
    """

    time_s: FloatArray
    angle_rad: FloatArray
    velocity_rad_s: FloatArray | None = None


def read_motor_csv(path: str | os.PathLike[str]) -> MotorLog:
    """Read a motor CSV.

    Raises:
        RecordingError: missing file, wrong header, non-numeric rows.
    """
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"no such CSV file: {p}")
    with open(p, encoding="utf-8") as f:
        header = [h.strip() for h in f.readline().strip().split(",")]
    if tuple(header) not in (CSV_COLUMNS[:3], CSV_COLUMNS):
        raise RecordingError(
            f"{p}: header must be {','.join(CSV_COLUMNS[:3])}[,{','.join(CSV_COLUMNS[3:])}], got {','.join(header)}"
        )
    try:
        data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    except ValueError as exc:
        raise RecordingError(f"{p}: a row is not numeric ({exc}); every value must be a number") from exc
    if data.shape[1] != len(header):
        raise RecordingError(f"{p}: rows have {data.shape[1]} columns, the header {len(header)}")
    vel = data[:, 3:5] if data.shape[1] == 5 else None
    return MotorLog(data[:, 0], data[:, 1:3], vel)


def write_motor_csv(path: str | os.PathLike[str], log: MotorLog) -> None:
    """Write a motor CSV (velocity columns when the log has them)."""
    cols = [log.time_s[:, None], log.angle_rad]
    header = list(CSV_COLUMNS[:3])
    if log.velocity_rad_s is not None:
        cols.append(log.velocity_rad_s)
        header += list(CSV_COLUMNS[3:])
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(p, np.hstack(cols), delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    except OSError as exc:
        raise RecordingError(f"cannot write {p}: {exc.strerror}") from exc
