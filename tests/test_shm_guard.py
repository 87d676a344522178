"""A Fast DDS shared-memory port that a killed process left half made (an empty
/dev/shm/fastrtps_port<N>) no longer hangs the next run on its domain (mgs_twin.guard.shm).

Seen in CI: one empty ``fastrtps_port16413`` (domain 36's second participant) and every later
``mgs run`` on domain 36 waited in ``rmw_create_node`` for ever, printing nothing.  Measured
before the sweep: ``mgs run --duration 0.2 --no-bag`` on a domain whose first participant's port
file is empty did not end within 40 s (killed); with the sweep it ends in 2.4 s.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mgs_twin.guard.shm import STALE_AFTER_S, SHM_DIR, sweep_stale_segments
from mgs_twin.lockstep.domain import private_domain


def _touch(path: Path, size: int = 0, age_s: float = 0.0) -> Path:
    path.write_bytes(b"\0" * size)
    t = time.time() - age_s
    os.utime(path, (t, t))
    return path


def test_the_sweep_removes_only_empty_old_ports_and_segments(tmp_path):
    old = STALE_AFTER_S + 10.0
    stale = [_touch(tmp_path / n, 0, old) for n in ("fastrtps_port16413", "fastrtps_3a620ba6b7777f11",
                                                      "fastdds_port7411")]
    kept = [_touch(tmp_path / "fastrtps_port16411", 52400, old),          # a sized (live or reusable) port
            _touch(tmp_path / "fastrtps_port16415", 0, 0.0),              # being made right now
            _touch(tmp_path / "fastrtps_port16411_el", 0, old),           # lock files are empty by design
            _touch(tmp_path / "fastrtps_3a620ba6b7777f11_el", 0, old),
            _touch(tmp_path / "fastrtps_port16417_sl", 0, old),
            _touch(tmp_path / "sem.fastrtps_port16411_mutex", 0, old),
            _touch(tmp_path / "lttng-ust-wait-6", 0, old),
            _touch(tmp_path / "someone_elses_file", 0, old)]
    removed = sweep_stale_segments(tmp_path)
    assert sorted(removed) == sorted(p.name for p in stale)
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in kept)
    assert sweep_stale_segments(tmp_path / "missing") == []        # no such folder: nothing, no error


@pytest.mark.ros
@pytest.mark.skipif(not SHM_DIR.is_dir(), reason="no /dev/shm")
def test_a_run_starts_on_a_domain_whose_port_a_killed_process_left_empty(tmp_path):
    with private_domain() as d:
        port = _touch(SHM_DIR / f"fastrtps_port{7411 + 250 * d}", 0, STALE_AFTER_S + 60.0)
        try:
            t0 = time.monotonic()
            r = subprocess.run([sys.executable, "-m", "mgs_twin.cli", "run", "--duration", "0.2", "--no-bag",
                                "--domain", str(d)], capture_output=True, text=True, timeout=60)
            wall = time.monotonic() - t0
        finally:
            if port.exists() and port.stat().st_size == 0:
                port.unlink()
    assert r.returncode == 0, r.stdout + r.stderr
    assert "run completed" in r.stdout
    print(f"mgs run on domain {d} with an empty {port.name}: {wall:.1f} s")
