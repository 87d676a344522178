"""Compare a twin's bag with a golden bag: topics, tolerances, the first difference.

    from mgs_twin.testing.golden import assert_bags_match
    assert_bags_match(twin.bag_dir, "tests/golden/step_1000rpm", topics=["/mgs/gearbox/state"],
                      atol=1e-9, rtol=1e-6)

Messages are matched per topic in log-time order (the simulated stamp); two
messages agree when their stamps are equal and every numeric field (arrays
elementwise) satisfies ``|a - b| <= atol + rtol * |b|`` (``b`` golden), and
every other field is equal.  Each bag is decoded with the schema stored in it
(a changed message definition shows as a field only in one of them).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np


@dataclass
class BagComparison:
    """What :func:`compare_bags` found.  ``first_difference`` is None when the bags agree."""

    topics: List[str]
    compared: Dict[str, int] = field(default_factory=dict)
    first_difference: Optional[str] = None

    @property
    def agree(self) -> bool:
        return self.first_difference is None


def _close(a: Any, b: Any, atol: float, rtol: float) -> bool:
    if isinstance(a, (bytes, str, bool)) or isinstance(b, (bytes, str, bool)):
        return a == b
    try:
        x = np.asarray(a, dtype=np.float64)
        y = np.asarray(b, dtype=np.float64)
    except (TypeError, ValueError):
        return a == b
    if x.shape != y.shape:
        return False
    return bool(np.all((x == y) | (np.abs(x - y) <= atol + rtol * np.abs(y))))


def _where(a: Any, b: Any) -> str:
    try:
        x, y = np.atleast_1d(np.asarray(a, dtype=np.float64)), np.atleast_1d(np.asarray(b, dtype=np.float64))
        if x.shape != y.shape:
            return f"lengths {x.shape} and {y.shape}"
        i = int(np.argmax(np.abs(x - y) != 0))
        return (f"{float(x[i])!r} against golden {float(y[i])!r}" + (f" (element {i})" if x.size > 1 else "")
                + f", |diff| {abs(x[i] - y[i]):.3e}")
    except (TypeError, ValueError):
        return f"{a!r} against golden {b!r}"


def compare_bags(actual, golden, topics: Optional[Sequence[str]] = None, *, atol: float = 0.0,
                 rtol: float = 0.0) -> BagComparison:
    """Compare bag folder ``actual`` with bag folder ``golden`` on ``topics``
    (default: every topic of the golden bag)."""
    from ..bag.info import info
    from ..bag.reader import read_messages
    from mgs_twin.recording.rerun import _Decoders

    a_info, g_info = info(Path(actual)), info(Path(golden))
    names = list(topics) if topics is not None else sorted(g_info.topics)
    cmp = BagComparison(topics=names)
    missing = [t for t in names if t not in g_info.topics] + [t for t in names if t not in a_info.topics]
    if missing:
        where = ", ".join(f"{t} (not in {'the golden bag' if t not in g_info.topics else 'the bag'})"
                          for t in dict.fromkeys(missing))
        cmp.first_difference = f"topics missing: {where}"
        return cmp
    dec = _Decoders()
    for topic in names:
        if a_info.topics[topic].type != g_info.topics[topic].type:
            cmp.first_difference = (f"{topic}: type {a_info.topics[topic].type} against golden "
                                    f"{g_info.topics[topic].type}")
            return cmp
        am = list(read_messages(actual, topics=[topic]))
        gm = list(read_messages(golden, topics=[topic]))
        n = min(len(am), len(gm))
        cmp.compared[topic] = n
        for i in range(n):
            a, g = am[i], gm[i]
            if a.log_time_ns != g.log_time_ns:
                cmp.first_difference = (f"{topic} message {i}: stamp {a.log_time_ns * 1e-9:.6f} s against golden "
                                        f"{g.log_time_ns * 1e-9:.6f} s (a message missing or extra)")
                return cmp
            if a.data == g.data:
                continue
            fa = dec.decode(a.type, a_info.topics[topic].schema_text, a.data)
            fg = dec.decode(g.type, g_info.topics[topic].schema_text, g.data)
            for key in sorted(set(fa) | set(fg)):
                if key not in fa or key not in fg:
                    cmp.first_difference = (f"{topic} at t = {a.log_time_ns * 1e-9:.6f} s: field {key!r} only in "
                                            f"{'the golden bag' if key not in fa else 'the bag'}")
                    return cmp
                if not _close(fa[key], fg[key], atol, rtol):
                    cmp.first_difference = (f"{topic} at t = {a.log_time_ns * 1e-9:.6f} s (message {i}): {key} = "
                                            f"{_where(fa[key], fg[key])} (atol {atol:g}, rtol {rtol:g})")
                    return cmp
        if len(am) != len(gm):
            cmp.first_difference = (f"{topic}: {len(am)} messages against golden {len(gm)} (equal over the first "
                                    f"{n})")
            return cmp
    return cmp


def assert_bags_match(actual, golden, topics: Optional[Sequence[str]] = None, *, atol: float = 0.0,
                      rtol: float = 0.0) -> BagComparison:
    """:func:`compare_bags`, raising ``AssertionError`` with the first difference."""
    cmp = compare_bags(actual, golden, topics, atol=atol, rtol=rtol)
    if not cmp.agree:
        raise AssertionError(f"bag {actual} differs from golden {golden}: {cmp.first_difference}")
    return cmp


__all__ = ["BagComparison", "assert_bags_match", "compare_bags"]
