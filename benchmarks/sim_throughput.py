"""The twin's real-time factor and the recording reader's speed, each against a baseline
measured in the same run, on one core.

    .venv/bin/python benchmarks/sim_throughput.py [--seconds 60] [--read-minutes 10]

Twin: full scene (person + exoskeleton + cuffs), 1 kHz physics, 100 Hz sensing with sensor
models. Baseline: bare physics, one `mj_step` per physics step from Python with controls
precomputed (no planning, no feedforward, no sensor models): the cost of the physics alone, so
the ratio shows what the twin's planning and sensing add. Goal: >= 50x real time.

Reader: a recording of the twin read into arrays by `exotwin.io.read_recording`, against
decoding every message with `mcap` + `mcap-ros2-support`. Goal: one hour of 100 Hz recording in
<= 5 s (projected linearly from the measured length).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from exotwin.gait import SpeedSchedule  # noqa: E402
from exotwin.io import Recorder, read_recording  # noqa: E402
from exotwin.sim import Twin, TwinConfig  # noqa: E402


def naive_loop(cfg: TwinConfig, seconds: float) -> float:
    """Wall time of a per-physics-step Python loop on the same model and plan."""
    twin = Twin(cfg)
    twin.reset()
    m, d = twin.model, twin.data
    mujoco.mj_setState(m, d, twin._state[0], twin._state_spec)
    n = int(seconds * cfg.physics_hz)
    rows = twin.block_ticks * twin._n - 1  # one plan block (after its first step): reuse its rows cyclically
    controls, _, _ = twin._controls(1, rows)
    nu = m.nu
    sensor = np.zeros(m.nsensordata)
    t0 = time.perf_counter()
    for j in range(n):
        row = controls[j % rows]
        d.ctrl[:] = row[:nu]
        d.xfrc_applied[:] = row[nu:].reshape(-1, 6)
        mujoco.mj_step(m, d)
        if j % 10 == 0:
            sensor[:] = d.sensordata
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per measurement")
    ap.add_argument("--read-minutes", type=float, default=10.0, help="length of the recording to read")
    args = ap.parse_args()
    sim_s = args.seconds
    cfg = TwinConfig(
        person="sagittal", schedule=SpeedSchedule.constant(1.2), duration_s=max(sim_s, args.read_minutes * 60) + 1
    )

    base = naive_loop(cfg, sim_s)
    twin = Twin(cfg)
    twin.reset()
    t0 = time.perf_counter()
    twin.run_zero_torque(int(sim_s * 100))
    block = time.perf_counter() - t0
    twin = Twin(cfg)
    twin.reset()
    t0 = time.perf_counter()
    for _ in range(int(sim_s * 100)):
        twin.step(0.5, -0.5)
    tick = time.perf_counter() - t0
    print(f"twin, 1 kHz physics / 100 Hz sensing, {sim_s:g} s simulated, one core:")
    print(f"  baseline: bare mj_step loop          {sim_s / base:7.1f}x real time")
    print(f"  exotwin, zero torque (block rollout) {sim_s / block:7.1f}x real time  ({base / block:.2f}x the baseline)")
    print(f"  exotwin, closed loop (step per tick) {sim_s / tick:7.1f}x real time  ({base / tick:.2f}x the baseline)")
    print(f"  goal >= 50x real time: {'met' if sim_s / block >= 50 and sim_s / tick >= 50 else 'NOT met'}")

    minutes = args.read_minutes
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "read.mcap"
        twin = Twin(cfg)
        twin.reset()
        t0 = time.perf_counter()
        with Recorder(path, cfg.to_dict()) as rec:
            for _ in range(int(minutes * 60)):
                rec.write_twin(twin.run_zero_torque(100), np.zeros((100, 2)))
        write = time.perf_counter() - t0
        t0 = time.perf_counter()
        r = read_recording(path)
        ours = time.perf_counter() - t0
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        t0 = time.perf_counter()
        count = 0
        with open(path, "rb") as f:
            for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                count += 1
        ref = time.perf_counter() - t0
        size_mb = path.stat().st_size / 1e6
    scale = 60.0 / minutes
    print(f"recording, {minutes:g} min at 100 Hz ({len(r)} ticks, {count} messages, {size_mb:.1f} MB, "
          f"simulated and written in {write:.1f} s):")  # fmt: skip
    print(f"  baseline: mcap + mcap-ros2 decode    {ref:7.2f} s  -> {ref * scale:6.1f} s per hour")
    print(
        f"  exotwin read_recording               {ours:7.2f} s  -> {ours * scale:6.1f} s per hour  ({ref / ours:.0f}x the baseline)"
    )
    print(f"  goal <= 5 s per hour: {'met' if ours * scale <= 5 else 'NOT met'}")


if __name__ == "__main__":
    main()
