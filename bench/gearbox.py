"""Benchmark of the gearbox model: simulated seconds per wall second (pure model, no ROS).

Runs the drivetrain for ``--duration`` simulated seconds at 1500 rpm with a
5 N*m brake, the motor speed held by a stiff PI acting once per exchange step
(it stands in for the electrical drive).  The numba JIT compile (or cache
load) and a warm-up step are timed separately and excluded.  Printed:

* the machine reference (bench/_machine.py) before and after the run, and
  every figure also normalised by it (scaled to a machine whose reference
  substep takes 1 us);
* the kernel alone: ``dynamics.advance`` over 100 substeps from the state
  reached after the run, repeated (median), in us per substep;
* the whole model step (``Drivetrain.step``, the Python wrapper included):
  simulated s per wall s and us per substep;
* ``--digest``: the SHA-256 of the final state and every vibration sample,
  to show that a kernel change is bit-identical (same digest) or not.

Usage: python bench/gearbox.py [--duration 1.0] [--step-us 1000] [--substep-us 10] [--digest]
"""
from __future__ import annotations

import argparse
import hashlib
import math
import statistics
import sys
import time

import numpy as np

from _machine import print_reference


def kernel_us_per_substep(model, state, U, tb, n_sub=100, calls=31) -> float:
    """Median wall and thread CPU time [us] of one RK4 substep of ``dynamics.advance`` from ``state``."""
    from mgs_gearbox import dynamics as dyn
    nps = model.sample_ns // model.substep_ns
    out = np.empty((dyn.NCHAN, n_sub // nps))
    aux = np.empty(dyn.NAUX)
    times = []
    cpu = []
    for _ in range(calls):
        x = np.array(state.x)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        dyn.advance(x, n_sub, model.h, model.P, model.BR, model.RC, model.RS, tb, U, nps, out, aux)
        times.append((time.perf_counter() - t0) / n_sub * 1e6)
        cpu.append((time.thread_time() - c0) / n_sub * 1e6)
    return statistics.median(times), statistics.median(cpu)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--step-us", type=int, default=1000, help="exchange step [us]")
    ap.add_argument("--substep-us", type=float, default=None,
                    help="RK4 substep [us] (default: the IntegratorParams default)")
    ap.add_argument("--brake", type=float, default=5.0, help="brake torque [N*m]")
    ap.add_argument("--crack", type=float, default=0.0, help="crack depth ratio [-]")
    ap.add_argument("--digest", action="store_true",
                    help="print the SHA-256 of the final state and all vibration samples")
    a = ap.parse_args(argv)

    ref0 = print_reference("before:")
    t0 = time.perf_counter()
    from mgs_gearbox.drivetrain import Drivetrain
    from mgs_gearbox.params import DrivetrainParams, IntegratorParams
    t_import = time.perf_counter() - t0

    w_ref = 1500.0 * 2.0 * math.pi / 60.0
    ip = IntegratorParams() if a.substep_us is None else IntegratorParams(substep=a.substep_us * 1e-6)
    p = DrivetrainParams(initial_speed=w_ref, integrator=ip)
    t0 = time.perf_counter()
    model = Drivetrain(p)
    state = model.initial_state()
    dt_ns = a.step_us * 1000

    class Drive:          # duck-typed DriveFrame: torque samples and UMP force
        def __init__(self, torque):
            self.torque = np.array([torque])
            self.ump_x = 0.0
            self.ump_y = 0.0
            self.ump_stiffness = 0.0

    u = {"drive": Drive(0.0), "load_torque": a.brake, "crack_depth": a.crack}
    model.step(state, u, 0, dt_ns)          # warm-up: JIT compile / cache load
    t_jit = time.perf_counter() - t0

    n = int(round(a.duration * 1e9 / dt_ns))
    integ = a.brake * model.r_bp / model.r_bg / 500.0
    w = w_ref
    digest = hashlib.sha256()
    c0 = time.thread_time()
    t0 = time.perf_counter()
    for k in range(n):
        e = w_ref - w
        integ += e * dt_ns * 1e-9
        u["drive"] = Drive(5.0 * e + 500.0 * integ)
        state, out = model.step(state, u, k * dt_ns, dt_ns)
        w = out["drivetrain"].motor_speed
        if a.digest:
            digest.update(out["vibration"].samples.tobytes())
    wall = time.perf_counter() - t0
    cpu = time.thread_time() - c0
    n_sub = n * dt_ns // model.substep_ns
    k_us, k_cpu = kernel_us_per_substep(model, state, model.inputs_vector(u), model.table(a.crack))
    ref1 = print_reference("after: ")
    ref_us = 0.5 * (ref0.us + ref1.us)
    ref_cpu = 0.5 * (ref0.cpu_us + ref1.cpu_us)
    sub_per_ms = 1e6 / model.substep_ns
    print(f"import {t_import:.3f} s, JIT compile/cache load + warm-up {t_jit:.3f} s (excluded)")
    print(f"substep {model.substep_ns / 1000:g} us (|lambda h| = {model.stability:.3f}), "
          f"exchange step {a.step_us} us, {n_sub} substeps")
    print(f"kernel alone (dynamics.advance, 100 substeps, median of 31): {k_us:.3f} us/substep "
          f"= {k_us / ref_us:.3f} reference substeps; {k_us * sub_per_ms:.1f} us per simulated ms; "
          f"CPU time {k_cpu:.3f} us/substep = {k_cpu / ref_cpu:.3f} reference substeps")
    print(f"model step: simulated {a.duration:g} s in {wall:.3f} s wall: "
          f"{a.duration / wall:.2f} simulated s per wall s (normalised {a.duration / wall * ref_us:.3f}), "
          f"{wall / n_sub * 1e6:.3f} us/substep (normalised {wall / n_sub * 1e6 / ref_us:.3f}); "
          f"CPU time {cpu / n_sub * 1e6:.3f} us/substep (normalised {cpu / n_sub * 1e6 / ref_cpu:.3f})")
    print(f"final motor speed {w:.3f} rad/s (ref {w_ref:.3f}), mesh force "
          f"{out['drivetrain'].mesh_force:.2f} N")
    if a.digest:
        digest.update(np.asarray(state.x).tobytes())
        print(f"digest (final state + vibration samples): {digest.hexdigest()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
