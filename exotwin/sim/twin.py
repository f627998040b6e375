"""The digital twin: a person walking in the hip exoskeleton, stepped in MuJoCo.

Timing. Physics runs at `physics_hz` (1 kHz), sensing and control at `control_hz` (100 Hz);
the ratio must be a whole number n. The observation of tick k is sensed at t_k = k / control_hz
(MuJoCo computes sensors at the start of physics step n k). The command chosen from it acts on
steps n k + 1 ... n k + n: the actuation has one physics step (1 ms) of latency, so the sample at
t_k is never influenced by the command computed from it. Each tick is one call of
`mujoco.rollout` over n steps (the loop stays in C); the person's servo targets change at every
physics step, the exoskeleton command once per tick.

The person. Each joint's servo (models/human/human.xml) produces
    tau = kp (q_plan - q) + kd (qd_plan - qd) + tau_ff,
where tau_ff is the inverse dynamics of the person's own body along the plan (with the planned
ground reaction forces), computed at the control rate by `mj_inverse` and interpolated. The
servo force is the person's joint torque, the human-effort measure. The pelvis servos stand for
the treadmill and the prescribed pelvis path.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
from mujoco import rollout

from exotwin import __version__
from exotwin.errors import ConfigError
from exotwin.gait.planner import PLAN_JOINTS, GaitPlan, GaitPlanner, Terrain
from exotwin.gait.schedule import SpeedSchedule
from exotwin.gait.subject import Subject
from exotwin.sim.scene import ANKLE_HEIGHT_PER_H, EXO_PREFIX, CouplingParams, build_scene, compile_scene
from exotwin.sim.sensors import N_SENSED, SensorConfig, SensorModel
from exotwin.types import TWIN_BODY_FRAMES

__all__ = ["AK80_9_NO_LOAD_SPEED_RAD_S", "Twin", "TwinConfig", "TwinSample", "TwinTrace"]

FloatArray = npt.NDArray[np.float64]
AK80_9_NO_LOAD_SPEED_RAD_S = 60.0
"""570 rpm output at 48 V (shared/reference/ak80-9-can.md)."""

_HUMAN = "human/"
_EXO = _HUMAN + EXO_PREFIX
_BLOCK_TICKS = 100


@dataclass(frozen=True)
class TwinConfig:
    """Everything that defines a simulated run.

    Attributes:
        subject: the person.
        task: 'walk', 'run', 'sit-to-stand' or 'stand'.
        terrain: level, incline or stairs.
        schedule: treadmill speed over time.
        duration_s: planned length of the run, s.
        physics_hz: physics rate, Hz.
        control_hz: sensing, control and recording rate, Hz (must divide physics_hz).
        exo: False simulates the person alone (the paper's 'No exo' condition).
        coupling: the cuff between exoskeleton and thigh.
        sensors: sensor models.
        seed: seeds stride variability and sensor noise.
    """

    subject: Subject = field(default_factory=Subject)
    task: str = "walk"
    terrain: Terrain = field(default_factory=Terrain)
    schedule: SpeedSchedule = field(default_factory=lambda: SpeedSchedule.constant(1.0))
    duration_s: float = 10.0
    physics_hz: float = 1000.0
    control_hz: float = 100.0
    exo: bool = True
    coupling: CouplingParams = field(default_factory=CouplingParams)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.control_hz > 0 or not self.physics_hz > 0:
            raise ConfigError("physics_hz and control_hz must be positive")
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"control rate {self.control_hz:g} Hz must divide the physics rate {self.physics_hz:g} Hz "
                f"(e.g. --rate 100, 200, 250, 500 with 1 kHz physics)"
            )
        if not 0 < self.duration_s <= 24 * 3600:
            raise ConfigError(f"duration must be in (0, 86400] s, got {self.duration_s}")

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(self.physics_hz / self.control_hz)

    def to_dict(self) -> dict[str, Any]:
        """Plain-types settings for the recording's metadata."""
        return {
            "exotwin_version": __version__,
            "seed": self.seed,
            "subject": self.subject.to_dict(),
            "task": self.task,
            "terrain": str(self.terrain),
            "schedule": str(self.schedule),
            "duration_s": self.duration_s,
            "physics_hz": self.physics_hz,
            "control_hz": self.control_hz,
            "exo": self.exo,
            "coupling": asdict(self.coupling),
            "noise": self.sensors.enabled,
            "latency_samples": self.sensors.latency_samples,
        }


@dataclass(frozen=True)
class TwinSample:
    """One tick of the twin: what the sensors report and the ground truth.

    Arrays are (left, right) unless stated. IMU arrays are (3, 3): IMU (thigh_left,
    thigh_right, torso) x axis (x, y, z), in the IMU frame. Without the exoskeleton the sensed
    fields are NaN and the interaction torque is 0.
    """

    time_s: float
    accel_imu_m_s2: FloatArray
    gyro_imu_rad_s: FloatArray
    motor_angle_rad: FloatArray
    motor_velocity_rad_s: FloatArray
    motor_torque_nm: FloatArray
    human_angle_rad: FloatArray  # (4,): hip_left, hip_right, knee_left, knee_right
    human_velocity_rad_s: FloatArray  # (4,)
    human_torque_nm: FloatArray  # (4,)
    interaction_torque_nm: FloatArray  # (2,): torque of the exoskeleton on the person, flexion +
    phase: FloatArray  # (2,)
    speed_m_s: float
    body_pos_m: FloatArray  # (B, 3) world positions of TWIN_BODY_FRAMES (NaN for the exo without it)
    body_quat_wxyz: FloatArray  # (B, 4) world orientations, MuJoCo order w, x, y, z


@dataclass(frozen=True)
class TwinTrace:
    """Many ticks of the twin: the fields of TwinSample stacked along a leading axis of T."""

    time_s: FloatArray
    accel_imu_m_s2: FloatArray
    gyro_imu_rad_s: FloatArray
    motor_angle_rad: FloatArray
    motor_velocity_rad_s: FloatArray
    motor_torque_nm: FloatArray
    human_angle_rad: FloatArray
    human_velocity_rad_s: FloatArray
    human_torque_nm: FloatArray
    interaction_torque_nm: FloatArray
    phase: FloatArray
    speed_m_s: FloatArray
    body_pos_m: FloatArray
    body_quat_wxyz: FloatArray

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def sample(self, i: int) -> TwinSample:
        """Row `i` as a TwinSample."""
        fields = {k: (float(v[i]) if k in ("time_s", "speed_m_s") else v[i]) for k, v in vars(self).items()}
        return TwinSample(**fields)  # type: ignore[arg-type]

    @staticmethod
    def from_samples(samples: list[TwinSample]) -> TwinTrace:
        """Stack samples into a trace."""
        return TwinTrace(**{k: np.stack([np.asarray(vars(s)[k]) for s in samples]) for k in vars(samples[0])})

    @staticmethod
    def concatenate(traces: list[TwinTrace]) -> TwinTrace:
        """Join traces in time order."""
        return TwinTrace(**{k: np.concatenate([vars(t)[k] for t in traces]) for k in vars(traces[0])})


def _limit_one(torque_nm: float, velocity_rad_s: float, limit_nm: float) -> float:
    """AK80-9 output torque limit: +-limit, and when motoring (torque and velocity of one sign)
    the torque-speed line limit * (1 - |v| / 60 rad/s); braking is not derated."""
    out = min(max(torque_nm, -limit_nm), limit_nm)
    if out * velocity_rad_s > 0.0:
        cap = limit_nm * max(1.0 - abs(velocity_rad_s) / AK80_9_NO_LOAD_SPEED_RAD_S, 0.0)
        out = min(abs(out), cap) * (1.0 if out > 0 else -1.0)
    return out


class Twin:
    """The MuJoCo twin of one run.

    Args:
        config: what to simulate.

    Example:
        >>> twin = Twin(TwinConfig(duration_s=2.0))
        >>> first = twin.reset()
        >>> later = twin.step(0.0, 0.0)   # one control period with zero motor torque
    """

    def __init__(self, config: TwinConfig | None = None) -> None:
        self.config = config or TwinConfig()
        cfg = self.config
        self.mjcf_model = build_scene(cfg.subject, cfg.terrain, cfg.exo, cfg.coupling)
        self.model = compile_scene(self.mjcf_model)
        m = self.model
        # the device's weight goes to the ground through the person's feet (planned GRF)
        self.exo_mass_kg = 0.0
        if cfg.exo:
            waist = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, _EXO + "waist")
            if waist < 0:
                raise ConfigError("the composed scene has no exoskeleton waist body")
            self.exo_mass_kg = float(m.body_subtreemass[waist])
        self.planner = GaitPlanner(cfg.subject, cfg.task, cfg.terrain, cfg.schedule, cfg.duration_s, cfg.seed,
                                   carried_mass_kg=self.exo_mass_kg)  # fmt: skip
        m.opt.timestep = 1.0 / cfg.physics_hz
        self.data = mujoco.MjData(m)
        self._inv_data = mujoco.MjData(m)
        self._n = cfg.substeps
        self._dt = m.opt.timestep
        self._sensor_model = SensorModel(cfg.sensors, cfg.control_hz)
        self._index()
        self._state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
        self._nstate = mujoco.mj_stateSize(m, self._state_spec)
        self._ncontrol = mujoco.mj_stateSize(m, self._control_spec)
        self._roller = rollout.Rollout(nthread=0)
        self._buffers: dict[tuple[str, int], FloatArray] = {}
        self._state = np.zeros((1, self._nstate))
        self._tick = 0
        self._block_start = -1
        self._block_controls = np.zeros((0, self._ncontrol))
        self._block_plan: GaitPlan | None = None

    # -- indices ---------------------------------------------------------------------------
    def _index(self) -> None:
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, _HUMAN + n) for n in PLAN_JOINTS]
        self._plan_qpos = np.array([m.jnt_qposadr[j] for j in jid])
        self._plan_dof = np.array([m.jnt_dofadr[j] for j in jid])
        act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, _HUMAN + n) for n in PLAN_JOINTS]
        self._plan_act = np.array(act)
        self._kp = m.actuator_gainprm[act, 0].copy()
        self._kd = -m.actuator_biasprm[act, 2].copy()
        self._feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, _HUMAN + f"foot_{s}") for s in ("left", "right")]
        self._root_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, _HUMAN + "torso")
        h = self.config.subject.height_m
        # foot length (Winter 0.152 H), heel 0.2 lf behind the ankle, sole ANKLE_HEIGHT below it
        self._foot_geometry = (0.152 * h, -0.2 * 0.152 * h, -ANKLE_HEIGHT_PER_H * h)
        if self.config.exo:
            ej = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, _EXO + f"hip_{s}") for s in ("left", "right")]
            self._exo_qpos = np.array([m.jnt_qposadr[j] for j in ej])
            self._exo_dof = np.array([m.jnt_dofadr[j] for j in ej])
            self._exo_act = np.array(
                [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, _EXO + f"hip_{s}") for s in ("left", "right")]
            )
            self.torque_limit_nm = float(m.actuator_ctrlrange[self._exo_act[0], 1])
        self._hip_in_plan = np.array([PLAN_JOINTS.index("hip_left"), PLAN_JOINTS.index("hip_right")])

        def sensor(name: str) -> list[int]:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sid < 0:
                raise ConfigError(f"sensor {name!r} is missing from the composed scene")
            a = int(m.sensor_adr[sid])
            return list(range(a, a + int(m.sensor_dim[sid])))

        def sensors(names: list[str]) -> npt.NDArray[np.int64]:
            return np.array([i for n in names for i in sensor(n)], dtype=np.int64)

        joints = ("hip_left", "hip_right", "knee_left", "knee_right")
        self._s_human_q = sensors([_HUMAN + f"{j}_pos" for j in joints])
        self._s_human_v = sensors([_HUMAN + f"{j}_vel" for j in joints])
        self._s_human_t = sensors([_HUMAN + f"{j}_torque" for j in joints])
        human_bodies = ("torso", "thigh_left", "shank_left", "foot_left", "thigh_right", "shank_right", "foot_right")
        exo_bodies = ("waist", "thigh_left", "thigh_right") if self.config.exo else ()
        names = [_HUMAN + f"pose_{b}" for b in human_bodies] + [_EXO + f"pose_{b}" for b in exo_bodies]
        self._s_pose_pos = sensors([n + "_pos" for n in names])
        self._s_pose_quat = sensors([n + "_quat" for n in names])
        if self.config.exo:
            imus = ("imu_thigh_left", "imu_thigh_right", "imu_torso")
            sides = ("left", "right")
            self._s_ideal = sensors(
                [_EXO + f"{i}_accel" for i in imus]
                + [_EXO + f"{i}_gyro" for i in imus]
                + [_EXO + f"hip_{s}_pos" for s in sides]
                + [_EXO + f"hip_{s}_vel" for s in sides]
                + [_EXO + f"hip_{s}_torque" for s in sides]
            )
            assert self._s_ideal.shape == (N_SENSED,)
            self._s_cuff_q = sensors([_HUMAN + f"cuff_{s}_pos" for s in sides])
            self._s_cuff_v = sensors([_HUMAN + f"cuff_{s}_vel" for s in sides])

    # -- plan -> controls --------------------------------------------------------------------
    def _feedforward(self, plan: GaitPlan, rows: npt.NDArray[np.int64]) -> tuple[FloatArray, FloatArray]:
        """Inverse dynamics of the planned motion and the ground reaction wrenches, at plan rows.

        Each foot's ground reaction force acts at its centre of pressure (rolling from heel to
        toe with stance progress) and points at the whole-body centre of mass, with the planned
        vertical magnitude. Returns tau_ff (R, 9) in PLAN_JOINTS order (qfrc_inverse - J_p' F)
        and the wrenches (R, 2, 6) at each foot's centre of mass (xfrc_applied layout).
        """
        m, d = self.model, self._inv_data
        out = np.zeros((len(rows), len(PLAN_JOINTS)))
        wrench = np.zeros((len(rows), 2, 6))
        jac = np.zeros((3, m.nv))
        qpos_idx, dof_idx = self._plan_qpos, self._plan_dof
        cols = np.arange(len(PLAN_JOINTS))
        if self.config.exo:  # the exo follows the person exactly: no cuff load in the plan
            qpos_idx = np.concatenate([qpos_idx, self._exo_qpos])
            dof_idx = np.concatenate([dof_idx, self._exo_dof])
            cols = np.concatenate([cols, self._hip_in_plan])
        q, qd, qdd = plan.q[rows][:, cols], plan.qd[rows][:, cols], plan.qdd[rows][:, cols]
        fz_all, progress = plan.grf_vertical_n[rows], plan.stance_progress[rows]
        lf, heel, sole_z = self._foot_geometry
        for r in range(len(rows)):
            d.qpos[qpos_idx] = q[r]
            d.qvel[dof_idx] = qd[r]
            d.qacc[dof_idx] = qdd[r]
            mujoco.mj_inverse(m, d)
            tau = d.qfrc_inverse.copy()
            com = d.subtree_com[self._root_body]
            for k, body in enumerate(self._feet):
                fz = fz_all[r, k]
                if fz <= 0.0:
                    continue
                local = np.array([heel + progress[r, k] * 0.85 * lf, 0.0, sole_z])
                cop = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
                lean = (com[0] - cop[0]) / max(com[2] - cop[2], 0.2)
                force = np.array([fz * lean, 0.0, fz])
                mujoco.mj_jac(m, d, jac, None, cop, body)
                tau -= force @ jac
                wrench[r, k, :3] = force
                arm = cop - d.xipos[body]  # torque about the foot's COM (np.cross is slow here)
                wrench[r, k, 3] = arm[1] * force[2] - arm[2] * force[1]
                wrench[r, k, 4] = arm[2] * force[0] - arm[0] * force[2]
                wrench[r, k, 5] = arm[0] * force[1] - arm[1] * force[0]
            out[r] = tau[self._plan_dof]
        return out, wrench

    def _prepare_block(self, block: int) -> None:
        """Controls for physics steps [block * B * n, (block + 1) * B * n]."""
        n, b = self._n, _BLOCK_TICKS
        j0 = block * b * n
        steps = np.arange(j0, j0 + b * n + 1)
        t = steps / self.config.physics_hz  # exact decimal times (0.35, not 0.35000000000000003)
        if t[-1] > self.planner.horizon_s:
            raise ConfigError(
                f"the run is longer than the planned duration {self.config.duration_s:g} s: raise duration_s"
            )
        plan = self.planner.evaluate(t)
        knots = np.arange(0, b * n + 1, n)
        ff_knots, wrench_knots = self._feedforward(plan, knots)
        rows = np.arange(len(steps))
        ff = np.stack([np.interp(rows, knots, ff_knots[:, c]) for c in range(len(PLAN_JOINTS))], axis=1)
        controls = np.zeros((len(steps), self._ncontrol))
        controls[:, self._plan_act] = plan.q + (self._kd * plan.qd + ff) / self._kp
        nu = self.model.nu
        for k, body in enumerate(self._feet):
            for c in range(6):
                controls[:, nu + 6 * body + c] = np.interp(rows, knots, wrench_knots[:, k, c])
        self._block_start = j0
        self._block_controls = controls
        self._block_plan = plan

    def _controls(self, first_step: int, count: int) -> tuple[FloatArray, GaitPlan, int]:
        """Control rows for `count` physics steps from `first_step` (inside one plan block),
        the block's plan and the row of `first_step` in it."""
        per_block = _BLOCK_TICKS * self._n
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
        cfg = self.config
        s = cfg.seed if seed is None else seed
        self._sensor_model.reset(np.random.default_rng(np.random.SeedSequence([int(s), cfg.subject.index, 0x5E5])))
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._block_start = -1
        plan0 = self.planner.evaluate(np.array([0.0]))
        d.qpos[self._plan_qpos] = plan0.q[0]
        d.qvel[self._plan_dof] = plan0.qd[0]
        if cfg.exo:
            d.qpos[self._exo_qpos] = plan0.q[0, self._hip_in_plan]
            d.qvel[self._exo_dof] = plan0.qd[0, self._hip_in_plan]
        mujoco.mj_getState(m, d, self._state[0], self._state_spec)
        self._warmstart = np.zeros((1, m.nv))
        self._tick = 0
        return self._advance(0, 1, np.zeros(2)).sample(0)

    def step(self, torque_left_nm: float, torque_right_nm: float) -> TwinSample:
        """Apply output torques (N·m, flexion +) for one control period; returns the next sample.

        The command is clipped to the actuator's +-18 N·m and to the AK80-9 torque-speed line
        (no motoring torque beyond the 60 rad/s no-load speed) at the tick's start velocity.
        """
        self._require_reset()
        cmd = np.array([torque_left_nm, torque_right_nm], dtype=float)
        if not np.all(np.isfinite(cmd)):
            raise ConfigError(f"motor torque must be finite, got {cmd.tolist()}")
        if self.config.exo:
            cmd = self._limit(cmd, self._state[0, 1 + self.model.nq + self._exo_dof])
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
            done_in_block = self._tick % _BLOCK_TICKS
            count = min(remaining, _BLOCK_TICKS - done_in_block)
            first = self._tick * self._n + 1
            self._tick += count
            out.append(self._advance(first, count * self._n, np.zeros(2)))
            remaining -= count
        return TwinTrace.concatenate(out)

    def _require_reset(self) -> None:
        if self._block_start < 0:
            raise ConfigError("call reset() before stepping the twin")

    def _limit(self, cmd: FloatArray, velocity: FloatArray) -> FloatArray:
        """The actuator limits applied to commands `cmd` at velocities `velocity` (arrays)."""
        return np.array(
            [_limit_one(float(c), float(v), self.torque_limit_nm) for c, v in zip(cmd, velocity, strict=True)]
        )

    def _advance(self, first_step: int, count: int, cmd: FloatArray) -> TwinTrace:
        """Roll out `count` physics steps with exo command `cmd`; sample every n-th step."""
        controls, plan, row0 = self._controls(first_step, count)
        if self.config.exo:
            controls[:, self._exo_act] = cmd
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
        return self._trace(sensordata[0, rows], plan, row0 + rows)

    def _buffer(self, name: str, count: int, width: int) -> FloatArray:
        """Reused rollout output arrays (allocation per tick is measurable at 100 Hz)."""
        key = (name, count)
        buf = self._buffers.get(key)
        if buf is None:
            buf = self._buffers[key] = np.empty((1, count, width))
        return buf

    def _trace(self, sd: FloatArray, plan: GaitPlan, rows: npt.NDArray[np.int64]) -> TwinTrace:
        t = sd.shape[0]
        if self.config.exo:
            kp, kd = self.config.coupling.stiffness_nm_rad, self.config.coupling.damping_nms_rad
            interaction = -(kp * sd[:, self._s_cuff_q] + kd * sd[:, self._s_cuff_v])
            sensed = self._sensor_model.apply(sd[:, self._s_ideal])
        else:
            interaction = np.zeros((t, 2))
            sensed = np.full((t, N_SENSED), np.nan)
        return TwinTrace(
            time_s=plan.time_s[rows],
            accel_imu_m_s2=sensed[:, 0:9].reshape(t, 3, 3),
            gyro_imu_rad_s=sensed[:, 9:18].reshape(t, 3, 3),
            motor_angle_rad=sensed[:, 18:20],
            motor_velocity_rad_s=sensed[:, 20:22],
            motor_torque_nm=sensed[:, 22:24],
            human_angle_rad=sd[:, self._s_human_q],
            human_velocity_rad_s=sd[:, self._s_human_v],
            human_torque_nm=sd[:, self._s_human_t],
            interaction_torque_nm=interaction,
            phase=plan.phase[rows],
            speed_m_s=plan.speed_m_s[rows],
            body_pos_m=self._poses(sd, self._s_pose_pos, 3, t),
            body_quat_wxyz=self._poses(sd, self._s_pose_quat, 4, t),
        )

    def _poses(self, sd: FloatArray, idx: npt.NDArray[np.int64], width: int, t: int) -> FloatArray:
        out = np.full((t, len(TWIN_BODY_FRAMES), width), np.nan)
        n = len(idx) // width
        out[:, :n] = sd[:, idx].reshape(t, n, width)
        return out

    @property
    def time_s(self) -> float:
        """Time of the latest sample, s."""
        return self._tick / self.config.control_hz
