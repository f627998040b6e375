"""The controller's full tick and the loop's timing, on one core.

    .venv/bin/python benchmarks/control_tick.py [--ticks 2000] [--seconds 3]

1. Controller tick = features from the Observation, the paper-sized streaming TCN (~1.48M
   parameters, numpy), the safety check: median and p99, against the bare streaming TCN step
   measured in the same run (the ratio is the cost of everything around the network).
   Target: p99 <= 1 ms including safety.
2. Loop jitter (how late each tick starts against its deadline) at 100 Hz and 500 Hz, paced on
   the wall clock, against SimBackend (the twin in-process) and TcpBackend on loopback (the
   twin served by `exotwin bridge-sim` in another process).
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import time

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[var] = "1"

import numpy as np  # noqa: E402
import torch  # noqa: E402

from exotwin.backends.sim import SimBackend  # noqa: E402
from exotwin.backends.tcp import TcpBackend  # noqa: E402
from exotwin.control import AssistController, SafetyConfig, StreamingTcnPolicy, run_loop  # noqa: E402
from exotwin.jobs.simulate import simulate  # noqa: E402
from exotwin.learn.models import TCN, count_parameters  # noqa: E402
from exotwin.learn.normaliser import Normaliser  # noqa: E402
from exotwin.sim import TwinConfig  # noqa: E402


def stats(ms: np.ndarray) -> str:
    return f"median {np.median(ms):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms, max {ms.max():.3f} ms"


def policy() -> StreamingTcnPolicy:
    torch.manual_seed(0)
    model = TCN().eval()
    print(f"TCN: {count_parameters(model):,} parameters, receptive field {model.receptive_field}")
    return StreamingTcnPolicy(model, Normaliser(tuple([0.0] * 20), tuple([1.0] * 20)))


def tick_costs(ticks: int) -> None:
    from exotwin.types import Observation

    trace = simulate(TwinConfig(person="sagittal", duration_s=ticks / 100 + 1), progress=False)
    feats = np.concatenate(
        [trace.accel_imu_m_s2.reshape(-1, 3, 3), trace.gyro_imu_rad_s.reshape(-1, 3, 3)], axis=2
    ).reshape(-1, 18)
    feats = np.concatenate([feats, trace.motor_angle_rad], axis=1)
    observations = [
        Observation.from_features(
            float(trace.time_s[i]), feats[i], trace.motor_velocity_rad_s[i], trace.motor_torque_nm[i]
        )
        for i in range(ticks)
    ]
    p = policy()
    ctl = AssistController(p, SafetyConfig())
    gc.disable()
    bare, full = [], []
    for o in observations:  # bare network step on the same inputs
        x = o.features()
        t0 = time.perf_counter()
        p.stream.step(p.norm(x))
        bare.append(time.perf_counter() - t0)
    ctl.reset()
    for o in observations:
        t0 = time.perf_counter()
        ctl.step(o)
        full.append(time.perf_counter() - t0)
    gc.enable()
    b, f = np.array(bare[250:]) * 1e3, np.array(full[250:]) * 1e3
    print(f"streaming TCN step alone (baseline): {stats(b)}")
    print(f"controller tick (features + TCN + safety): {stats(f)}")
    print(
        f"  ratio tick / bare step: median {np.median(f) / np.median(b):.2f}x, p99 {np.percentile(f, 99) / np.percentile(b, 99):.2f}x"
    )
    print(f"  goal p99 <= 1 ms: {'met' if np.percentile(f, 99) <= 1.0 else 'NOT met'}")


def jitter(seconds: float) -> None:
    p = policy()
    for rate in (100, 500):
        backend = SimBackend(TwinConfig(person="sagittal", duration_s=seconds + 1, control_hz=rate))
        r = run_loop(backend, AssistController(p, SafetyConfig(), rate_hz=rate), duration_s=seconds, realtime=True)
        print(f"SimBackend {rate} Hz: start lateness median {r.late_ms_median:.3f} ms, p99 {r.late_ms_p99:.3f} ms, "
              f"max {r.late_ms_max:.3f} ms; tick p99 {r.compute_ms_p99:.3f} ms; {r.overruns} overruns of {r.ticks}")  # fmt: skip
        server = subprocess.Popen(
            [sys.executable, "-m", "exotwin", "bridge-sim", "--port", "0", "--rate", str(rate), "--duration", str(seconds + 5)],
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            line = server.stdout.readline() if server.stdout else ""
            port = int(line.split(" on ")[1].split(" ")[0].rsplit(":", 1)[1])
            backend_t = TcpBackend(port=port, rate_hz=rate)
            r = run_loop(backend_t, AssistController(p, SafetyConfig(), rate_hz=rate), duration_s=seconds)
            print(f"TcpBackend {rate} Hz (bridge-sim, loopback): lateness median {r.late_ms_median:.3f} ms, "
                  f"p99 {r.late_ms_p99:.3f} ms, max {r.late_ms_max:.3f} ms; {r.overruns} overruns; "
                  f"{len(r.faults)} faults {[f['code'] for f in r.faults][:3]}")  # fmt: skip
        finally:
            server.terminate()
            server.wait(timeout=10)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    tick_costs(args.ticks)
    jitter(args.seconds)


if __name__ == "__main__":
    main()
