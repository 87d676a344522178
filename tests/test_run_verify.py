"""``mgs run`` checks its verdict against the twin's own healthy prediction.

The run's live verdict compares with the shipped healthy table, interpolated between its
grid nodes. A healthy twin at 415 rpm, 2.33 N*m (between the 380/475 rpm and 1.25/2.5/3.75 N*m
nodes) has mesh sidebands 10 dB above the mesh line (vib.ser_mesh1 9.0 against 0.47/0.29 at the
nodes; docs/design.md, "The twin's own prediction checks the run's verdict") and the table says
ERROR in every window; a 50 % crack at 1333 rpm, 8.2 N*m sits inside the table's spread there
(widened by its interpolation error) and the table says OK. The twin's own healthy prediction
at the run's operating point (what ``mgs diagnose BAG`` uses) says OK and ERROR; ``mgs run``
prints both, the check last, ending on one line with the run's verdict.
"""
from __future__ import annotations

import re

import pytest

from mgs_twin import cli

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CHECK = "the run's verdict checked against the twin's own healthy prediction at the run's operating point"


def _verdicts(text):
    """The gear-mesh run verdicts in ``text`` (the lines counting windows: "(OK 3, UNKNOWN 1)")."""
    return re.findall(r"^  gear mesh\s+(OK|WARN|ERROR|UNKNOWN)\s+\((?:OK|WARN|ERROR|UNKNOWN) \d", text, flags=re.M)


def _run(tmp_path, capfd, domain_id, *args):
    bag = tmp_path / "bag"
    rc = cli.main(["run", *args, "--bag", str(bag), "--domain", str(domain_id)])
    out = capfd.readouterr().out
    assert rc == 0, out
    return out, bag


def test_a_healthy_run_the_table_calls_error_is_checked_ok_by_the_twins_own_prediction(tmp_path, capfd, domain_id):
    out, bag = _run(tmp_path, capfd, domain_id, "--speed", "415", "--load", "2.33", "--duration", "3")
    table, checked = out.split(CHECK)
    assert _verdicts(table) == ["ERROR"], table[-2000:]
    assert "checked below against the twin's own prediction" in table     # the first verdict says so
    assert _verdicts(checked) == ["OK"], checked          # the run's verdict, against the twin's prediction
    assert "twin's healthy prediction at 415.0 rpm, 2.330 N*m" in checked
    last = out.strip().splitlines()[-1]                                   # the run's verdict, one line, last
    assert last.startswith("verdict (the twin's own healthy prediction): gear mesh OK (table ERROR: not "
                           "confirmed)"), last
    assert (bag / "report.json").is_file()


def test_a_crack_the_table_misses_between_its_nodes_is_found_by_the_twins_own_prediction(tmp_path, capfd,
                                                                                         domain_id):
    # 1333 rpm, 8.2 N*m (also missed by the table at 520/1.8, 1111/3.3: docs/design.md); 2 s: 18 s in all
    out, _ = _run(tmp_path, capfd, domain_id, "--speed", "1333", "--load", "8.2", "--crack", "0.5", "--duration", "2")
    table, checked = out.split(CHECK)
    assert _verdicts(table) == ["OK"], table[-2000:]
    assert _verdicts(checked) == ["ERROR"], checked
    last = out.strip().splitlines()[-1]
    assert last.startswith("verdict (the twin's own healthy prediction): gear mesh ERROR (table OK: missed "
                           "between its grid nodes)"), last


def test_no_verify_leaves_the_tables_verdict_alone(tmp_path, capfd, domain_id):
    out, _ = _run(tmp_path, capfd, domain_id, "--speed", "415", "--load", "2.33", "--duration", "1.6", "--no-verify")
    assert CHECK not in out and "ERROR" in " ".join(_verdicts(out)), out
    assert out.strip().splitlines()[-1].startswith("verdict (the healthy table, not checked: --no-verify): "
                                                   "gear mesh ERROR"), out


def test_ctrl_c_during_the_check_ends_it_at_once_and_the_bag_stays_whole(tmp_path, domain_id):
    # the check is seconds of batch twin after the bag was closed: Ctrl-C there ends mgs run at
    # once (exit 130), not after the check (it waited ~10 s before: the run's handler only noted it)
    import os
    import signal
    import subprocess
    import sys
    import time

    from mgs_twin.bag import info
    bag = tmp_path / "bag"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "run", "--duration", "1.5", "--bag", str(bag),
                             "--domain", str(domain_id)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        for line in proc.stdout:
            if line.startswith(CHECK):
                break
        time.sleep(1.0)                          # inside the check's reference runs
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
        took = time.monotonic() - t0
        err = proc.stderr.read()
    finally:
        proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    assert rc == 130 and "mgs run: interrupted (Ctrl-C)" in err, (rc, err[-2000:])
    assert took < 5.0, took
    assert "Traceback" not in err, err[-2000:]
    assert sum(info(bag).counts.values()) > 6_000            # the 1.5 s run, whole (~6,060 messages)
