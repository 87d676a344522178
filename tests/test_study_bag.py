"""A study that records bags (``bag: true``): each run's bag is an ordinary twin bag that
``mgs rerun`` reproduces byte for byte, and the table beside it is unchanged by recording."""
from __future__ import annotations

import io
import textwrap

import pytest

from mgs_twin.cli import main
from mgs_twin.study.api import run_study_file
from mgs_twin.study.store import read_table

pytestmark = pytest.mark.slow

STUDY = textwrap.dedent("""\
    name: bagged
    duration_s: 0.4
    diagnosis: none
    bag: {bag}
    designs:
      - name: g
        factors:
          speed_rpm: [1200.0]
          load_nm: [4.0]
    """)


def test_study_bag_is_a_twin_bag_that_reruns_identically(tmp_path, capsys):
    f = tmp_path / "b.yaml"
    f.write_text(STUDY.format(bag="true"))
    store, outcome, table = run_study_file(f, tmp_path / "out", serial=True, stream=io.StringIO())
    bags = sorted((tmp_path / "out" / "bags").iterdir())
    assert [b.name for b in bags] == [f"run-000000-{store.study.runs[0].key}"]
    assert main(["bag", "info", str(bags[0])]) == 0
    info = capsys.readouterr().out
    for topic in ("/mgs/controller/command", "/mgs/motor/state", "/mgs/gearbox/state", "/mgs/gearbox/vibration"):
        assert f"Topic: {topic} |" in info and "Count: 401 |" in info
    assert main(["rerun", str(bags[0])]) == 0
    assert "IDENTICAL" in capsys.readouterr().out
    g = tmp_path / "nobag.yaml"
    g.write_text(STUDY.format(bag="false"))
    _, _, plain = run_study_file(g, tmp_path / "plain", serial=True, stream=io.StringIO())
    a, b = read_table(table), read_table(plain)
    cols = [c for c in a.column_names if c != "run_key"]       # the key covers bag: true/false
    assert a.select(cols).equals(b.select(cols))
    assert not (tmp_path / "plain" / "bags").exists()
