"""Shared fixtures for the cross-package tests."""
from __future__ import annotations

import os

import pytest

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))

#: Test files that run alone (marker ``serial``; ``make test`` runs them after the others, which
#: it runs on two xdist workers, scripts/test.sh): they keep real time (the live twin beside the
#: emulator), assert wall-clock deadlines (a fault named within 5 s, a clock that never jumps
#: more than 100 ms), time a node's steps, or start pytest -n 2 or a pip install themselves.
SERIAL_FILES = frozenset({
    "test_bringup.py", "test_deathsig.py", "test_foxglove.py", "test_harness.py",
    "test_live.py", "test_live_bag.py", "test_live_from_bag.py", "test_live_rig_lost.py",
    "test_live_threads.py", "test_lockstep.py", "test_netns.py", "test_replay.py", "test_replay_acked.py",
    "test_runs_under_faults.py", "test_sim_time.py", "test_study_cluster.py",
})


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SERIAL_FILES:
            item.add_marker(pytest.mark.serial)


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


@pytest.fixture(scope="session")
def record_default_run(tmp_path_factory):
    """A factory: ``record_default_run(folder, bag="run", timeout_s=60, **overrides)`` runs the
    default scenario with ``overrides`` (``Scenario.with_overrides``) over ROS in a private
    domain with ``mgs run``'s api, records it into ``<tmp>/<folder>*/<bag>`` and returns
    ``(RunReport, scenario, bag folder)``; the run must succeed.  For the module fixtures
    of the tests that replay or view one short run."""
    from mgs_twin.api import run_twin
    from mgs_twin.lockstep.domain import private_domain
    from mgs_twin.scenario import load_scenario

    def record(folder: str, bag: str = "run", timeout_s: float = 60, **overrides):
        scenario = load_scenario("default").with_overrides(**overrides)
        bag_dir = tmp_path_factory.mktemp(folder) / bag
        with private_domain() as d:
            rep = run_twin(scenario, bag_dir=bag_dir, domain_id=d, log=lambda s: None, timeout_s=timeout_s)
        assert rep.ok, rep.message
        return rep, scenario, bag_dir

    return record


@pytest.fixture(scope="session")
def play_in_thread():
    """``play_in_thread(bag_dir, options, domain_id) -> (thread, out)``: ``replay_bag`` in a
    daemon thread of this process; returns once its player is ready (at most 20 s), which
    must have started without an error.  ``out["player"]`` is the player, ``out["report"]``
    its report once the thread ends, ``out["error"]`` what it raised (re-raised by the test)."""
    import threading

    from mgs_twin.recording.replay import replay_bag

    def play(bag_dir, options, domain_id):
        out = {}
        ready = threading.Event()

        def run():
            try:
                out["report"] = replay_bag(bag_dir, options, domain_id=domain_id, log=lambda s: None,
                                           on_ready=lambda p: (out.setdefault("player", p), ready.set()))
            except BaseException as exc:  # noqa: BLE001 - re-raised in the test thread
                out["error"] = exc
                ready.set()

        th = threading.Thread(target=run, daemon=True)
        th.start()
        assert ready.wait(20)
        assert "error" not in out, out.get("error")
        return th, out

    return play
