"""A rig bag read back into arrays: the vibration frames joined on their own time base.

Frames are checked against their stamps: each frame's first-sample stamp
must follow the previous frame's by its sample count over the sample rate
(within half a sample), and the sample rate must not change; a recording
whose sample rate contradicts its stamps is an error naming the topic, the
frame and both numbers, never silently re-stamped.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .importer import LOAD_TOPIC, METADATA_NAME, VIBRATION_TOPIC

__all__ = ["RigRecording", "RecordingError", "read_rig_bag", "is_rig_bag"]


class RecordingError(ValueError):
    """A rig bag that cannot be analysed (names the bag, topic and what is wrong)."""


@dataclass(frozen=True)
class RigRecording:
    """Samples (C, N) of every channel; sample n at t0_ns + n/fs."""

    bag: str
    fs: float
    t0_ns: int
    channels: Tuple[str, ...]
    units: Tuple[str, ...]
    samples: np.ndarray
    load: Optional[float]
    load_unit: str
    metadata: Dict[str, str] = field(default_factory=dict)

    def channel(self, name: str) -> np.ndarray:
        if name not in self.channels:
            raise RecordingError(f"{self.bag}: no channel {name!r} in the recording; it has {list(self.channels)}")
        return self.samples[self.channels.index(name)]

    @property
    def duration_s(self) -> float:
        return self.samples.shape[1] / self.fs


def is_rig_bag(bag_dir: Path) -> bool:
    """True for a bag with the rig's vibration topic or the ``mgs_rig`` metadata."""
    from ..bag import info
    bi = info(bag_dir)
    return VIBRATION_TOPIC in bi.topics or METADATA_NAME in bi.metadata


def read_rig_bag(bag_dir: Path, topic: str = VIBRATION_TOPIC) -> RigRecording:
    """Read ``topic`` (VibrationFrame) and ``/rig/load`` of a rig bag (module docstring)."""
    from ..bag import info, read_messages
    from mgs_twin.wire.cdr import Codec
    from mgs_twin.wire.conversions import decode_vibration

    bag_dir = Path(bag_dir)
    bi = info(bag_dir)
    if topic not in bi.topics:
        raise RecordingError(f"{bag_dir.name}: no topic {topic} (a rig bag from `mgs bag import`); the bag "
                             f"has: {', '.join(sorted(bi.topics)) or 'no topics'}")
    meta = dict(bi.metadata.get(METADATA_NAME, {}))
    load_codec = Codec([("data", "f64")])
    blocks: List[np.ndarray] = []
    fs = t0 = None
    channels = units = None
    expect = None
    load = None
    for i, m in enumerate(read_messages(bag_dir, topics=[topic, LOAD_TOPIC])):
        if m.topic == LOAD_TOPIC:
            load = float(load_codec.decode(m.data)["data"])
            continue
        _, v = decode_vibration(m.data)
        if fs is None:
            fs, t0, channels, units = v.sample_rate, v.t0_ns, v.channels, v.units
            if not fs > 0:
                raise RecordingError(f"{bag_dir.name}: {topic}: sample rate {fs!r} Hz in the first frame")
        else:
            if v.sample_rate != fs:
                raise RecordingError(f"{bag_dir.name}: {topic} frame {len(blocks)}: sample rate "
                                     f"{v.sample_rate:g} Hz, the recording started at {fs:g} Hz")
            if v.channels != channels:
                raise RecordingError(f"{bag_dir.name}: {topic} frame {len(blocks)}: channels "
                                     f"{list(v.channels)} changed from {list(channels)}")
            dt = (v.t0_ns - expect) * 1e-9
            if abs(dt) * fs > 0.5:
                n_prev = blocks[-1].shape[1]
                span = (v.t0_ns - (expect - round(n_prev * 1e9 / fs))) * 1e-9
                raise RecordingError(
                    f"{bag_dir.name}: {topic} frame {len(blocks)}: the sample rate contradicts the stamps: "
                    f"the previous frame's {n_prev} samples at {fs:g} Hz last {n_prev / fs * 1e3:.6g} ms, "
                    f"its stamps are {span * 1e3:.6g} ms apart ({n_prev / span:.6g} Hz; a gap or a wrong "
                    f"rate): not analysed")
        blocks.append(np.asarray(v.samples, dtype=float))
        expect = v.t0_ns + int(round(v.samples.shape[1] * 1e9 / fs))
    if not blocks:
        raise RecordingError(f"{bag_dir.name}: {topic} has no frames")
    if load is None and meta.get("load"):
        load = float(meta["load"])
    return RigRecording(bag_dir.name, float(fs), int(t0), tuple(channels), tuple(units),
                        np.concatenate(blocks, axis=1), load, meta.get("load_unit", ""), meta)
