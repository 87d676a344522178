"""``mgs diagnose`` of a bag ``mgs live`` recorded (issue 12, item 6): the rig is the
diagnosed machine (the emulator's hidden crack), the twin's residuals reported apart.

One live run beside the from-bag emulator per case (a healthy and a cracked twin bag
recorded once per session: the ``live_recordings`` fixture), then the offline
diagnosis of its bag against the twin's healthy prediction at the rig's measured
operating point (mgs_twin.diagnosis.live_bag)."""
from __future__ import annotations

import pytest

from mgs_twin.rig.config import load_rig_config

LIVE_S = 6.0


def _live_bag(domain, bag, recording):
    from mgs_twin.live.bridge import run_live
    from mgs_twin.rig.from_bag import EmulatorProcess
    with EmulatorProcess(recording, domain, "--loop"):
        rep = run_live(load_rig_config(), bag_dir=bag, duration_s=LIVE_S, domain_id=domain, wait_s=20,
                       log=lambda s: None)
    assert rep.ok, rep.message
    return rep


def _steady_gear(windows):
    return [w.diagnosis.levels["gear mesh"] for w in windows
            if w.valid and w.diagnosis.levels.get("gear mesh") not in (None, "UNKNOWN")]


@pytest.mark.ros
@pytest.mark.slow
def test_live_bag_diagnoses_the_rig_with_twin_residuals_apart(domain_id, tmp_path, live_recordings):
    """Hidden 50 % crack: gear mesh WARN/ERROR in the majority of the steady diagnosed
    windows; healthy rig: none.  The report names the rig; the residuals are rig - twin
    (the crack raises the rig's mesh energy above the twin's; the operating points agree)."""
    from mgs_twin.bag import info
    from mgs_twin.cli import _is_live_bag
    from mgs_twin.diagnosis.live_bag import diagnose_live_bag, live_report
    # the same bag name: the twin reference made for the healthy bag covers the cracked one
    # (TwinContext names the bag), so the batch twin runs once
    healthy, cracked = tmp_path / "healthy" / "bag", tmp_path / "crack" / "bag"
    _live_bag(domain_id, healthy, live_recordings["healthy"])
    _live_bag(domain_id, cracked, live_recordings["cracked"])
    assert _is_live_bag(cracked)
    cache = []
    from mgs_twin.diagnosis.monitoring import MONITOR_PORTS
    from mgs_twin.wire.conversions import PORTS
    ports = {"/mgs/" + PORTS[p].topic: p for p in MONITOR_PORTS}
    out = {}
    for name, bag in (("healthy", healthy), ("crack", cracked)):
        bi = info(bag)
        assert set(ports) <= set(bi.topics), sorted(bi.topics)
        res = diagnose_live_bag(bag, bi.metadata, ports, cache=cache, log=lambda s: None)
        out[name] = (res, live_report(res, None, None, ""))
    assert len(cache) == 1
    # every rig message from the start: those received before the twin's clock started are kept,
    # in receive order, at log time 0 (the emulator publishes from before mgs live's twin starts)
    from mgs_twin.bag import read_messages
    early = [m for m in read_messages(cracked, topics=["/rig/encoder"]) if m.log_time_ns == 0]
    assert len(early) >= 10, len(early)
    stamps = [m.publish_time_ns for m in early]
    assert stamps == sorted(stamps)
    for name, (res, rep) in out.items():
        assert rep["diagnosed"]["machine"] == "rig" and rep["diagnosed"]["rig"] == "emulator", name
        assert sum(rep["diagnosed"]["rejected_messages"].values()) == 0, rep["diagnosed"]
        levels = _steady_gear(res["windows"])
        assert len(levels) >= 5, rep["summary"]
        alarmed = sum(lv in ("WARN", "ERROR") for lv in levels)
        if name == "crack":
            assert alarmed > len(levels) / 2, rep["summary"]
        else:
            assert alarmed == 0, rep["summary"]
        r = rep["twin_residuals"]
        assert r["windows"] >= 3, r
        # windows matched in time: the twin follows the rig's speed (1 % dead band, 104.7 rad/s)
        assert abs(r["per_indicator"]["op.pinion_speed"]["median"]) < 1.05, r["per_indicator"]["op.pinion_speed"]
    ser_h = out["healthy"][1]["twin_residuals"]["per_indicator"]["vib.ser_mesh1"]["median"]
    ser_c = out["crack"][1]["twin_residuals"]["per_indicator"]["vib.ser_mesh1"]["median"]
    assert ser_c > ser_h + 0.002, (ser_h, ser_c)     # measured: +0.0067 cracked


def test_live_bag_without_a_rig_config_names_what_is_missing(tmp_path):
    """A live bag whose run did not close it (no mgs_live.rig_config): a clear error
    naming the bag and --rig, never a traceback; --rig names the config instead."""
    from mgs_twin.diagnosis.live_bag import is_live_bag, rig_config_of
    with pytest.raises(ValueError) as e:
        rig_config_of(tmp_path / "bag", {"mgs_live": {"rig_name": "emulator"}}, None)
    assert "bag" in str(e.value) and "mgs_live.rig_config" in str(e.value) and "--rig CONFIG" in str(e.value)
    with pytest.raises(ValueError) as e:
        rig_config_of(tmp_path / "bag", {"mgs_live": {"rig_config": "name: [unclosed"}}, None)
    assert "stored rig config" in str(e.value)
    assert rig_config_of(tmp_path / "bag", {}, "emulator").name == "emulator"
    assert is_live_bag({"mgs_live": {}, "mgs_twin": {}}) and not is_live_bag({"mgs_twin": {}})
