"""`exotwin estimate`: torque labels (paper Eq. 6) from motor angles and velocities."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from exotwin.cli.options import add_force_option, finite_float, input_file, int_range, output_path, positive_float
from exotwin.errors import ConfigError

if TYPE_CHECKING:
    from exotwin.estimate import EstimatorConfig

NAME = "estimate"
HELP = "torque labels from motor angles and velocities (paper Eq. 6)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("input", help="a .mcap recording or a motor .csv (time_s,q_left_rad,q_right_rad[,qd_left_rad_s,qd_right_rad_s])")  # fmt: skip
    p.add_argument("--out", required=True, help=".mcap (a copy with /exo/torque_label) or .csv (time_s,tau_left_nm,tau_right_nm)")  # fmt: skip
    add_force_option(p)
    g = p.add_argument_group("estimator (paper Eq. 6)")
    g.add_argument("--window", type=int_range(1, 10_000), default=None, help="window length L, steps (default 25)")
    g.add_argument("--cq", type=finite_float, default=None, help="angle error weight (default 10)")
    g.add_argument("--cv", type=finite_float, default=None, help="velocity error weight (default 0.1)")
    g.add_argument("--cp", type=finite_float, default=None, help="terminal error weight (default 10)")
    g.add_argument("--ca", type=finite_float, default=None, help="torque weight (default 0.5)")
    g.add_argument("--integrator", default=None, help="euler | semi-implicit | rk4 (default rk4)")
    g.add_argument("--substeps", type=int_range(1, 1000), default=None, help="RK4 sub-steps per sample (default 2)")
    g.add_argument("--solver", default="fast", help="fast (default) | reference (IPOPT, slow)")  # fmt: skip
    g.add_argument("--repair", action="store_true", help="resample non-uniform times, drop duplicate times")
    g.add_argument("--phase", action="store_true", help="also write /gait/phase_estimate: gait phase from the hip signals (MCAP output)")  # fmt: skip
    m = p.add_argument_group("exoskeleton model (paper Eq. 1)")
    m.add_argument("--inertia", type=positive_float, default=None, help="M, kg·m² (default 0.0156)")
    m.add_argument("--gravity", type=finite_float, default=None, help="G amplitude, N·m (default 0.879)")
    m.add_argument("--gravity-sign", type=float, default=None, choices=(1.0, -1.0), help="+1 restoring (Eq. 1), -1 as printed in Eq. 4")  # fmt: skip
    m.add_argument("--k1", type=finite_float, default=None, help="K1, N·m·s/rad (default 3)")
    m.add_argument("--t0", type=finite_float, default=None, help="T0, N·m (default 0)")
    m.add_argument("--params", default=None, help="a TOML file with [estimator] and [params] tables")
    p.set_defaults(run=run)


def estimator_config(args: argparse.Namespace) -> EstimatorConfig:
    """The estimator settings from the command line (and `--params FILE`)."""
    from exotwin.dynamics import ExoParams
    from exotwin.estimate import EstimatorConfig

    est = {k: v for k, v in (("window", args.window), ("cq", args.cq), ("cv", args.cv), ("cp", args.cp), ("ca", args.ca),
                             ("integrator", args.integrator), ("substeps", args.substeps)) if v is not None}  # fmt: skip
    par = {k: v for k, v in (("inertia_kg_m2", args.inertia), ("gravity_nm", args.gravity), ("gravity_sign", args.gravity_sign),
                             ("k1_nms_rad", args.k1), ("t0_nm", args.t0)) if v is not None}  # fmt: skip
    if args.params is not None:
        return EstimatorConfig.from_toml(input_file(args.params, "--params", (".toml",)), params=par, **est)
    return EstimatorConfig(params=ExoParams(**par), **est)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from exotwin.estimate import estimate_labels
    from exotwin.io import MotorLog, copy_with_labels, read_motor_csv, read_recording
    from exotwin.io.atomic import atomic_output

    src = input_file(args.input, "input", (".mcap", ".csv"))
    dst = output_path(args.out, "--out", (".mcap", ".csv"), inputs=[src], overwrite=args.force)
    if args.phase and dst.suffix.lower() != ".mcap":
        raise ConfigError("--phase writes /gait/phase_estimate into a labelled .mcap copy: give --out FILE.mcap")
    if dst.suffix.lower() == ".mcap" and src.suffix.lower() != ".mcap":
        raise ConfigError(
            "MCAP output needs an MCAP input (it is a labelled copy of the recording); write .csv instead"
        )
    cfg = estimator_config(args)
    if src.suffix.lower() == ".mcap":
        rec = read_recording(src)
        if rec.motor_angle_rad is None or rec.motor_velocity_rad_s is None:
            raise ConfigError(f"{src} has no /exo/joint_states: nothing to label")
        log = MotorLog(rec.time_s, rec.motor_angle_rad, rec.motor_velocity_rad_s)
    else:
        log = read_motor_csv(src)
    result = estimate_labels(log.time_s, log.angle_rad, log.velocity_rad_s, cfg, solver=args.solver,
                             repair=args.repair, progress=None)  # fmt: skip
    if dst.suffix.lower() == ".mcap":
        phase = None
        if args.phase:
            from exotwin.gait import offline_phase

            vel = (
                log.velocity_rad_s if log.velocity_rad_s is not None else np.gradient(log.angle_rad, log.time_s, axis=0)
            )
            phase = (log.time_s, offline_phase(log.time_s, log.angle_rad, vel))
        copy_with_labels(src, dst, result.time_s, result.torque_nm, phase_estimate=phase)
    else:
        with atomic_output(dst) as f:
            np.savetxt(f, np.column_stack([result.time_s, result.torque_nm]), delimiter=",",
                       header="time_s,tau_left_nm,tau_right_nm", comments="", fmt="%.9g")  # fmt: skip
    print(f"labelled {src} -> {dst}: {result.windows} windows in {result.seconds:.2f} s "
          f"({result.windows_per_s:,.0f} windows/s), max |label| {np.max(np.abs(result.torque_nm)):.3f} N·m")  # fmt: skip
    return 0
