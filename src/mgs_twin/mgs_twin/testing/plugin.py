"""pytest plugin of the twin (entry point ``pytest11: mgs_twin``).

Fixture ``mgs_twin``: a factory; ``mgs_twin(scenario="default", **options)``
(or ``mgs_twin(bringup="FILE.yaml", **options)``, the file of ``mgs up``: started
with its nodes, ready)
returns a :class:`~mgs_twin.testing.harness.TwinHandle` (options: see its
docstring) in a private ROS domain and ``rclpy.Context``.  Every handle is
closed at teardown.  Bad input (unknown scenario, participant, port) raises at
the call, naming the choices.

When a test fails, the bag of each of its twins is copied to
``--mgs-keep-bags`` (default ``.pytest_cache/d/mgs_twin_bags`` under the
rootdir) and its path is added to the failure report (section "mgs_twin").

Importing this module is cheap: ROS is imported only when a twin is made.
"""
from __future__ import annotations

from pathlib import Path
from typing import List

import pytest

_HANDLES = pytest.StashKey[List]()


def pytest_addoption(parser):
    group = parser.getgroup("mgs_twin")
    group.addoption("--mgs-keep-bags", default=None, metavar="DIR",
                    help="where the bags of failed twin tests are kept "
                         "(default: .pytest_cache/d/mgs_twin_bags)")


def _keep_dir(config) -> Path:
    opt = config.getoption("--mgs-keep-bags")
    if opt:
        return Path(opt)
    cache = getattr(config, "cache", None)
    if cache is not None:
        return Path(cache.mkdir("mgs_twin_bags"))
    return Path(config.rootpath) / "mgs_twin_bags"


@pytest.fixture
def mgs_twin(request):
    """Factory of twins under test: ``twin = mgs_twin("default", replace={...})``."""
    from .harness import TwinHandle

    handles = request.node.stash.setdefault(_HANDLES, [])

    def make(scenario="default", **options) -> TwinHandle:
        bringup = options.pop("bringup", None)
        if bringup is not None:         # the file of `mgs up`: twin, nodes, ready (mgs_twin.bringup)
            from ..bringup.up import start
            h = start(bringup, out=None, **options)
        else:
            h = TwinHandle(scenario, **options)
        handles.append(h)
        return h

    yield make
    errors = []
    for h in handles:
        try:
            h.discard()
        except Exception as exc:  # noqa: BLE001 - every handle is closed; report the first error
            errors.append(exc)
    handles.clear()
    if errors:
        raise errors[0]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if not rep.failed:
        return
    handles = item.stash.get(_HANDLES, [])
    lines = []
    for h in handles:
        if h.bag_dir is None or getattr(h, "kept_bag", None) is not None:
            continue
        try:
            dest = _keep_dir(item.config) / _safe(item.nodeid)
            kept = h.keep_bag(dest)
            h.kept_bag = kept
            if kept is not None:
                lines.append(f"twin bag kept: {kept}  (inspect: mgs bag info {kept})")
        except Exception as exc:  # noqa: BLE001 - reporting must not hide the test's failure
            lines.append(f"could not keep the twin's bag {h.bag_dir}: {type(exc).__name__}: {exc}")
    if lines:
        rep.sections.append(("mgs_twin", "\n".join(lines)))


def _safe(nodeid: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in nodeid)[-150:]
