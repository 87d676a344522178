"""CLI manners (issue 16 item 6): ``--version``, every option's help with its default,
the exit codes in ``--help`` as README lists them, ``mgs sweep``'s default duration and
its refusal to overwrite the shipped baselines, the quick suite, pytest's timeout and
the linter."""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mgs_twin import cli

ROOT = Path(__file__).resolve().parents[1]


def _parsers(parser: argparse.ArgumentParser, path=("mgs",)):
    """Every (command path, parser) of the ``mgs`` tree, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, path + (name,))


def test_version_names_the_package_version(capsys):
    from mgs_twin.api import software_version
    assert cli.main(["--version"]) == 0
    out = capsys.readouterr().out.strip()
    assert out == f"mgs (mgs_twin) {software_version()}"
    # the version of the installed distribution, then (in a checkout) +g<commit>[.dirty]
    assert re.fullmatch(rf"mgs \(mgs_twin\) {re.escape(importlib.metadata.version('mgs_twin'))}"
                        r"(\+g[0-9a-f]{12}(\.dirty)?)?", out), out


def test_every_option_help_shows_its_default():
    missing = []
    n = 0
    for path, parser in _parsers(cli._parser()):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if (not action.option_strings or action.required
                    or isinstance(action, (argparse._HelpAction, cli._VersionAction))):
                continue
            n += 1
            text = formatter._expand_help(action) if action.help else ""
            if not re.search(r"\bdefault\b", text):
                missing.append(f"{' '.join(path)} {'/'.join(action.option_strings)}: {text!r}")
    assert n > 60                              # every verb was walked
    assert not missing, "options whose help does not show the default:\n" + "\n".join(missing)
    # and the formatter shows it in the rendered help, e.g. replay's rate
    rp = dict(_parsers(cli._parser()))[("mgs", "replay")]
    assert re.search(r"-r X, --rate X\s+playback speed factor \(default: 1\.0\)", rp.format_help())


def _readme_exit_codes() -> list[str]:
    text = (ROOT / "README.md").read_text()
    table = text[text.index("| code | meaning |"):].split("\n\n")[0]
    codes = []
    for line in table.splitlines()[2:]:
        codes += re.findall(r"\d+", line.split("|")[1])
    return codes


def test_help_lists_the_exit_codes_readme_documents(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    listed = out[out.index("exit codes:"):]
    readme = _readme_exit_codes()
    assert {"0", "1", "2", "3", "130", "143"} <= set(readme)
    for code in readme:
        assert re.search(rf"(^|\s|/){code}(\s|/)", listed), f"exit code {code} is not in mgs --help"
    # the codes the CLI returns are the documented ones
    assert {cli.EXIT_OK, cli.EXIT_FAILED, cli.EXIT_BAD_INPUT, cli.EXIT_SIGINT, cli.EXIT_SIGTERM,
            cli.EXIT_BROKEN_PIPE} \
        <= {int(c) for c in readme}
    from mgs_twin.guard.parent import EXIT_COORDINATOR_GONE
    assert str(EXIT_COORDINATOR_GONE) in readme


def test_sweep_default_duration_is_what_made_the_shipped_baselines():
    import inspect

    from mgs_twin.diagnosis.baselines import CALIBRATION_FILE, shipped_dir, sweep
    made = json.loads((shipped_dir() / CALIBRATION_FILE).read_text())["duration_s"]
    a = cli._parser().parse_args(["sweep"])
    assert a.duration == made == cli.SWEEP_DURATION_S
    assert inspect.signature(sweep).parameters["duration_s"].default == made
    assert a.out is None and a.force is False


def test_sweep_keeps_the_shipped_baselines_unless_told(capsys):
    from mgs_twin.diagnosis.baselines import BASELINE_FILE, CALIBRATION_FILE, shipped_dir
    before = {f: (shipped_dir() / f).read_bytes() for f in (BASELINE_FILE, CALIBRATION_FILE)}
    assert cli.main(["sweep", "--duration", "1"]) == cli.EXIT_BAD_INPUT      # refused before any run
    err = capsys.readouterr().err
    assert "would overwrite the shipped" in err and "--force" in err and "-o DIR" in err
    assert BASELINE_FILE in err and CALIBRATION_FILE in err
    assert {f: (shipped_dir() / f).read_bytes() for f in before} == before


def test_pytest_timeout_is_configured(pytestconfig):
    assert pytestconfig.pluginmanager.hasplugin("timeout")            # pytest-timeout is loaded
    assert float(pytestconfig.getini("timeout")) == 600.0
    assert pytestconfig.getini("timeout_method") == "thread"           # works with ROS threads


def test_make_has_the_quick_suite_and_lints_before_the_tests():
    make = (ROOT / "Makefile").read_text()
    assert re.search(r'^test-fast: .*\n\t.*MARK="not slow" scripts/test.sh', make, re.M)
    assert re.search(r"^test: setup-test lint$", make, re.M)
    assert re.search(r"^lint: .*\n\t\$\(VENV\)/bin/ruff check \.$", make, re.M)
    assert re.search(r"^make test$", (ROOT / ".ci" / "run").read_text(), re.M)   # CI: README's command
    assert "ruff check" not in (ROOT / ".ci" / "run").read_text()               # once, through make test


def test_ruff_passes_on_the_code_base():
    ruff = Path(sys.executable).parent / "ruff"
    assert ruff.is_file(), "ruff is pinned in ros2_ws/requirements-test.txt: run make setup-test"
    pinned = re.search(r"^ruff==(\S+)$", (ROOT / "ros2_ws" / "requirements-test.txt").read_text(), re.M)
    assert pinned and importlib.metadata.version("ruff") == pinned.group(1)
    res = subprocess.run([str(ruff), "check", "--no-cache", "."], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    # and it does find what the rules select: an unused import, an undefined name
    bad = subprocess.run([str(ruff), "check", "--no-cache", "--config", str(ROOT / "ruff.toml"),
                          "--stdin-filename", "bad.py", "-"], input="import os\nprint(undefined)\n",
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "F401" in bad.stdout and "F821" in bad.stdout


@pytest.mark.parametrize("argv", [["sweep", "--help"], ["run", "--help"], ["replay", "--help"]])
def test_verb_help_exits_zero(argv, capsys):
    assert cli.main(argv) == 0
    assert "(default:" in capsys.readouterr().out


def test_a_reader_that_leaves_early_ends_the_command_quietly(tmp_path):
    """``mgs bag info BAG | head -1``: the command stops at the broken pipe with 141 (128 +
    SIGPIPE, as a shell tool) and nothing on stderr; it printed "unexpected error
    BrokenPipeError" before."""
    import subprocess
    import sys
    from mgs_twin.bag import BagWriter
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        w.add_topic("/t", "std_msgs/msg/Float64")
        for i in range(3):
            w.write("/t", b"\x00\x01\x00\x00" + bytes(8), log_time_ns=i + 1)
    code = "import sys; from mgs_twin.cli import main; sys.exit(main(['bag', 'info', sys.argv[1]]))"
    # a reader that takes nothing: the pipe is closed before mgs writes its first line
    proc = subprocess.Popen([sys.executable, "-c", code, str(bag)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    with proc.stderr:
        err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == cli.EXIT_BROKEN_PIPE, err
    assert err == "", err
