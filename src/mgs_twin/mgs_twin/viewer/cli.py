"""``--foxglove [PORT]`` of ``mgs run``, ``mgs live`` and ``mgs replay`` (thin over :mod:`.bridge`)."""
from __future__ import annotations

import argparse
import contextlib
from typing import Callable, Optional

from .bridge import DEFAULT_PORT


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a TCP port 0-65535 (0: any free one), got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port 0-65535 (0: any free one), got {port}")
    return port


def add_foxglove_option(p: argparse.ArgumentParser) -> None:
    """``--foxglove [PORT]`` (no value: 8765, Foxglove's and Lichtblick's default)."""
    p.add_argument("--foxglove", type=_port, nargs="?", const=DEFAULT_PORT, default=None, metavar="PORT",
                   help=f"serve the topics over the Foxglove WebSocket protocol on ws://127.0.0.1:PORT "
                   f"(default port {DEFAULT_PORT}; layout: docs/foxglove/layout.json)")


def foxglove_bridge(port: Optional[int], domain_id: Optional[int],
                    log: Callable[[str], None] = print):
    """A started :class:`~.bridge.FoxgloveBridge` as a context manager, or a no-op one
    when ``port`` is None.  The domain is the command's (``--domain``, else
    ``ROS_DOMAIN_ID``, else 0).

    Raises
    ------
    OSError
        The port cannot be bound (named).
    """
    if port is None:
        return contextlib.nullcontext()
    from mgs_twin.guard.inputs import effective_domain

    from .bridge import FoxgloveBridge
    return FoxgloveBridge(port, domain_id=effective_domain(domain_id), log=log)
