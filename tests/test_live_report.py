"""``LiveReport.summary``: a rig verdict is dated by the rig's data it is about.

A rig monitor in its own process (live/rig_monitor.py) hands its last windows over at
the close of the run, seconds after the rig went silent; the summary must still say that
no verdict covers the rig since its data stopped (a fresh-clone CI run printed the
close's wall time as the verdict's and lost the "no verdict since").
"""
from __future__ import annotations

from mgs_twin.live.bridge import OK, LiveReport, SignalStats, status_name


def _report(verdict_wall_s: float, data_s: list) -> LiveReport:
    shaft = SignalStats("shaft", received=100)
    shaft.silences.append([11.0, None])            # the rig's shaft data stopped at 11 s wall
    name = status_name("gear mesh")
    return LiveReport(ok=False, message="rig lost", wall_s=14.4, sim_s=12.3, startup_s=1.5, bag_dir=None,
                      clock_offset_s=0.0, lag_p50_s=0.02, lag_p99_s=0.1, lag_max_s=0.1, realtime_factor=1.0,
                      realtime_kept=True, counters={"shaft": shaft}, rig_windows=[], twin_windows=[],
                      diagnostics=[(verdict_wall_s, name, OK, "OK: all below")], residuals=[],
                      rig_windows_data_s=data_s)


def test_a_verdict_handed_over_after_the_silence_is_dated_by_its_data():
    text = _report(14.22, [10.95]).summary()
    assert "last (at 14.22 s wall, on the rig's data to 10.95 s; the rig's data stopped at 11.00 s: no verdict since)" in text, text


def test_a_verdict_on_data_after_the_silence_has_no_such_note():
    text = _report(14.22, [14.1]).summary()
    line = next(s for s in text.splitlines() if "gear mesh" in s)
    assert "last (at 14.22 s wall)" in line and "no verdict since" not in line, line


def test_a_verdict_published_as_its_data_arrives_keeps_one_time():
    text = _report(10.9, [10.8]).summary()
    line = next(s for s in text.splitlines() if "gear mesh" in s)
    assert "last (at 10.90 s wall; the rig's data stopped at 11.00 s: no verdict since)" in line, line
