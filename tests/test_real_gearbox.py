"""The real recordings (../shared/data/spectraquest-gearbox): studies/real_gearbox.py on part of them."""
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / ".." / "shared" / "data" / "spectraquest-gearbox"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not (DATA / "h30hz90.csv.gz").exists(),
                                 reason=f"the SpectraQuest recordings are not at {DATA}")]


def _study():
    spec = importlib.util.spec_from_file_location("real_gearbox", REPO / "studies" / "real_gearbox.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("real_gearbox", mod)        # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("load", [30, 90])
def test_learned_on_60_percent_of_the_healthy_file_the_rest_passes_and_the_broken_tooth_is_flagged(tmp_path, load):
    r = _study().run_load(DATA, load, tmp_path, "all")      # one verdict over the four accelerometers
    assert r.healthy_windows >= 20 and r.broken_windows >= 45
    assert r.false_alarm_share <= 0.05                       # the issue: <= 5 % false-alarm windows
    assert r.detected_share >= 0.5                           # the aim, here per load
    # the decision rests on fault evidence (sideband / envelope families, NB4, ER, residual)
    assert all(k.split("/")[-1].startswith(("vib.sbfam_s1_", "vib.env_s1_", "vib.nb4", "vib.er", "vib.res_"))
               for k in r.deciding)


def test_the_verdicts_do_not_depend_on_the_nominal_sample_rate(tmp_path):
    st = _study()
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = st.run_load(DATA, 90, tmp_path / "a", "a1", sample_rate=5000.0)
    b = st.run_load(DATA, 90, tmp_path / "b", "a1", sample_rate=12_900.0)
    assert (a.false_alarms, a.detected, a.healthy_windows, a.broken_windows) == \
        (b.false_alarms, b.detected, b.healthy_windows, b.broken_windows)
    np.testing.assert_allclose(a.broken_scores, b.broken_scores, rtol=1e-9)
    np.testing.assert_allclose(a.healthy_scores, b.healthy_scores, rtol=1e-9)


def test_mgs_diagnose_gives_each_recording_a_run_verdict_against_a_reference_of_other_loads(tmp_path):
    """As a user would: ``mgs bag import``, ``mgs baseline learn`` on the healthy 0 % and 90 %
    loads, ``mgs diagnose`` of recordings at loads the reference never saw (interpolated in
    load). The run verdict is the level most windows hold: OK for the healthy files (measured
    2 % and 0 % of windows flagged), WARN or ERROR for the broken tooth (96 % and 74 %)."""
    import json

    from mgs_twin.cli import main
    names = ("h30hz0", "h30hz90", "h30hz30", "h30hz60", "b30hz30", "b30hz60")
    for n in names:
        assert main(["bag", "import", str(DATA / f"{n}.csv.gz"), "--rig", "spectraquest", "--load",
                     n.split("hz")[1], "-o", str(tmp_path / n)]) == 0
    ref = tmp_path / "ref.json"
    assert main(["baseline", "learn", str(tmp_path / "h30hz0"), str(tmp_path / "h30hz90"), "-o", str(ref)]) == 0
    for n in names[2:]:
        assert main(["diagnose", str(tmp_path / n), "--baseline", str(ref), "--no-figures"]) == 0
        rep = json.loads((tmp_path / n / "report.json").read_text())
        flagged = (rep["counts"]["WARN"] + rep["counts"]["ERROR"]) / sum(rep["counts"].values())
        if n.startswith("h"):
            assert rep["verdict"] == "OK" and flagged <= 0.05, (n, rep["counts"])
        else:
            assert rep["verdict"] in ("WARN", "ERROR") and flagged >= 0.6, (n, rep["counts"])
