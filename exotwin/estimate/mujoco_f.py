"""A MuJoCo-backed transition f(y, T): one sample period of the exoskeleton-only MJCF.

Where the twin holds more than the paper's simple model (the AK80-9's 0.51 N·m back-drive
friction, joint damping, joint limits), the MJCF itself can serve as the estimator's model:
each transition runs the device model (models/hip_exo/scene.xml) for one sample period at its
physics rate, and the Jacobians chain MuJoCo's finite-difference transition matrices
(`mjd_transitionFD`, centred) over the physics steps. The paper's interaction model K1 qd + T0
is added as joint damping and a constant torque, so with friction switched off this transition
equals the simple model discretised by MuJoCo's integrator.

It plugs into the numpy Gauss-Newton solver (`estimate_labels(..., transition=...)`); it is
slow (Python calls per physics step) and meant for comparisons on short logs, not for hours.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
import numpy.typing as npt

from exotwin.errors import ConfigError

__all__ = ["MujocoTransition"]

FloatArray = npt.NDArray[np.float64]


class MujocoTransition:
    """f(y, T) and its Jacobians from the exoskeleton MJCF.

    Args:
        dt_s: sample period, s (a whole number of the model's physics steps).
        k1_nms_rad: the interaction model's K1, added as joint damping (paper: 3).
        t0_nm: the interaction model's T0, applied as a constant opposing torque.
        friction: keep the MJCF's back-drive friction (False: switch it off).
        path: the MJCF (default models/hip_exo/scene.xml).
        physics_dt_s: physics step, s (default 1 ms).
    """

    def __init__(
        self,
        dt_s: float,
        k1_nms_rad: float = 3.0,
        t0_nm: float = 0.0,
        friction: bool = True,
        path: str | os.PathLike[str] | None = None,
        physics_dt_s: float = 0.001,
    ) -> None:
        from exotwin.sim.scene import MODELS_DIR

        self.model = mujoco.MjModel.from_xml_path(
            os.fspath(path) if path else str(MODELS_DIR / "hip_exo" / "scene.xml")
        )
        m = self.model
        if m.nv != 2 or m.nu != 2:
            raise ConfigError("the MuJoCo transition needs the two-hip exoskeleton model (nv = nu = 2)")
        n = dt_s / physics_dt_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ConfigError(f"sample period {dt_s} s must be a whole number of physics steps of {physics_dt_s} s")
        self.substeps = round(n)
        m.opt.timestep = physics_dt_s
        m.dof_damping[:] = m.dof_damping + k1_nms_rad
        if not friction:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT  # labels may ask for any angle
        m.actuator_ctrllimited[:] = 0  # the estimator's torque is not clipped
        self.t0_nm = t0_nm
        self.data = mujoco.MjData(m)
        self._A = np.zeros((4, 4))
        self._B = np.zeros((4, 2))

    def __call__(
        self, y: FloatArray, torque_nm: FloatArray, jacobians: bool = True
    ) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
        """Step hip states y (B, 2) = [q, qd] under torques (B,): y_next (B, 2), A (B, 2, 2),
        B (B, 2). Two hip-states share each MuJoCo evaluation (the model's two hips)."""
        m, d = self.model, self.data
        nb = y.shape[0]
        out = np.empty((nb, 2))
        A_out = np.empty((nb, 2, 2)) if jacobians else None
        B_out = np.empty((nb, 2)) if jacobians else None
        for i in range(0, nb, 2):
            idx = [i, i + 1] if i + 1 < nb else [i]
            k = len(idx)
            mujoco.mj_resetData(m, d)
            d.qpos[:k] = y[idx, 0]
            d.qvel[:k] = y[idx, 1]
            d.ctrl[:k] = torque_nm[idx] - self.t0_nm
            At = np.eye(4)
            Bt = np.zeros((4, 2))
            for _ in range(self.substeps):
                if jacobians:
                    mujoco.mjd_transitionFD(m, d, 1e-7, True, self._A, self._B, None, None)
                    Bt = self._A @ Bt + self._B
                    At = self._A @ At
                mujoco.mj_step(m, d)
            out[idx, 0] = d.qpos[:k]
            out[idx, 1] = d.qvel[:k]
            if jacobians:
                assert A_out is not None and B_out is not None
                for j, row in enumerate(idx):
                    # state order in MuJoCo's matrices: (qpos-tangent 2, qvel 2)
                    A_out[row] = At[np.ix_([j, 2 + j], [j, 2 + j])]
                    B_out[row] = Bt[[j, 2 + j], j]
        return out, A_out, B_out
