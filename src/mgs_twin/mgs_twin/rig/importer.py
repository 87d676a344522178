"""``mgs bag import FILE... --rig CONFIG -o BAG``: DAQ files -> a bag of the rig's topics.

Readers (by suffix): ``.csv`` / ``.csv.gz`` / ``.txt`` (a header row names
the columns; comma, semicolon, tab or blanks), ``.wav`` (scipy.io.wavfile:
columns are channel indices, the file's own rate), ``.mat`` (scipy.io.loadmat:
columns are variable names, each a vector; a scalar ``fs``/``Fs``/
``sample_rate`` variable is the file's rate).  Each configured vibration
channel (``vibration_channels``: name, column, unit, sensitivity) is read;
a channel the config names but the file lacks is an error naming both.

The sample rate: ``--sample-rate`` if given, else the file's own (WAV, MAT),
else the config's ``recording.sample_rate``; a file's own rate that
contradicts ``--sample-rate`` is an error.  Several files are written one
after the other on one time base (file k starts one sample after file k−1
ends); each file's first sample time is in the metadata.

What the bag holds (an ordinary rosbag2 MCAP bag, :mod:`mgs_twin.bag`):

* ``/rig/vibration`` (mgs_interfaces/msg/VibrationFrame): frames of
  ``recording.frame_samples`` samples, every configured channel, the units
  of the config ("unknown" where the recording does not say); first-sample
  stamp k·n/fs, header stamp = log time = the frame's end.  Nothing is
  re-stamped later: the frames keep the DAQ's time base.
* ``/rig/load`` (std_msgs/msg/Float64): the nominal load given with
  ``--load`` (in ``recording.load_unit``), once at t = 0.
* MCAP metadata ``mgs_rig``: the rig config's text, the source files, the
  sample rate and where it came from, the load and its unit.
"""
from __future__ import annotations

import gzip
import zlib
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from mgs_twin.rig.config import RigConfig, RigConfigError

__all__ = ["ImportError_", "ImportReport", "read_daq_file", "import_files", "VIBRATION_TOPIC", "LOAD_TOPIC",
           "METADATA_NAME"]

VIBRATION_TOPIC = "/rig/vibration"
LOAD_TOPIC = "/rig/load"
METADATA_NAME = "mgs_rig"
VIBRATION_TYPE = "mgs_interfaces/msg/VibrationFrame"
LOAD_TYPE = "std_msgs/msg/Float64"


class ImportError_(ValueError):
    """A DAQ file that cannot be imported (the message names the file and what is wrong)."""


@dataclass(frozen=True)
class ImportReport:
    bag_dir: Path
    files: Tuple[str, ...]
    sample_rate: float
    sample_rate_source: str
    samples: int
    frames: int
    channels: Tuple[str, ...]


def _open_text(path: Path) -> str:
    raw = path.read_bytes()
    if path.suffix == ".gz" or raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except EOFError:
            raise ImportError_(f"{path.name}: the gzip file is cut short (its compressed data end before the "
                               f"end-of-stream marker; {len(raw)} bytes): an incomplete copy? nothing "
                               f"imported") from None
        except (gzip.BadGzipFile, zlib.error) as exc:
            raise ImportError_(f"{path.name}: not a readable gzip file: {exc}; nothing imported") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _read_csv(path: Path) -> Tuple[Dict[str, np.ndarray], Optional[float]]:
    text = _open_text(path)
    first, _, rest = text.partition("\n")
    delim = next((d for d in (",", ";", "\t") if d in first), None)
    head = [h.strip().strip('"') for h in (first.split(delim) if delim else first.split())]
    try:
        [float(h) for h in head]
        numeric_header = True
    except ValueError:
        numeric_header = False
    body = text if numeric_header else rest
    if not text.strip():
        raise ImportError_(f"{path.name}: the file is empty")
    if not body.strip():
        raise ImportError_(f"{path.name}: no data rows after the header row {first.strip()[:80]!r}")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=delim, ndmin=2)
    except ValueError as exc:
        raise ImportError_(f"{path.name}: not a numeric table after the header row: "
                           f"{_first_bad_line(body, delim, 1 if numeric_header else 2) or exc}") from None
    names = [str(i) for i in range(data.shape[1])] if numeric_header else head
    if len(names) != data.shape[1]:
        raise ImportError_(f"{path.name}: the header names {len(names)} columns, the rows have {data.shape[1]}")
    cols = {n: data[:, i] for i, n in enumerate(names)}
    cols.update({str(i): data[:, i] for i in range(data.shape[1])})
    return cols, None


