"""The benches' machine-speed reference (bench/_machine.py, issue 18 item 1) stays frozen.

Normalised figures recorded on one day compare with those of another only if
the reference workload never changes: its checksum after 2000 substeps is
pinned here (relative 1e-9: libm's last-ulp differences between machines do
not grow over this damped run; any edit of the workload moves it by far
more).  The reference itself is a median of positive timings with the
machine's description.
"""
from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "_machine.py"


@pytest.fixture(scope="module")
def machine():
    spec = importlib.util.spec_from_file_location("_machine", BENCH)   # the name the benches import it by (numba caches refer to it)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # the dataclass looks its module up
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop(spec.name, None)


def test_reference_workload_is_frozen(machine):
    assert (machine.N_DOF, machine.N_SUB) == (22, 20000)
    assert machine._ref_kernel(2000) == pytest.approx(0.0015144243050549903, rel=1e-9)
    assert machine._ref_kernel(10) == pytest.approx(-3.80105976951836e-05, rel=1e-9)


def test_reference_reports_timings_and_the_machine(machine):
    r = machine.reference()
    assert 0.0 < r.us_min <= r.us <= r.us_max and r.cpu_us > 0.0
    assert r.cores >= 1 and r.cpu and len(r.load) == 3
    assert r.norm_time(r.us * 1e-6) == pytest.approx(1.0)
    assert r.norm_rate(1.0 / r.us) == pytest.approx(1.0)
    line = r.line()
    assert f"{r.us:.3f} us per reference substep" in line and "load average" in line
    assert math.isfinite(r.us)
