"""The test handle's reading side: messages() runs on like collect(), the monitor's
verdict, golden-bag comparison with the first difference, and bags of replaced
participants that mgs rerun refuses to reproduce."""
import re

import pytest

from mgs_twin.testing import HarnessError
from mgs_twin.testing.golden import assert_bags_match, compare_bags

pytestmark = pytest.mark.ros


def test_messages_runs_the_twin_on_as_collect_does(mgs_twin):
    twin = mgs_twin("default", physics="trivial", duration_s=0.1, ports=("drivetrain",), record=False)
    msgs = twin.messages("drivetrain", 0.05)
    assert twin.t == pytest.approx(0.05)
    assert [s for s, _ in msgs] == [k * 1_000_000 for k in range(51)]
    assert len(twin.messages("drivetrain", 0.02)) == 21           # up to end_s, no further run
    assert len(twin.messages("drivetrain")) == 51


def test_the_monitor_verdict_is_on_the_handle(mgs_twin):
    twin = mgs_twin("default", duration_s=1.2, record=False)
    windows = twin.diagnosis(1.2)
    assert windows and all(w["t_end_s"] <= 1.2 + 1e-9 for w in windows)
    verdict = twin.verdict()
    assert verdict == windows[-1]["levels"] and "gear mesh" in verdict
    assert verdict["gear mesh"] in ("OK", "UNKNOWN")                 # healthy pinion
    with pytest.raises(HarnessError, match="the monitor needs ports"):
        mgs_twin("default", ports=("drivetrain",)).diagnosis()


@pytest.mark.slow
def test_the_verdict_against_the_twins_own_prediction_finds_a_crack_the_table_misses(mgs_twin):
    # 50 % crack between the table's nodes (1333 rpm, 8.2 N*m): inside the table's spread, widened by
    # its interpolation error, the table says OK; the twin's healthy prediction at the measured
    # point says ERROR (mgs run's check: tests/test_run_verify.py)
    twin = mgs_twin("default", duration_s=2.0, speed_rpm=1333, load_nm=8.2, crack=0.5, record=False)
    assert twin.verdict(2.0)["gear mesh"] == "OK"
    windows = twin.diagnosis(reference="twin")
    assert [w["levels"]["gear mesh"] for w in windows][-3:] == ["ERROR"] * 3, windows
    assert twin.verdict(reference="twin")["gear mesh"] == "ERROR"
    with pytest.raises(HarnessError, match="reference must be 'table' or 'twin'"):
        twin.verdict(reference="grid")


def test_golden_bag_comparison_reports_the_first_difference(mgs_twin):
    runs = []
    for load in (5.0, 5.0, 6.0):
        twin = mgs_twin("default", physics="trivial", duration_s=0.1, load_nm=load)
        twin.run_to_end()
        twin.close()
        runs.append(twin.bag_dir)
    same = assert_bags_match(runs[1], runs[0], topics=["/mgs/gearbox/state", "/mgs/controller/command"])
    assert same.compared == {"/mgs/gearbox/state": 101, "/mgs/controller/command": 101}
    cmp = compare_bags(runs[2], runs[0], topics=["/mgs/gearbox/state"])
    assert not cmp.agree
    assert re.fullmatch(r"/mgs/gearbox/state at t = 0\.004000 s \(message 4\): brake_angle = 0\.0002958\d+ against "
                        r"golden 0\.0002966\d+, \|diff\| 8\.187e-07 \(atol 0, rtol 0\)", cmp.first_difference), \
        cmp.first_difference
    loose = compare_bags(runs[2], runs[0], topics=["/mgs/gearbox/state"], atol=1e3)
    assert loose.agree, loose.first_difference
    with pytest.raises(AssertionError, match="topics missing: /mgs/nothing"):
        assert_bags_match(runs[1], runs[0], topics=["/mgs/nothing"])


def test_rerun_says_it_cannot_reproduce_a_replaced_participant(mgs_twin):
    from mgs_twin.recording.rerun import rerun_bag
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    from pi_speed_controller import PISpeedController
    twin = mgs_twin("default", replace={"controller": PISpeedController()}, duration_s=0.05)
    twin.run_to_end()
    twin.close()
    with pytest.raises(ValueError, match=r"controller=pi_speed_controller\.PISpeedController \(in the test's "
                                         r"process\).*cannot reproduce this run"):
        rerun_bag(twin.bag_dir, log=lambda s: None)
