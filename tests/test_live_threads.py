"""A slow twin never delays the rig's diagnosis (mgs_twin.live.bridge, "Threads"; issue 18 item 4).

The rig bridge spins its own executor in its own thread.  Here the twin is made slow on
purpose: each gearbox step sleeps 30 ms (about 0.03x real time; one grant's window of 128
steps then holds the twin's thread for ~3.8 s, under the 5 s stall timeout).  With the bridge in the twin's thread
(``run_live(rig_thread=False)``, as before) the rig's messages waited that long in their
queues and its verdicts came in bursts seconds apart; now the rig monitor keeps the cadence of
its data (a window every 0.24 s at 1000 rpm) and the hidden crack is still confirmed within
5 s, while the twin is reported as not keeping real time.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

SLEEP_S = 0.03          # per gearbox step of 1 ms: the twin runs at ~0.03x real time


def _slow_gearbox(twin) -> None:
    """Make the twin's gearbox participant sleep before every step (a test-only slowdown
    of the real participant: its outputs are unchanged)."""
    (node,) = [n for n in twin.participants if n.core.name == "gearbox"]
    step = node.core.step

    def slow_step():
        time.sleep(SLEEP_S)
        return step()

    node.core.step = slow_step


@pytest.mark.ros
@pytest.mark.slow
def test_a_slow_twin_never_delays_the_rigs_verdicts(domain_id, live_recordings):
    from mgs_twin.live.bridge import ERROR, WARN, run_live
    from mgs_twin.rig.config import load_rig_config
    from mgs_twin.rig.from_bag import EmulatorProcess
    with EmulatorProcess(live_recordings["cracked"], domain_id, "--loop"):
        rep = run_live(load_rig_config(), record=False, duration_s=10.0, domain_id=domain_id, wait_s=20,
                       log=lambda s: None, on_twin=_slow_gearbox)
    assert rep.ok, rep.message
    # the twin is slow, and says so
    assert rep.sim_s < 0.3 * (rep.wall_s - rep.startup_s), rep.summary()
    assert not rep.realtime_kept
    # the rig's verdicts keep their cadence while the twin runs: a window every 0.24 s of data,
    # none 3 s after the one before (the twin's thread is held ~3.8 s at a time).  Measured at
    # load 9-13 on the 2 cores: 74 windows of ~73 expected, gaps up to 1.2-2.0 s; with the bridge
    # in the twin's thread (rig_thread=False) 2 windows of ~31 expected in 8 s
    t_twin = rep.startup_s
    ts = np.array([t for t, r in rep.rig_windows if t > t_twin + 0.5])
    span = ts[-1] - ts[0]                  # while the bridge ran (it stops before the twin is shut down)
    assert span > 6.0, span
    assert len(ts) >= 0.8 * span / 0.24, (len(ts), span)
    gaps = np.diff(ts)
    assert gaps.max() < 3.0, np.sort(gaps)[-5:]
    # and the hidden crack is confirmed within 5 s of the start, as with a twin that keeps up
    first = rep.first("rig_bridge: gear mesh", (WARN, ERROR))
    assert first is not None and first <= 5.0, rep.summary()
