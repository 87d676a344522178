"""``mgs live`` when the rig goes silent or measures in the wrong unit (issue 14, items 9, 10).

Observed before: ``mgs live`` exited 0 "live run completed" after the rig went
silent for most of the run, its summary repeating a verdict from before the
silence; a rig config whose shaft unit was wrong by ~10x passed without a word.
Policy (mgs_twin/live/bridge.py, "A rig that goes silent"): a followed signal silent for
``--rig-timeout`` loses the rig: the run stops, FAILS, exit 1, naming when the
data stopped.
"""
from __future__ import annotations

import signal
import subprocess
import time

import pytest

from mgs_twin import cli
from mgs_twin.rig.config import parse_rig_config, rigs_dir

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _stop(p):
    if hasattr(p, "lines"):                 # an EmulatorProcess (from-bag)
        return p.stop()
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    try:
        return p.communicate(timeout=10)[1]
    except subprocess.TimeoutExpired:
        p.kill()
        return p.communicate()[1]


def test_a_rig_that_goes_silent_fails_the_run_and_says_when_its_data_stopped(domain_id, capfd, live_recordings):
    # the from-bag emulator without --loop stops after the bag's 11 s: the rig goes silent
    from mgs_twin.rig.from_bag import EmulatorProcess
    emu = EmulatorProcess(live_recordings["healthy"], domain_id)
    t0 = time.monotonic()
    try:
        rc = cli.main(["live", "--no-bag", "--duration", "40", "--rig-timeout", "3", "--wait", "30",
                       "--domain", str(domain_id)])
    finally:
        _stop(emu)
    cap = capfd.readouterr()
    out = cap.out
    assert rc == 1, (out, cap.err[-3000:])
    assert "live run FAILED" in out and "rig lost: no data on" in out, (out, cap.err[-3000:])
    assert "data stopped at" in out and "never came back" in out, out
    assert "no verdict since" in out, out           # the last verdict is dated before the silence
    assert time.monotonic() - t0 < 40, "the run should stop when the rig is lost, not at --duration"


def test_a_shaft_unit_wrong_by_ten_is_reported_naming_the_unit_that_fits(domain_id, live_recordings):
    """The emulator publishes rad/s; a config saying rpm reads the shaft 9.55x too slow."""
    from mgs_twin.live.bridge import WARN, run_live
    text = (rigs_dir() / "emulator.yaml").read_text()
    shaft = text.index("  shaft:")
    wrong = text[:shaft] + text[shaft:].replace("unit: rad/s", "unit: rpm", 1)
    cfg = parse_rig_config(wrong, "wrong_unit.yaml")
    assert cfg.signals["shaft"].unit == "rpm"
    from mgs_twin.rig.from_bag import EmulatorProcess
    emu = EmulatorProcess(live_recordings["healthy"], domain_id, "--loop")
    try:
        rep = run_live(cfg, record=False, duration_s=8.0, domain_id=domain_id, wait_s=30, log=lambda s: None)
    finally:
        _stop(emu)
    assert "measured shaft speed is 0.105x" in rep.unit_warning, rep.unit_warning
    assert "'rad/s'" in rep.unit_warning and "wrong_unit.yaml" in rep.unit_warning
    assert "WARN: measured shaft speed" in rep.summary()
    assert any(n == "rig_bridge: signal shaft" and lv == WARN and "speed reference" in m for _, n, lv, m in rep.diagnostics)