def _first_bad_line(body: str, delim: Optional[str], first_line: int) -> Optional[str]:
    """Where ``body`` (the rows of a CSV, line ``first_line`` of its file on) stops being a
    numeric table: the line number in the file and what is wrong there (None if nowhere)."""
    width = None
    for n, line in enumerate(body.splitlines(), start=first_line):
        if not line.strip():
            continue
        cells = [c.strip() for c in (line.split(delim) if delim else line.split())]
        if width is None:
            width = len(cells)
        if len(cells) != width:
            return f"line {n} has {len(cells)} columns, the rows before it {width}"
        for i, c in enumerate(cells, start=1):
            try:
                float(c)
            except ValueError:
                return f"line {n}, column {i}: {c[:40]!r} is not a number"
    return None


def _read_wav(path: Path) -> Tuple[Dict[str, np.ndarray], Optional[float]]:
    import scipy.io.wavfile
    try:
        fs, data = scipy.io.wavfile.read(path)
    except ValueError as exc:
        raise ImportError_(f"{path.name}: not a readable WAV file: {exc}") from None
    data = np.asarray(data, dtype=float).reshape(len(data), -1)
    return {str(i): data[:, i] for i in range(data.shape[1])}, float(fs)


def _read_mat(path: Path) -> Tuple[Dict[str, np.ndarray], Optional[float]]:
    import scipy.io
    try:
        m = scipy.io.loadmat(path, squeeze_me=True)
    except (ValueError, NotImplementedError) as exc:
        raise ImportError_(f"{path.name}: not a readable MATLAB file (v4-v7.2; v7.3 is HDF5): {exc}") from None
    cols, fs = {}, None
    for k, v in m.items():
        if k.startswith("__"):
            continue
        a = np.asarray(v)
        if a.dtype.kind in "fiu" and a.ndim == 0 and k in ("fs", "Fs", "FS", "sample_rate", "sampling_rate"):
            fs = float(a)
        elif a.dtype.kind in "fiu" and a.ndim == 1:
            cols[k] = a.astype(float)
        elif a.dtype.kind in "fiu" and a.ndim == 2:
            a2 = a if a.shape[0] >= a.shape[1] else a.T
            for i in range(a2.shape[1]):
                cols[f"{k}[{i}]"] = a2[:, i].astype(float)
            if a2.shape[1] == 1:
                cols[k] = a2[:, 0].astype(float)
    return cols, fs


def read_daq_file(path: Path) -> Tuple[Dict[str, np.ndarray], Optional[float]]:
    """Columns (name or index as a string -> (N,) values) and the file's own sample
    rate [Hz] or None."""
    path = Path(path)
    if not path.is_file():
        raise ImportError_(f"{path}: no such file")
    name = path.name.lower()
    if name.endswith((".csv", ".csv.gz", ".txt", ".txt.gz")):
        return _read_csv(path)
    if name.endswith(".wav"):
        return _read_wav(path)
    if name.endswith(".mat"):
        return _read_mat(path)
    raise ImportError_(f"{path.name}: unknown format (import reads .csv, .csv.gz, .txt, .wav, .mat)")


def speed_channel(rig: RigConfig) -> Optional[str]:
    """The extra channel a tacho / encoder column is imported as, or None."""
    sp = rig.speed
    return sp.source if sp.source in ("tacho", "encoder") and sp.column is not None else None


