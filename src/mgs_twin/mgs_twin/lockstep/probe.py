"""A listener that keeps every message of the twin's port topics, as bytes.

Used to compare runs exactly (the bytes come from one encoder, so equal
values give equal bytes) and by the test harness to read topics.  It is a
:class:`~mgs_twin.lockstep.protocol.ListenerNode`: the coordinator waits for it like
for any participant, so no burst of steps can outrun it.  Declare it in
``TwinSpec.listeners`` too, so producers wait for its subscriptions before
the first step.
"""
from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

from mgs_twin.wire.conversions import PORTS
from mgs_twin.lockstep.protocol import DEFAULT_WINDOW_STEPS, ListenerNode


class PortProbe(ListenerNode):
    def __init__(self, ports: Sequence[str], *, namespace: str = "mgs", context=None,
                 name: str = "probe", window_steps: int = DEFAULT_WINDOW_STEPS, dt_ns: int = 1_000_000):
        super().__init__(name, ports, namespace=namespace, context=context, window_steps=window_steps,
                         dt_ns=dt_ns)
        self.received: Dict[str, List[Tuple[int, bytes]]] = {p: [] for p in ports}

    def on_message(self, port: str, stamp_ns: int, data: bytes) -> None:
        self.received[port].append((stamp_ns, bytes(data)))

    def values(self, port: str):
        """Decoded (stamp_ns, value) of a port, in arrival order."""
        return [PORTS[port].decode(b) for _, b in self.received[port]]

    def latest(self, port: str):
        """The last value of a port (decoded), or None before the first message."""
        got = self.received[port]
        return PORTS[port].decode(got[-1][1])[1] if got else None
