"""``mgs up FILE.yaml``: the twin and the user's nodes, started, watched, torn down in order.

:func:`start` brings up a bring-up file (:mod:`mgs_twin.bringup.config`): a
twin under the test harness's handle (:class:`~mgs_twin.testing.TwinHandle`,
its own ROS domain unless one is given), with an
:class:`~mgs_twin.simtime.OrdinaryNode` in place of every participant a
node ``replaces``, and every node's process (command, ``--ros-args`` from its
params, params file and remaps, env, cwd).  Each process's output is
streamed line by line with the prefix ``[name]``.  The handle starts the
run only when every node in the loop is on its topics and ``/clock``; a node
beside the loop is waited for until its ROS node is in the graph.
:func:`stop` ends the nodes in the reverse order of the file (SIGINT, then
SIGTERM, then SIGKILL, 3 s apart), then the twin.  The ``mgs_twin`` fixture
takes the same file: ``mgs_twin(bringup="FILE.yaml")``.
"""
from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections import deque
from typing import IO, Any, List, Optional

from .config import Bringup, load_bringup


def _pump(name: str, pipe: IO[bytes], out: Optional[IO[str]], tail: deque) -> None:
    for raw in iter(pipe.readline, b""):
        line = raw.decode("utf-8", "replace").rstrip("\n")
        tail.append(line)
        if out is not None:
            try:
                out.write(f"[{name}] {line}\n")
                out.flush()
            except ValueError:           # the stream was closed (interpreter shutting down)
                pass
    pipe.close()


def start(bringup, *, out: Optional[IO[str]] = sys.stdout, **options: Any):
    """Bring up ``bringup`` (a :class:`Bringup` or a path); returns the started
    :class:`~mgs_twin.testing.TwinHandle` (``handle.bringup_procs``: name -> Popen).
    ``options`` go to the handle (``record``, ``workdir``, ``domain_id``, ...)."""
    from ..testing.harness import TwinError, TwinHandle

    b: Bringup = bringup if isinstance(bringup, Bringup) else load_bringup(bringup)
    opts = {"startup_timeout_s": b.startup_timeout_s, **dict(b.overrides), **options}
    handle = TwinHandle(b.scenario, replace=b.replace(), **opts)
    handle.bringup = b
    handle.bringup_procs = {}
    try:
        for n in b.nodes:
            tail: deque = deque(maxlen=40)
            kw = dict(stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=n.cwd, env=dict(n.env))
            if n.replaces:
                proc = handle.spawn(n.replaces, n.argv(), **kw)
                handle._tails[n.replaces] = tail
            else:
                proc = handle.spawn_beside(n.name, n.argv(), **kw)
                handle._tails[n.name] = tail
            threading.Thread(target=_pump, args=(n.name, proc.stdout, out, tail), daemon=True).start()
            handle.bringup_procs[n.name] = proc
        handle.start()                       # every node in the loop on its topics and /clock
        beside = [n for n in b.nodes if not n.replaces]
        if beside:
            graph = handle.twin.coordinator

            def ready() -> bool:
                for n in beside:
                    rc = handle.bringup_procs[n.name].poll()
                    if rc is not None:
                        tail = handle.stderr_tail(n.name)
                        raise TwinError(f"node {n.name!r} ({' '.join(n.command)}) exited with code {rc} before "
                                        f"it was ready" + (f"; its output ends:\n{tail}" if tail else ""))
                names = {(ns.rstrip("/") + "/" + nm) for nm, ns in graph.get_node_names_and_namespaces()}
                names |= {nm for nm, _ in graph.get_node_names_and_namespaces()}
                return all(n.node in names or n.node.lstrip("/") in names for n in beside)

            handle.wait_until(ready, b.startup_timeout_s,
                              "nodes beside the loop in the ROS graph: " + ", ".join(n.node for n in beside))
    except BaseException:
        stop(handle)
        raise
    return handle


def stop(handle) -> None:
    """End the bring-up's nodes in the reverse order of the file (SIGINT, SIGTERM,
    SIGKILL), then the twin (its bag is closed)."""
    from ..testing.harness import _stop_process
    procs = getattr(handle, "bringup_procs", {})
    for name in reversed(list(procs)):
        _stop_process(procs[name], first_wait_s=0.0)
    handle.close()


def up(path, *, until_s: Optional[float] = None, out: IO[str] = sys.stdout, log=print, **options: Any) -> int:
    """``mgs up``: bring up, run to ``until_s`` (default: the scenario's end), tear down.
    Returns 0 when the run completed, 1 when it failed (the message names who)."""
    from ..testing.harness import TwinError
    handle = start(path, out=out, **options)
    try:
        log(f"mgs up: {len(handle.bringup.nodes)} node(s) ready; running {handle.scenario.name!r} "
            f"to t = {handle.duration if until_s is None else until_s:g} s (domain {handle.domain_id})")
        t0 = time.monotonic()
        try:
            t = handle.run_until(handle.duration if until_s is None else until_s)
        except TwinError as exc:
            log(f"mgs up: the run failed: {exc}")
            return 1
        wall = time.monotonic() - t0
        log(f"mgs up: reached t = {t:g} s in {wall:.2f} s of wall time ({t / wall:.2f}x real time)")
        if handle.bag_dir is not None:
            log(f"mgs up: bag {handle.bag_dir}")
        return 0
    finally:
        stop(handle)


__all__: List[str] = ["start", "stop", "up"]
