"""Run a command that dies with the process that started it (Linux ``PR_SET_PDEATHSIG``).

    python -m mgs_twin.bringup.deathsig PARENT_PID -- COMMAND [ARG ...]

A node started by a test (``TwinHandle.spawn``) or by ``mgs up`` must not
outlive its parent when the parent is killed (a crashed or SIGKILLed
pytest never runs its teardown): it would keep publishing on the test's
ROS domain.  This asks the kernel (``prctl(PR_SET_PDEATHSIG, SIGTERM)``,
prctl(2)) to send the child SIGTERM when the thread that started it ends,
checks that the parent is still ``PARENT_PID`` (it may have died before the
request), then replaces itself with ``COMMAND`` (``execvp``): the death
signal survives ``execve``, and the command keeps this process's pid, so
the parent's ``Popen`` handle, ``pin`` and ``/proc`` reads are about the
command itself.  This runs in a process of its own (not as Popen's
``preexec_fn``, which is unsafe in a parent with threads, as the twin's is).

Notes (prctl(2)): the signal follows the *thread* that forked the child, so
the parent must start it from a thread that lives as long as the child
should (the test's or the CLI's main thread); a set-user-ID command clears
it.  Elsewhere than Linux the command is run without it.
"""
from __future__ import annotations

import os
import signal
import sys
from typing import List, Sequence

PR_SET_PDEATHSIG = 1        # <linux/prctl.h>


def wrap(args: Sequence[str], parent_pid: int | None = None) -> List[str]:
    """``args`` as a command line that dies with this process (SIGTERM); unchanged
    where the kernel has no ``PR_SET_PDEATHSIG`` (not Linux)."""
    if not sys.platform.startswith("linux"):
        return list(args)
    pid = os.getpid() if parent_pid is None else parent_pid
    return [sys.executable, "-m", "mgs_twin.bringup.deathsig", str(pid), "--", *args]


def set_death_signal(sig: int = signal.SIGTERM) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent thread ends."""
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"prctl(PR_SET_PDEATHSIG): {os.strerror(err)}")


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 3 or argv[1] != "--" or not argv[0].isdigit():
        print("usage: python -m mgs_twin.bringup.deathsig PARENT_PID -- COMMAND [ARG ...]", file=sys.stderr)
        return 2
    parent, command = int(argv[0]), argv[2:]
    set_death_signal()
    if os.getppid() != parent:         # the parent ended before the request: it would never come
        print(f"mgs: not starting {command[0]}: its parent (pid {parent}) has ended", file=sys.stderr)
        return 1
    try:
        os.execvp(command[0], command)
    except OSError as exc:
        print(f"mgs: cannot run {command[0]!r}: {exc.strerror}", file=sys.stderr)
        return 127
    return 0   # not reached


if __name__ == "__main__":
    sys.exit(main())
