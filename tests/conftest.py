"""Shared fixtures for the cross-package tests."""
from __future__ import annotations

import os

import pytest

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))


@pytest.fixture
def domain_id():
    """A private ROS domain for this test (parallel runs never cross-talk)."""
    from mgs_twin.lockstep.domain import private_domain
    with private_domain() as d:
        yield d


#: twin bags for the from-bag rig emulator (tests/test_live*.py): simulated seconds, and topics kept
LIVE_RECORDING_S = 12.0
LIVE_RECORDING_TOPICS = ["/mgs/gearbox/state", "/mgs/gearbox/vibration", "/mgs/motor/state"]


@pytest.fixture(scope="session")
def live_recordings(tmp_path_factory):
    """Two twin bags recorded once per session with ``mgs run``'s api (1000 rpm, 5 N*m, 12 s):
    ``{"healthy": Path, "cracked": Path}`` (pinion crack 0.5), for ``mgs rig-emulator --from-bag``.

    ``MGS_LIVE_RECORDINGS=DIR`` takes ``DIR/healthy`` and ``DIR/cracked`` instead, recorded the same
    way before (a local speed-up when re-running the live tests; CI records them)."""
    from pathlib import Path
    given = os.environ.get("MGS_LIVE_RECORDINGS")
    if given:
        return {k: Path(given) / k for k in ("healthy", "cracked")}
    from mgs_twin.api import run_twin
    from mgs_twin.lockstep.domain import private_domain
    from mgs_twin.scenario import load_scenario
    out = {}
    root = tmp_path_factory.mktemp("live_recordings")
    for name, crack in (("healthy", 0.0), ("cracked", 0.5)):
        sc = load_scenario("default").with_overrides(speed_rpm=1000.0, load_nm=5.0, crack=crack,
                                                     duration_s=LIVE_RECORDING_S)
        with private_domain() as d:
            rep = run_twin(sc, bag_dir=root / name, domain_id=d, log=lambda s: None, timeout_s=300,
                           topics=LIVE_RECORDING_TOPICS)
        assert rep.ok, rep.message
        out[name] = root / name
    return out