def _channel_data(path: Path, cols: Dict[str, np.ndarray], rig: RigConfig) -> np.ndarray:
    out = []
    extra = speed_channel(rig)
    if extra is not None:
        from mgs_twin.rig.config import Channel
        chans = list(rig.vibration_channels) + [Channel(extra, rig.speed.column, "speed signal",
                                                        "V" if extra == "tacho" else "rad", 1.0)]
    else:
        chans = list(rig.vibration_channels)
    for c in chans:
        key = str(c.column)
        if key not in cols:
            named = sorted(k for k in cols if not k.isdigit())
            raise ImportError_(f"{path.name}: channel {c.name!r} reads column {c.column!r} ({rig.source}), "
                               f"which the file does not have; its columns: {named or sorted(cols)}")
        x = cols[key] * c.sensitivity
        if not np.all(np.isfinite(x)):
            raise ImportError_(f"{path.name}: column {c.column!r} (channel {c.name!r}) has "
                               f"{int(np.count_nonzero(~np.isfinite(x)))} non-finite values")
        out.append(x)
    n = {len(x) for x in out}
    if len(n) != 1:
        raise ImportError_(f"{path.name}: the channels have different lengths {sorted(n)}")
    return np.vstack(out)


def _rate_from_times(path: Path, cols: Dict[str, np.ndarray], column, fs_file: Optional[float]) -> float:
    """The sample rate of a time column [s]: the slope of a straight line through the
    stamps (least squares, so the column's print precision does not matter); every
    stamp must lie within half a sample of that uniform grid, and the rate must equal
    the file's own stated rate if it has one (else an error naming both)."""
    key = str(column)
    if key not in cols:
        raise ImportError_(f"{path.name}: recording.time_column {column!r} is not a column of the file")
    t = cols[key]
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise ImportError_(f"{path.name}: time column {column!r} is not strictly increasing")
    i = np.arange(t.size, dtype=float)
    slope, icpt = np.polyfit(i, t, 1)
    res = t - (icpt + slope * i)
    j = int(np.argmax(np.abs(res)))
    if abs(res[j]) > 0.5 * slope:
        raise ImportError_(f"{path.name}: time column {column!r} departs from a uniform {1 / slope:.6g} Hz grid by "
                           f"{res[j]:+.6g} s at row {j + 1} (more than half a sample): a gap or a rate change")
    fs = 1.0 / slope
    if fs_file is not None and abs(fs - fs_file) > 1e-3 * fs_file:
        raise ImportError_(f"{path.name}: the time column says {fs:.6g} Hz, the file says {fs_file:.6g} Hz")
    return fs


