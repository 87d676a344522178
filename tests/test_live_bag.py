"""``mgs diagnose`` of a bag ``mgs live`` recorded (issue 12, item 6): the rig is the
diagnosed machine (the emulator's hidden crack), the twin's residuals reported apart.

One live run of the emulator per case (as tests/test_live.py does), then the offline
diagnosis of its bag against the twin's healthy prediction at the rig's measured
operating point (mgs_twin.diagnosis.live_bag)."""
from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

from mgs_twin.rig.config import load_rig_config

LIVE_S = 6.0


def _live_bag(domain, bag, *emulator_args):
    from mgs_twin.live.bridge import run_live
    emu = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "rig-emulator", "--domain", str(domain),
                            "--duration", "40", *map(str, emulator_args)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        rep = run_live(load_rig_config(), bag_dir=bag, duration_s=LIVE_S, domain_id=domain, wait_s=20,
                       log=lambda s: None)
    finally:
        if emu.poll() is None:
            emu.send_signal(signal.SIGINT)
        try:
            emu.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            emu.kill()
            emu.communicate()
    assert rep.ok, rep.message
    return rep


def _diagnose(bag, out):
    from mgs_twin.api import diagnose_bag
    return diagnose_bag(bag, out, figures=False, log=lambda s: None)


def _steady_gear(report):
    st = [w for w in report["windows"] if w["valid"] and w["diagnosis"]["levels"].get("gear mesh") != "UNKNOWN"]
    return [w["diagnosis"]["levels"]["gear mesh"] for w in st]


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("crack", [0.5, 0.0])
def test_live_bag_diagnoses_the_rig_with_twin_residuals_apart(domain_id, tmp_path, crack):
    """Hidden 50 % crack: gear mesh WARN/ERROR in the majority of the steady diagnosed
    windows; healthy: none.  The report names the rig; the residuals are rig - twin."""
    bag = tmp_path / "bag"
    _live_bag(domain_id, bag, "--crack", crack)
    rep = _diagnose(bag, tmp_path / "out")
    assert json.loads((tmp_path / "out" / "report.json").read_text())["diagnosed"]["machine"] == "rig"
    assert rep["diagnosed"]["rig"] == "emulator"
    levels = _steady_gear(rep)
    assert len(levels) >= 5, rep["summary"]
    alarmed = sum(lv in ("WARN", "ERROR") for lv in levels)
    if crack:
        assert alarmed > len(levels) / 2, rep["summary"]
    else:
        assert alarmed == 0, rep["summary"]
    # the rig's windows are on the rig's time base from its first message (the bag has
    # rig messages from before the twin started: windows before the twin's first)
    res = rep["twin_residuals"]
    assert res["windows"] >= 3 and "vib.ser_mesh1" in res["per_indicator"]
    # rig - twin of the operating point: the twin follows the rig (1 % speed, 5 % load)
    op = res["per_indicator"]["op.pinion_speed"]["median"]
    assert abs(op) < 0.02 * 105, res["per_indicator"]["op.pinion_speed"]
