"""Topic selection with rosbag2's options: ``--topics``, ``-e/--regex``,
``-x/--exclude-regex``, ``--exclude-topics``.

rosbag2 (Jazzy) selects a topic when it is among ``topics`` **or** matches the
regular expression (neither given: every topic), and drops it when it is among
``exclude_topics`` or matches the exclude expression.  The player matches the
whole name (``std::regex_match`` in ``rosbag2_storage_mcap/src/mcap_storage.cpp``);
the recorder keeps topics *containing* a match (``ros2 bag record --help``:
"containing provided regular expression", ``std::regex_search``), hence ``mode``.
Python's :mod:`re` stands in for ECMAScript ``std::regex``: the same for the
character classes, alternations and anchors topic patterns use.
"""
from __future__ import annotations

import re
from typing import Iterable, List, Optional, Sequence


def compile_regex(option: str, pattern: Optional[str]) -> Optional["re.Pattern[str]"]:
    """``pattern`` compiled, None for None or ""; a bad one is a ValueError naming ``option``."""
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise ValueError(f"{option} {pattern!r} is not a valid regular expression: {exc}") from None


def select_topics(names: Iterable[str], *, topics: Optional[Sequence[str]] = None,
                  regex: Optional[str] = None, exclude_regex: Optional[str] = None,
                  exclude_topics: Optional[Sequence[str]] = None, mode: str = "match",
                  option_prefix: str = "") -> List[str]:
    """The names (in their order) that rosbag2's filter keeps (module docstring).

    Parameters
    ----------
    names : iterable of str
        Candidate topic names (the bag's, or what the twin publishes).
    topics, exclude_topics : sequence of str or None
        Explicit lists (None or empty: no restriction / nothing excluded).
    regex, exclude_regex : str or None
        Regular expressions (None or "": none).
    mode : {"match", "search"}
        Whole-name match (the player) or a match anywhere in the name (the recorder).
    option_prefix : str
        Prefix of the option names in error messages.

    Raises
    ------
    ValueError
        A regular expression that does not compile (names the option and the pattern).
    """
    if mode not in ("match", "search"):
        raise ValueError(f"mode must be 'match' or 'search', got {mode!r}")
    inc = compile_regex(f"{option_prefix}--regex", regex)
    exc = compile_regex(f"{option_prefix}--exclude-regex", exclude_regex)

    def hit(rx, name: str) -> bool:
        return bool(rx.fullmatch(name) if mode == "match" else rx.search(name))

    listed = set(topics or ())
    dropped = set(exclude_topics or ())
    out = []
    for name in names:
        if name in dropped or (exc is not None and hit(exc, name)):
            continue
        if (not listed and inc is None) or name in listed or (inc is not None and hit(inc, name)):
            out.append(name)
    return out
