"""``mgs run`` checks an alarm of its verdict against the twin's own healthy prediction.

The run's live verdict compares with the shipped healthy table, interpolated between its
grid nodes; a healthy twin at 415 rpm, 2.33 N*m (between the 380/475 rpm and 1.25/2.5/3.75 N*m
nodes) has mesh sidebands 10 dB above the mesh line (vib.ser_mesh1 9.0 against 0.47/0.29 at the
nodes; docs/design.md, "The twin's own prediction checks an alarm") and the table says ERROR
in every window. The twin's own healthy prediction at the run's operating point (what
``mgs diagnose BAG`` uses) says OK; ``mgs run`` prints both, the check last, ending on one
line with the run's verdict.
"""
from __future__ import annotations

import re

import pytest

from mgs_twin import cli

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CHECK = "checked against the twin's own healthy prediction at the run's operating point"


def _verdicts(text):
    """The gear-mesh run verdicts in ``text`` (the lines counting windows: "(OK 3, UNKNOWN 1)")."""
    return re.findall(r"^  gear mesh\s+(OK|WARN|ERROR|UNKNOWN)\s+\((?:OK|WARN|ERROR|UNKNOWN) \d", text, flags=re.M)


def test_a_healthy_run_the_table_calls_error_is_checked_ok_by_the_twins_own_prediction(tmp_path, capfd, domain_id):
    bag = tmp_path / "b415"
    rc = cli.main(["run", "--speed", "415", "--load", "2.33", "--duration", "3", "--bag", str(bag),
                   "--domain", str(domain_id)])
    out = capfd.readouterr().out
    assert rc == 0, out
    table, checked = out.split(CHECK)
    assert _verdicts(table) == ["ERROR"], table[-2000:]
    assert "gear mesh alarmed against the healthy table" in table
    assert _verdicts(checked) == ["OK"], checked          # the run's verdict, against the twin's prediction
    assert "twin's healthy prediction at 415.0 rpm, 2.330 N*m" in checked
    assert "checked below against the twin's own prediction" in table     # the first verdict says so
    last = out.strip().splitlines()[-1]                                   # the run's verdict, one line, last
    assert last.startswith("verdict (the twin's own healthy prediction): gear mesh OK (table ERROR: not "
                           "confirmed)"), last
    assert (bag / "report.json").is_file()


def test_no_verify_leaves_the_tables_verdict_alone(tmp_path, capfd, domain_id):
    rc = cli.main(["run", "--speed", "415", "--load", "2.33", "--duration", "1.6", "--bag", str(tmp_path / "b"),
                   "--domain", str(domain_id), "--no-verify"])
    out = capfd.readouterr().out
    assert rc == 0 and CHECK not in out and "ERROR" in " ".join(_verdicts(out)), out
