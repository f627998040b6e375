"""Quiet standing's demand on the muscles: each foot loaded under its ankle, the published knee and hip."""

from __future__ import annotations

import mujoco
import numpy as np

from exotwin.sim import TwinConfig, make_twin
from exotwin.sim.sensors import SensorConfig
from exotwin.sim.twin3d import Twin3D


def test_standing_needs_the_calves_and_little_else():
    twin = make_twin(TwinConfig(person="myoleg", muscles=True, task="stand", duration_s=1.2,
                                sensors=SensorConfig(enabled=False)))  # fmt: skip
    assert isinstance(twin, Twin3D) and twin.muscles is not None
    twin.reset()
    twin.run_zero_torque(100)
    mt = twin.muscle_trace
    assert mt is not None
    demand = dict(zip(twin.muscles.coordinates, np.abs(mt.demand_nm[20:]).mean(0), strict=True))
    signed = dict(zip(twin.muscles.coordinates, mt.demand_nm[20:].mean(0), strict=True))
    for side in ("l", "r"):
        # ankles under the hips, each foot loaded under its ankle: the frontal moments are the
        # legs' own small offsets (the present sole-axis centre of pressure needs about 10 N·m)
        assert demand[f"hip_adduction_{side}"] < 3.0
        assert demand[f"subtalar_angle_{side}"] < 3.0
        # plantarflexion: the calves hold the mass, Rajagopal's passive soleus most of it (docs/physiology.md)
        assert -15.0 < signed[f"ankle_angle_{side}"] < -0.5
        assert demand[f"knee_angle_{side}"] < 8.0  # the vasti against the passive knee flexors only
    assert mt.gross_w_kg[20:].mean() < 2.0  # 1.83 W/kg here, with Rajagopal's passive forces
    m, d = twin.model, mujoco.MjData(twin.model)
    q, qd = twin._block_targets
    twin.drive.set_state(d, q[-1], qd[-1])
    mujoco.mj_kinematics(m, d)
    ground = twin.drive.last_ground[-1]
    for k, side in enumerate(("l", "r")):
        assert abs(ground[k, 4] - d.xpos[m.body(f"talus_{side}").id, 1]) < 0.01  # under the ankle