def import_files(files: Sequence[Path], rig: RigConfig, bag_dir: Path, *, sample_rate: Optional[float] = None,
                 load: Optional[float] = None, log=print) -> ImportReport:
    """Import DAQ ``files`` of ``rig`` into a new bag at ``bag_dir`` (module docstring).

    Raises ImportError_ / RigConfigError naming the file, the column or the
    value; nothing is written before every file has been read and checked.
    """
    from ..bag import BagWriter
    from mgs_twin.wire.conversions import encode_vibration
    from mgs_gearbox.ports import VibrationFrame
    from mgs_twin.wire.cdr import Codec

    if not files:
        raise ImportError_("no file to import")
    if not rig.vibration_channels or rig.recording is None:
        raise RigConfigError(f"{rig.source}: importing needs 'vibration_channels' and 'recording' "
                             f"(the rig's description; rig_config module docstring)")
    if sample_rate is not None and not (isinstance(sample_rate, (int, float)) and sample_rate > 0):
        raise ImportError_(f"--sample-rate must be a positive number [Hz], got {sample_rate!r}")
    bag_dir = Path(bag_dir)
    if bag_dir.exists() and (not bag_dir.is_dir() or any(bag_dir.iterdir())):
        raise ImportError_(f"{bag_dir}: exists and is not an empty folder: choose another -o")
    blocks, rates = [], []
    for f in files:
        cols, fs_file = read_daq_file(Path(f))
        tc = rig.recording.time_column
        if tc is not None:
            fs_file = _rate_from_times(Path(f), cols, tc, fs_file)
        if sample_rate is not None and fs_file is not None and abs(fs_file - sample_rate) > 1e-9 * sample_rate:
            raise ImportError_(f"{Path(f).name}: the file says {fs_file:g} Hz, --sample-rate says "
                               f"{sample_rate:g} Hz: the sample rate contradicts the file")
        rates.append(fs_file)
        blocks.append(_channel_data(Path(f), cols, rig))
    if sample_rate is not None:
        fs, fs_src = float(sample_rate), "--sample-rate"
    elif any(r is not None for r in rates):
        own = {r for r in rates if r is not None}
        if len(own) > 1 or None in rates:
            raise ImportError_(f"the files have different sample rates {sorted(own)} (or some have none): "
                               f"import them into separate bags")
        fs, fs_src = own.pop(), "the file"
        cfg = rig.recording.sample_rate
        if rig.recording.time_column is not None and cfg is not None and abs(fs - cfg) > 1e-3 * cfg:
            raise ImportError_(f"the time column ({rig.recording.time_column!r}) says {fs:.6g} Hz, {rig.source} "
                               f"says recording.sample_rate {cfg:g} Hz: the sample rate contradicts the stamps "
                               f"(fix the config, or give --sample-rate to state which is right)")
    elif rig.recording.sample_rate is not None:
        fs, fs_src = rig.recording.sample_rate, (f"{rig.source} (recording.sample_rate"
                                                 + (f": {rig.recording.sample_rate_source}" if
                                                    rig.recording.sample_rate_source else "") + ")")
    else:
        raise ImportError_(f"no sample rate: the files carry none, {rig.source} gives no recording.sample_rate "
                           f"and --sample-rate is not given")
    units = tuple(c.unit for c in rig.vibration_channels)
    names = tuple(c.name for c in rig.vibration_channels)
    extra = speed_channel(rig)
    if extra is not None:
        units += ("V" if extra == "tacho" else "raw",)
        names += (extra,)
    n_frame = rig.recording.frame_samples
    load_codec = Codec([("data", "f64")])
    w = BagWriter(bag_dir)
    w.add_topic(VIBRATION_TOPIC, VIBRATION_TYPE)
    if load is not None:
        w.add_topic(LOAD_TOPIC, LOAD_TYPE)
        w.write(LOAD_TOPIC, load_codec.encode({"data": float(load)}), 0)
    start, frames, starts = 0, 0, []
    for x in blocks:
        starts.append(start)
        for j in range(0, x.shape[1], n_frame):
            seg = x[:, j:j + n_frame]
            t0 = int(round((start + j) * 1e9 / fs))
            t_end = int(round((start + j + seg.shape[1]) * 1e9 / fs))
            w.write(VIBRATION_TOPIC, encode_vibration(VibrationFrame(t0, fs, names, units, seg), t_end), t_end)
            frames += 1
        start += x.shape[1]
    w.write_metadata(METADATA_NAME, {
        "rig_config": rig.text, "rig_name": rig.name, "rig_source": rig.source,
        "files": json.dumps([Path(f).name for f in files]), "file_first_sample": json.dumps(starts),
        "sample_rate": repr(fs), "sample_rate_source": fs_src,
        "load": "" if load is None else repr(float(load)), "load_unit": rig.recording.load_unit})
    w.close()
    log(f"imported {len(files)} file(s), {start} samples x {len(names)} channels at {fs:g} Hz "
        f"(from {fs_src}) into {bag_dir} ({frames} frames on {VIBRATION_TOPIC})")
    return ImportReport(bag_dir, tuple(Path(f).name for f in files), fs, fs_src, start, frames, names)
