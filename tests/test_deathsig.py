"""A node spawned by a test dies with the test's process (mgs_twin.bringup.deathsig).

The parent here is a real process that spawns a child through
``TwinHandle.spawn`` and is then killed with SIGKILL (no teardown runs, as
when pytest crashes): the child must be gone within a few seconds.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from mgs_twin.bringup.deathsig import main as deathsig_main
from mgs_twin.bringup.deathsig import wrap

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")

PARENT = textwrap.dedent("""
    import os, sys
    from mgs_twin.simtime import OrdinaryNode
    from mgs_twin.testing import TwinHandle
    h = TwinHandle("default", replace={"controller": OrdinaryNode()}, physics="trivial", record=False,
                   workdir=sys.argv[1])
    p = h.spawn("controller", [sys.executable, "-c", "import time; time.sleep(120)"], stderr=None)
    print(p.pid, flush=True)
    sys.stdin.readline()                  # until the test has seen the child run
    os.kill(os.getpid(), 9)               # no teardown: a crashed test process
""")


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not reaped by init yet, counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_spawned_node_dies_with_a_killed_test_process(tmp_path):
    with subprocess.Popen([sys.executable, "-c", PARENT, str(tmp_path)], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, text=True) as parent:
        _kill_parent_after(parent)


def _kill_parent_after(parent):
    try:
        child = int(parent.stdout.readline())
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:      # the shim has exec'd the command: same pid, its command line
            with open(f"/proc/{child}/cmdline", "rb") as f:
                cmdline = f.read()
            if b"time.sleep(120)" in cmdline and b"deathsig" not in cmdline:
                break
            time.sleep(0.02)
        else:
            pytest.fail("the spawned command did not start")
        assert alive(child)
        parent.stdin.write("\n")
        parent.stdin.flush()
        assert parent.wait(10) == -signal.SIGKILL
        deadline = time.monotonic() + 5.0
        while alive(child) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not alive(child), f"child {child} outlived its killed parent"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_the_shim_names_a_command_it_cannot_run_and_a_bad_call(capsys):
    assert deathsig_main([str(os.getppid()), "--", "/nonexistent/mgs-node"]) == 127
    assert "cannot run '/nonexistent/mgs-node'" in capsys.readouterr().err
    assert deathsig_main(["12x", "--", "true"]) == 2
    assert "usage:" in capsys.readouterr().err


def test_the_shim_refuses_to_start_when_its_parent_is_not_the_one_named():
    # the named parent is not this process's parent (it "ended" before the request)
    r = subprocess.run(wrap(["true"], parent_pid=1), capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "its parent (pid 1) has ended" in r.stderr


def test_the_command_keeps_its_exit_code_and_pid():
    p = subprocess.Popen(wrap([sys.executable, "-c", "import os, sys; print(os.getpid()); sys.exit(3)"]),
                         stdout=subprocess.PIPE, text=True)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 3 and int(out) == p.pid
