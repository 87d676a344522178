"""Machine-speed reference printed by every bench (issue 18 item 1).

A figure measured on one machine (simulated s per wall s, steps/s, µs per
substep) means little on another unless a fixed piece of work is timed in
the same run, under the same load, beside it.  ``reference()`` times such a
piece: ``_ref_kernel``, a frozen numba loop, and reports its time per
"reference substep" [µs] with the CPU model, the cores this process may use
and ``os.getloadavg()``.

Why a frozen loop and not the gearbox kernel itself: the gearbox kernel is
what the benches measure and what gets optimised (issue 18 item 2), so a
reference built on it would move whenever the model does, and old figures
normalised by it could not be compared with new ones.  The frozen loop is
the same *kind* of work (an RK4 substep of a 22-DOF spring-mass chain in
float64: multiply-adds over a contiguous state, a Hertzian d^1.5 contact per
DOF with a square root and a branch, one sin/cos pair), compiled by the same
numba/LLVM, so it tracks the machine the kernel runs on (clock, cache,
contention from other jobs) and never the model.  Never edit ``_ref_kernel``:
a changed reference breaks every recorded normalised figure.  Its cost on
the 2-core AMD EPYC machine of issue 18: 0.172-0.18 µs a reference substep
in CPU time at load averages 10-17; the wall median was the same when the
process had a core to itself and moved 0.18-0.98 µs under that load.

Normalised figures are scaled to a machine whose reference is 1 µs:
a time [s] is divided by the reference (``norm_time``: times in reference
substeps), a rate (simulated s per wall s, steps/s) is multiplied by it
(``norm_rate``: the rate divided by the machine's speed, 1 / reference).
Both go up and down with the model's own cost, not with the machine's.
"""
from __future__ import annotations

import math
import os
import platform
import statistics
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

N_DOF = 22              # frozen: the workload must never change
N_SUB = 20000           # reference substeps per timed call (~4 ms)
N_CALLS = 9             # timed calls (median taken)


@njit(cache=True, fastmath=False)
def _ref_rhs(x, dx):
    n = N_DOF
    for i in range(n):
        dx[i] = x[n + i]
    s = math.sin(x[0])
    c = math.cos(x[0])
    for i in range(n):
        left = x[i - 1] if i > 0 else 0.0
        right = x[i + 1] if i < n - 1 else 0.0
        f = -4.0e6 * (2.0 * x[i] - left - right) - 3.0 * x[n + i]
        d = x[i] - 1e-6
        if d > 0.0:
            f -= 1.0e10 * d * math.sqrt(d)
        dx[n + i] = f + 0.1 * (s * x[i] - c * x[n + i])


@njit(cache=True, fastmath=False)
def _ref_kernel(n_sub):
    """n_sub RK4 substeps of 2 us of the frozen chain; returns a checksum."""
    ns = 2 * N_DOF
    x = np.empty(ns)
    for i in range(ns):
        x[i] = 1e-6 * math.cos(0.7 * i)
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    t = np.empty(ns)
    h = 2e-6
    for _ in range(n_sub):
        _ref_rhs(x, k1)
        for i in range(ns):
            t[i] = x[i] + 0.5 * h * k1[i]
        _ref_rhs(t, k2)
        for i in range(ns):
            t[i] = x[i] + 0.5 * h * k2[i]
        _ref_rhs(t, k3)
        for i in range(ns):
            t[i] = x[i] + h * k3[i]
        _ref_rhs(t, k4)
        for i in range(ns):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return x.sum()


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (Linux), else ``platform.processor()``."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def cores() -> int:
    """Processors this process may run on (affinity), else ``os.cpu_count()``."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Reference:
    """One measurement of the machine reference.

    us : median wall time of one reference substep [µs] over ``N_CALLS`` calls.
    us_min, us_max : fastest and slowest call [µs].
    cpu_us : median thread CPU time of one reference substep [µs] (``time.thread_time``:
        the time the kernel ran, not the time it waited for a core on a loaded machine).
    cpu : CPU model; cores : usable processors; load : os.getloadavg() (1, 5, 15 min).
    """

    us: float
    us_min: float
    us_max: float
    cpu_us: float
    cpu: str
    cores: int
    load: tuple

    def norm_time(self, seconds: float) -> float:
        """A time [s] in reference substeps (scaled to a machine with a 1 µs reference)."""
        return seconds * 1e6 / self.us

    def norm_rate(self, rate: float) -> float:
        """A rate (per wall second) scaled to a machine with a 1 µs reference."""
        return rate * self.us

    def line(self) -> str:
        l1, l5, l15 = self.load
        return (f"machine reference: {self.us:.3f} us per reference substep (min {self.us_min:.3f}, "
                f"max {self.us_max:.3f}; CPU time {self.cpu_us:.3f}; bench/_machine.py), {self.cpu}, {self.cores} cores, "
                f"load average {l1:.2f} {l5:.2f} {l15:.2f}")


def reference() -> Reference:
    """Time the frozen kernel (compile/cache load excluded) and read the machine's state."""
    _ref_kernel(10)                          # compile or load from the cache
    times = []
    cpu = []
    for _ in range(N_CALLS):
        c0 = time.thread_time()
        t0 = time.perf_counter()
        _ref_kernel(N_SUB)
        times.append((time.perf_counter() - t0) / N_SUB * 1e6)
        cpu.append((time.thread_time() - c0) / N_SUB * 1e6)
    return Reference(us=statistics.median(times), us_min=min(times), us_max=max(times),
                     cpu_us=statistics.median(cpu), cpu=cpu_model(), cores=cores(),
                     load=os.getloadavg())


def print_reference(label: str = "") -> Reference:
    """Measure and print the reference line (``label`` e.g. "before" / "after"); return it."""
    r = reference()
    print((label + " " if label else "") + r.line(), flush=True)
    return r


if __name__ == "__main__":
    print_reference()
