"""SimBackend: the Backend contract on the MuJoCo twin."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

from exotwin.backends.base import Backend
from exotwin.errors import BackendError
from exotwin.sim import Twin, TwinConfig, TwinSample, make_twin
from exotwin.types import ImuReading, MotorReading, Observation, TorqueCommand

if TYPE_CHECKING:
    from exotwin.io import Recorder

__all__ = ["SimBackend", "observation_from_sample"]


def observation_from_sample(sample: TwinSample) -> Observation:
    """The Observation a controller sees from one twin sample (sensed values only)."""
    a, g = sample.accel_imu_m_s2, sample.gyro_imu_rad_s
    q, qd, tau = sample.motor_angle_rad, sample.motor_velocity_rad_s, sample.motor_torque_nm
    imus = [ImuReading(tuple(a[i]), tuple(g[i])) for i in range(3)]
    return Observation(
        time_s=sample.time_s,
        thigh_left=imus[0],
        thigh_right=imus[1],
        torso=imus[2],
        hip_left=MotorReading(float(q[0]), float(qd[0]), float(tau[0])),
        hip_right=MotorReading(float(q[1]), float(qd[1]), float(tau[1])),
    )


class SimBackend(Backend):
    """The twin as a backend: each `command` advances the simulation by one control period.

    Args:
        config: the run (the person, task, terrain, rates, sensors); must include the exo
            (default `TwinConfig()`: the default person, MyoLeg).

    Attributes:
        twin: the underlying Twin; `last_sample` holds the ground truth of the latest tick.
    """

    def __init__(self, config: TwinConfig | None = None) -> None:
        super().__init__()
        config = config or TwinConfig()
        if not config.exo:
            raise BackendError("SimBackend needs the exoskeleton (exo=True): without it there are no sensors or motors")
        self.twin: Twin = make_twin(config)
        self.last_sample: TwinSample | None = None

    @property
    def human_joints(self) -> tuple[str, ...] | None:
        """The joints of /human/joint_states when they are not the sagittal person's (the MyoLeg
        person's 20 servo joints), else None."""
        return getattr(self.twin, "human_joints", None)

    @property
    def muscle_names(self) -> tuple[str, ...] | None:
        """The muscles of /human/muscles when the twin has muscles (`TwinConfig.muscles`), else None."""
        muscles = getattr(self.twin, "muscles", None)
        return None if muscles is None else tuple(muscles.names)

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.twin.config.control_hz

    def _reset(self, seed: int | None) -> Observation:
        self.last_sample = self.twin.reset(seed)
        return observation_from_sample(self.last_sample)

    def _read(self) -> Observation:
        if self.last_sample is None:
            raise BackendError("read() before reset(): call reset() first")
        return observation_from_sample(self.last_sample)

    def _send(self, command: TorqueCommand) -> None:
        if self.last_sample is None or self._closing:
            return  # the twin applies a command only when stepped, and it is not stepped again
        if self.twin.time_s + self.control_period_s > self.twin.config.duration_s + 1e-9:
            raise BackendError(
                f"the simulated run is {self.twin.config.duration_s:g} s long; create the backend with a longer duration_s"
            )
        self.last_sample = self.twin.step(command.left_nm, command.right_nm)

    def _release(self) -> None:
        self.last_sample = None

    def record_extras(self, recorder: object, stamp_ns: int) -> None:
        """The twin's truth for the tick: human joints, interaction torque, gait phase (and the
        muscles and metabolic power of a twin with muscles).

        Args:
            recorder: an `exotwin.io.Recorder` (anything else is ignored).
            stamp_ns: the tick's time stamp, ns.
        """
        s = self.last_sample
        if s is None or not hasattr(recorder, "write_joints"):
            return
        rec = cast("Recorder", recorder)
        rec.write_joints("/exo/interaction", stamp_ns, effort=s.interaction_torque_nm)
        rec.write_joints("/human/joint_states", stamp_ns, s.human_angle_rad, s.human_velocity_rad_s, s.human_torque_nm)
        rec.write_joints("/gait/phase", stamp_ns, position=s.phase)
        muscles = getattr(self.twin, "muscle_trace", None)
        if muscles is not None and hasattr(rec, "write_muscles") and len(muscles):
            rec.write_muscles(muscles, stamp_ns)

    @property
    def ground_truth(self) -> TwinSample:
        """The latest tick's full twin sample (human torques, interaction, phase)."""
        if self.last_sample is None:
            raise BackendError("no sample yet: call reset() first")
        return self.last_sample
