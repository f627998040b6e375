"""The digital twin: a person walking in the hip exoskeleton, stepped in MuJoCo.

Timing. Physics runs at `physics_hz` (1 kHz), sensing and control at `control_hz` (100 Hz);
the ratio must be a whole number n. The observation of tick k is sensed at t_k = k / control_hz
(MuJoCo computes sensors at the start of physics step n k; the IMU channels are its DLPF's output
then, run over every physics step, `exotwin.sim.sensors`). The command chosen from it acts on
steps n k + 1 ... n k + n: the actuation has one physics step (1 ms) of latency, so the sample at
t_k is never influenced by the command computed from it. Each tick is one call of
`mujoco.rollout` over n steps (the loop stays in C); the person's servo targets change at every
physics step, the exoskeleton command once per tick.

The person (`exotwin.sim.person`). Each joint's servo tracks the plan with the inverse dynamics
of the person's own body as feed-forward, computed at the control rate and interpolated; the
servo force is the person's joint torque, the human-effort measure. The pelvis servos stand for
the treadmill and the prescribed pelvis path. The plan and the controls are prepared in blocks
of `block_ticks` ticks (20, 0.2 s).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import numpy.typing as npt
from mujoco import rollout

from exotwin.constants import AK80_9
from exotwin.errors import ConfigError
from exotwin.gait.planner import PLAN_JOINTS, GaitPlan, GaitPlanner
from exotwin.sim.actuators import TorqueLimit
from exotwin.sim.config import TwinConfig
from exotwin.sim.imu_motion import specific_force
from exotwin.sim.layout import CONTROL_SPEC, STATE_SPEC, TwinLayout
from exotwin.sim.person import Person
from exotwin.sim.scene import build_scene, compile_scene
from exotwin.sim.sensors import ACCEL, ANGLE, GYRO, N_SENSED, TORQUE, VELOCITY, SensorConfig, SensorModel
from exotwin.sim.trace import TwinSample, TwinTrace
from exotwin.types import TWIN_BODY_FRAMES, FloatArray

__all__ = ["Twin"]


class Twin:
    """The MuJoCo twin of one run with the sagittal person (`TwinConfig(person="sagittal")`:
    planar, about 70x real time, the fast option for quick checks; `make_twin` builds either
    person's twin).

    Args:
        config: what to simulate; its `person` must be 'sagittal' (default: the sagittal
            person's `TwinConfig`).

    Attributes:
        config: the run.
        mjcf_model: the composed PyMJCF scene.
        model, data: the compiled scene and the rollout's data.
        layout: the twin's index arrays into `model`, looked up by name.
        planner: the person's gait planner (it carries the exoskeleton's mass).
        exo_mass_kg: mass of the exoskeleton, kg (0 without it).
        actuator: the hip actuators (the config's `exo_spec` actuator, else the AK80-9).
        torque_limit: the hip actuators' output limit (with the exo only).
        torque_limit_nm: its clip, N·m (the exo model's actuator ctrlrange; with the exo only).

    Raises:
        ConfigError: the config's person is not 'sagittal'.
        ModelError: the composed scene lacks an element the twin needs.

    Example:
        >>> twin = Twin(TwinConfig(person="sagittal", duration_s=2.0))
        >>> first = twin.reset()
        >>> later = twin.step(0.0, 0.0)   # one control period with zero motor torque
    """

    block_ticks: int = 20
    """Control ticks planned at once (0.2 s at 100 Hz): planning a block costs a tick of a few
    milliseconds, so a short block keeps a lockstep bridge's slowest tick well under its 20 ms
    deadline on a loaded machine (100 ticks took 10 ms on a quiet core, 40 on a loaded one)."""

    def __init__(self, config: TwinConfig | None = None) -> None:
        self.config = config or TwinConfig(person="sagittal")
        cfg = self.config
        if cfg.person != "sagittal":
            raise ConfigError(
                f"Twin is the sagittal person's twin: build person {cfg.person!r} with make_twin(config), "
                'or set TwinConfig(person="sagittal")'
            )
        self.mjcf_model = build_scene(cfg.subject, cfg.terrain, cfg.exo, cfg.coupling, cfg.exo_spec)
        self.model = compile_scene(self.mjcf_model)
        m = self.model
        self.layout = layout = TwinLayout.from_model(m, cfg.exo)
        self.actuator = cfg.exo_spec.actuator if cfg.exo_spec is not None else AK80_9
        # the device's weight goes to the ground through the person's feet (planned GRF)
        self.exo_mass_kg = float(m.body_subtreemass[layout.waist]) if cfg.exo else 0.0
        if cfg.exo:
            self.torque_limit_nm = float(m.actuator_ctrlrange[layout.exo_act[0], 1])
            self.torque_limit = TorqueLimit.of(self.actuator, self.torque_limit_nm)
        self.planner = GaitPlanner(cfg.subject, cfg.task, cfg.terrain, cfg.schedule, cfg.duration_s, cfg.seed,
                                   carried_mass_kg=self.exo_mass_kg)  # fmt: skip
        m.opt.timestep = 1.0 / cfg.physics_hz
        self.data = mujoco.MjData(m)
        self.person = Person(m, layout, cfg.subject.height_m)
        sensors = cfg.sensors
        if cfg.exo_spec is not None:  # the motor replies pack torque over the spec'd actuator's range
            sensors = replace(sensors, encoder=replace(sensors.encoder, torque_range_nm=self.actuator.torque_range_nm))
        self._init_rollout(sensors)

    def _init_rollout(self, sensors: SensorConfig) -> None:
        """The stepping state shared by every person: rates, the sensor model, pose rows, the
        rollout and its buffers (`self.model`, `self.layout` and `self.config` are set)."""
        m, cfg = self.model, self.config
        self._n = cfg.substeps
        self._dt = m.opt.timestep
        self._sensor_model = SensorModel(sensors, cfg.control_hz, cfg.physics_hz)
        frames = self.layout.pose_frames  # a slice where they are contiguous: faster to assign per tick
        contiguous = frames.size > 0 and np.array_equal(frames, np.arange(frames[0], frames[0] + frames.size))
        self._pose_rows = slice(int(frames[0]), int(frames[0]) + frames.size) if contiguous else frames
        self._state_spec = STATE_SPEC
        self._control_spec = CONTROL_SPEC
        self._nstate = mujoco.mj_stateSize(m, self._state_spec)
        self._ncontrol = mujoco.mj_stateSize(m, self._control_spec)
        self._roller = rollout.Rollout(nthread=0)
        self._buffers: dict[tuple[str, int], FloatArray] = {}
        self._state = np.zeros((1, self._nstate))
        self._warmstart = np.zeros((1, m.nv))
        self._tick = 0
        self._imu_velocity: FloatArray | None = None  # the IMU sites' velocities at the latest step
        self._block_start = -1
        self._block_controls = np.zeros((0, self._ncontrol))
        self._block_plan: GaitPlan | None = None

    # -- plan -> controls --------------------------------------------------------------------
    def _prepare_block(self, block: int) -> None:
        """Controls for physics steps [block * B * n, (block + 1) * B * n]."""
        n, b, lay = self._n, self.block_ticks, self.layout
        j0 = block * b * n
        steps = np.arange(j0, j0 + b * n + 1)
        t = steps / self.config.physics_hz  # exact decimal times (0.35, not 0.35000000000000003)
        if t[-1] > self.planner.horizon_s:
            raise ConfigError(
                f"the run is longer than the planned duration {self.config.duration_s:g} s: raise duration_s"
            )
        plan = self.planner.evaluate(t)
        knots = np.arange(0, b * n + 1, n)
        ff_knots, wrench_knots = self.person.feedforward(plan, knots)
        rows = np.arange(len(steps))
        ff = np.stack([np.interp(rows, knots, ff_knots[:, c]) for c in range(len(PLAN_JOINTS))], axis=1)
        controls = np.zeros((len(steps), self._ncontrol))
        controls[:, lay.plan_act_in_control] = self.person.servo_controls(plan, ff)
        for k in range(len(lay.feet)):
            for c in range(6):
                controls[:, lay.foot_wrench_in_control[k, c]] = np.interp(rows, knots, wrench_knots[:, k, c])
        self._block_start = j0
        self._block_controls = controls
        self._block_plan = plan

    def _controls(self, first_step: int, count: int) -> tuple[FloatArray, GaitPlan, int]:
        """Control rows for `count` physics steps from `first_step` (inside one plan block),
        the block's plan and the row of `first_step` in it."""
        per_block = self.block_ticks * self._n
        block = max(first_step - 1, 0) // per_block
        if self._block_start != block * per_block:
            self._prepare_block(block)
        i = first_step - self._block_start
        if i + count > self._block_controls.shape[0]:
            raise AssertionError("a rollout crossed a plan block")  # callers split at blocks
        assert self._block_plan is not None
        return self._block_controls[i : i + count].copy(), self._block_plan, i

    # -- stepping ----------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> TwinSample:
        """Start the run at t = 0 in the planned posture; returns the sample at t = 0.

        Args:
            seed: reseeds the sensor noise and bias (default: the config's seed).
        """
        cfg, lay = self.config, self.layout
        s = cfg.seed if seed is None else seed
        self._sensor_model.reset(np.random.default_rng(np.random.SeedSequence([int(s), cfg.subject.index, 0x5E5])))
        self._imu_velocity = None
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._block_start = -1
        plan0 = self.planner.evaluate(np.array([0.0]))
        d.qpos[lay.plan_qpos] = plan0.q[0]
        d.qvel[lay.plan_dof] = plan0.qd[0]
        if cfg.exo:
            d.qpos[lay.exo_qpos] = plan0.q[0, lay.hip_in_plan]
            d.qvel[lay.exo_dof] = plan0.qd[0, lay.hip_in_plan]
        mujoco.mj_getState(m, d, self._state[0], self._state_spec)
        self._warmstart = np.zeros((1, m.nv))
        self._tick = 0
        return self._advance(0, 1, np.zeros(2)).sample(0)

    def step(self, torque_left_nm: float, torque_right_nm: float) -> TwinSample:
        """Apply output torques (N·m, flexion +) for one control period; returns the next sample.

        The command is clipped to the actuator's peak torque and to its torque-speed line (no
        motoring torque beyond the no-load speed) at the tick's start velocity
        (`exotwin.sim.actuators`; the AK80-9's 18 N·m and 60 rad/s, or the `exo_spec` actuator's).

        Raises:
            ConfigError: a torque is not finite, or the twin was not reset.
        """
        self._require_reset()
        cmd = np.array([torque_left_nm, torque_right_nm], dtype=float)
        if not np.all(np.isfinite(cmd)):
            raise ConfigError(f"motor torque must be finite, got {cmd.tolist()}")
        if self.config.exo:
            cmd = self._limit(cmd, self._state[0, self.layout.exo_vel_in_state])
        self._tick += 1
        return self._advance((self._tick - 1) * self._n + 1, self._n, cmd).sample(0)

    def run_zero_torque(self, ticks: int) -> TwinTrace:
        """Advance `ticks` control periods with the motors at zero torque, in as few rollouts
        as possible (one per plan block). Gives exactly what `ticks` calls of step(0, 0) give.

        Returns:
            The samples of ticks 1 .. `ticks` after the current one.
        """
        self._require_reset()
        out = []
        remaining = int(ticks)
        while remaining > 0:
            done_in_block = self._tick % self.block_ticks
            count = min(remaining, self.block_ticks - done_in_block)
            first = self._tick * self._n + 1
            self._tick += count
            out.append(self._advance(first, count * self._n, np.zeros(2)))
            remaining -= count
        return TwinTrace.concatenate(out)

    def _require_reset(self) -> None:
        if self._block_start < 0:
            raise ConfigError("call reset() before stepping the twin")

    def _limit(self, cmd: FloatArray, velocity: FloatArray) -> FloatArray:
        """The actuator limits applied to commands `cmd` (N·m) at velocities `velocity` (rad/s)."""
        return self.torque_limit.apply(cmd, velocity)

    def _advance(self, first_step: int, count: int, cmd: FloatArray) -> TwinTrace:
        """Roll out `count` physics steps with exo command `cmd`; sample every n-th step (the
        IMU channels through the DLPF over every step)."""
        controls, plan, row0 = self._controls(first_step, count)
        if self.config.exo:
            controls[:, self.layout.exo_act_in_control] = cmd
        state, sensordata = self._roller.rollout(
            [self.model],
            [self.data],
            self._state,
            controls[None],
            control_spec=self._control_spec,
            skip_checks=True,
            nstep=count,
            initial_warmstart=self._warmstart,
            state=self._buffer("state", count, self._nstate),
            sensordata=self._buffer("sensordata", count, self.model.nsensordata),
        )
        self._state = state[:, -1].copy()  # the buffer is reused by the next rollout
        self._warmstart = self.data.qacc_warmstart[None].copy()
        rows = np.arange(count - 1, count, self._n) if count == 1 else np.arange(self._n - 1, count, self._n)
        sd = sensordata[0, rows]
        if self.config.exo:
            lay, steps = self.layout, sensordata[0]
            ideal = steps[:, lay.s_ideal[:18]].copy()
            linvel = steps[:, lay.s_imu_linvel].reshape(count, 3, 3)
            force = specific_force(linvel, steps[:, lay.s_imu_quat].reshape(count, 3, 4), self._imu_velocity,
                                   self._dt, self.model.opt.gravity)  # fmt: skip
            self._imu_velocity = linvel[-1].copy()
            ideal[:, :9] = force.reshape(count, 9)
            sd[:, lay.s_ideal[:18]] = self._sensor_model.sample_imu(ideal, rows)
        return self._trace(sd, plan, row0 + rows)

    def _buffer(self, name: str, count: int, width: int) -> FloatArray:
        """Reused rollout output arrays (allocation per tick is measurable at 100 Hz)."""
        key = (name, count)
        buf = self._buffers.get(key)
        if buf is None:
            buf = self._buffers[key] = np.empty((1, count, width))
        return buf

    def _trace(self, sd: FloatArray, plan: GaitPlan, rows: npt.NDArray[np.int64]) -> TwinTrace:
        """The trace of sensordata rows `sd` (T, nsensordata) at plan rows `rows` (T,)."""
        t, lay = sd.shape[0], self.layout
        if self.config.exo:
            kp, kd = self.config.coupling.stiffness_nm_rad, self.config.coupling.damping_nms_rad
            interaction = -(kp * sd[:, lay.s_cuff_q] + kd * sd[:, lay.s_cuff_v])
            sensed = self._sensor_model.apply(sd[:, lay.s_ideal])
        else:
            interaction = np.zeros((t, 2))
            sensed = np.full((t, N_SENSED), np.nan)
        return TwinTrace(
            time_s=plan.time_s[rows],
            accel_imu_m_s2=sensed[:, ACCEL].reshape(t, 3, 3),
            gyro_imu_rad_s=sensed[:, GYRO].reshape(t, 3, 3),
            motor_angle_rad=sensed[:, ANGLE],
            motor_velocity_rad_s=sensed[:, VELOCITY],
            motor_torque_nm=sensed[:, TORQUE],
            human_angle_rad=sd[:, lay.s_human_q],
            human_velocity_rad_s=sd[:, lay.s_human_v],
            human_torque_nm=sd[:, lay.s_human_t],
            interaction_torque_nm=interaction,
            phase=plan.phase[rows],
            speed_m_s=plan.speed_m_s[rows],
            body_pos_m=self._poses(sd, lay.s_pose_pos, 3, t),
            body_quat_wxyz=self._poses(sd, lay.s_pose_quat, 4, t),
        )

    def _poses(self, sd: FloatArray, idx: npt.NDArray[np.int64], width: int, t: int) -> FloatArray:
        """(T, len(TWIN_BODY_FRAMES), width) poses from sensordata; NaN for frames the scene lacks."""
        out = np.full((t, len(TWIN_BODY_FRAMES), width), np.nan)
        out[:, self._pose_rows] = sd[:, idx].reshape(t, self.layout.pose_frames.size, width)
        return out

    @property
    def time_s(self) -> float:
        """Time of the latest sample, s."""
        return self._tick / self.config.control_hz
