"""A small CDR (XCDR1, little endian) codec for the twin's per-step messages.

Why: building rosidl Python message objects costs 5-20 us each (their
``__init__`` checks every field) and rclpy deserialises every delivery into
one; at four deliveries per exchange step that alone caps the lock-step near
2,000 steps/s.  The twin's nodes therefore publish serialized bytes and
subscribe with ``raw=True`` (rclpy supports both), and encode and decode the
bytes here, straight from and to numpy.  The bytes are exactly what rosidl's
typesupport would produce for the same values (the tests check against
``rclpy.serialization``), so every other ROS tool and every bag reader sees
ordinary messages.

Layout rules (OMG DDS-XTypes XCDR1 as used by ROS 2's Fast DDS typesupport):
a 4-byte encapsulation header ``00 01 00 00`` (CDR little endian), then the
fields in order, each primitive aligned to its own size relative to the end
of the encapsulation header; ``string`` is a uint32 length counting the
terminating NUL, the bytes and the NUL; a sequence is a uint32 count then its
elements (aligned to the element size).
"""
from __future__ import annotations

import struct
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"

# Field kinds and their (struct code, size); dynamic kinds handled below.
_SCALARS = {"f64": ("d", 8), "i64": ("q", 8), "i32": ("i", 4), "u32": ("I", 4), "u8": ("B", 1),
            "bool": ("?", 1)}


class Codec:
    """Encoder/decoder for one message layout.

    ``fields`` is a list of (name, kind) with kind one of ``time`` (a
    builtin_interfaces/Time as int32 sec + uint32 nanosec, given and returned
    as integer nanoseconds), ``header`` (std_msgs/Header with an empty
    frame_id; its stamp in integer nanoseconds), ``f64``, ``i64``, ``i32``,
    ``u32``, ``u8``, ``bool``, ``string``, ``f64[]`` (a 1-D float64 array),
    ``string[]``.

    The encoder and decoder are generated as straight-line Python for the
    layout (no per-field dispatch at run time): padding is a constant where
    the offset is known when generating, computed otherwise.  Runs of float64
    scalars share one alignment and one ``struct`` call.  A float64 array that
    is already a contiguous little-endian float64 ndarray goes into the joined
    bytes as it is (``bytes.join`` reads its buffer: no ``tobytes`` copy).

    :meth:`value_encoder` generates the same encoder reading each field from an
    expression (an attribute of a port value, say) instead of a dict: the same
    bytes without building the dict (issue 18 item 3: the ports are encoded
    four times a step on the stepping thread).
    """

    def __init__(self, fields: Sequence[Tuple[str, str]]):
        self.fields = tuple(fields)
        for name, kind in self.fields:
            if kind not in _SCALARS and kind not in ("time", "header", "string", "f64[]", "string[]"):
                raise ValueError(f"unknown CDR field kind {kind!r} for {name!r}")
        ops: List[Tuple[str, Any]] = []
        for name, kind in self.fields:
            if kind == "f64" and ops and ops[-1][0] == "f64block":
                ops[-1][1].append(name)
            elif kind == "f64":
                ops.append(("f64block", [name]))
            else:
                ops.append((kind, name))
        self._ops = ops
        self.encode = self._generate_encoder()
        self.decode = self._generate_decoder()

    def value_encoder(self, exprs: Dict[str, str], prelude: Sequence[str] = ()):
        """An encoder ``encode(v, stamp)`` whose field ``name`` is the Python expression
        ``exprs[name]`` of ``v`` and ``stamp`` (e.g. ``"float(v.iq_ref)"``), evaluated
        once, in field order, after the ``prelude`` statements (which may bind names
        starting with ``_``); the bytes are ``self.encode`` of the dict of those values.

        Raises ValueError naming a field without an expression or an expression for
        no field."""
        names = [n for n, _ in self.fields]
        missing = [n for n in names if n not in exprs]
        extra = [n for n in exprs if n not in names]
        if missing or extra:
            raise ValueError(f"value_encoder: fields without an expression {missing}, "
                             f"expressions for no field {extra}; the fields: {names}")
        return self._generate_encoder({n: f"({e})" for n, e in exprs.items()}, tuple(prelude))

    # -- code generation ---------------------------------------------------------
    def _namespace(self) -> Dict[str, Any]:
        ns: Dict[str, Any] = {"np": np, "U32": struct.Struct("<I"), "TI": struct.Struct("<iI"),
                              "Z": [b"\x00" * i for i in range(8)], "ENC": ENCAPSULATION,
                              "F8": np.dtype("<f8"), "ndarray": np.ndarray, "ValueError": ValueError,
                              "bytes": bytes, "S8": (8,)}
        for i, (kind, name) in enumerate(self._ops):
            if kind == "f64block":
                ns[f"B{i}"] = struct.Struct("<%dd" % len(name))
            elif kind in _SCALARS:
                ns[f"S{i}"] = struct.Struct("<" + _SCALARS[kind][0])
            elif kind == "string[]":
                ns[f"SC{i}"] = {}     # (items tuple, off mod 4) -> (bytes, length)
                ns[f"SL{i}"] = [None, -1, None]     # the last tuple, its off mod 4, its (bytes, length)
        return ns

    def _generate_encoder(self, exprs: Optional[Dict[str, str]] = None, prelude: Sequence[str] = ()):
        if exprs is None:
            L = ["def encode(v):", "    parts = [ENC]"]

            def val(name: str) -> str:
                return f"v[{name!r}]"
        else:
            L = ["def encode(v, stamp):", *[f"    {line}" for line in prelude], "    parts = [ENC]"]

            def val(name: str) -> str:
                return exprs[name]
        first = len(L) - 1                 # "parts = [ENC]": the body starts here
        off: Any = 0                       # int when known at generation time, else None

        def pad(align: int) -> None:
            nonlocal off
            if off is None:
                L.append(f"    p = -off & {align - 1}")
                L.append("    parts.append(Z[p]); off += p")
            elif off % align:
                L.append(f"    parts.append(Z[{(-off) % align}])")
                off += (-off) % align

        def advance(n: Any) -> None:
            nonlocal off
            if off is None:
                L.append(f"    off += {n}")
            elif isinstance(n, int):
                off += n
            else:
                L.append(f"    off = {off} + {n}")
                off = None

        ops = self._ops
        skip = 0
        for i, (kind, name) in enumerate(ops):
            if skip:
                skip -= 1
                continue
            run = [name]
            while kind == "f64[]" and i + len(run) < len(ops) and ops[i + len(run)][0] == "f64[]":
                run.append(ops[i + len(run)][1])
            if len(run) > 1:
                skip = len(run) - 1
                if off is not None:
                    L.append(f"    off = {off}")
                    off = None
                self._f64_run(L, [val(n) for n in run])
            elif kind == "f64block":
                pad(8)
                args = ", ".join(val(n) for n in name)
                L.append(f"    parts.append(B{i}.pack({args}))")
                advance(8 * len(name))
            elif kind in _SCALARS:
                size = _SCALARS[kind][1]
                pad(size)
                L.append(f"    parts.append(S{i}.pack({val(name)}))")
                advance(size)
            elif kind in ("time", "header"):
                pad(4)
                L.append(f"    sec, nsec = divmod(int({val(name)}), 1000000000)")
                tail = " + b'\\x01\\x00\\x00\\x00\\x00'" if kind == "header" else ""
                L.append(f"    parts.append(TI.pack(sec, nsec){tail})")
                advance(13 if kind == "header" else 8)
            elif kind == "string":
                pad(4)
                L.append(f"    b = {val(name)}.encode() + b'\\x00'")
                L.append("    parts.append(U32.pack(len(b))); parts.append(b)")
                advance("4 + len(b)")
            elif kind == "f64[]":
                pad(4)
                L.append(f"    a = {val(name)}")
                # a 1-D float64 ndarray of stride 8 is contiguous (the common case, checked
                # cheaply); anything else is made a contiguous float64 array, as before
                L.append("    if type(a) is not ndarray or a.dtype is not F8 or a.strides != S8:")
                L.append("        a = np.ascontiguousarray(a, dtype=F8)")
                L.append("    n = a.size")
                L.append("    parts.append(U32.pack(n))")
                advance(4)
                if off is None:
                    L.append("    if n:")
                    L.append("        p = -off & 7")
                    L.append("        parts.append(Z[p]); parts.append(a); off += p + 8 * n")
                else:
                    p8 = (-off) % 8
                    L.append("    if n:")
                    L.append(f"        parts.append(Z[{p8}]); parts.append(a)")
                    L.append(f"        off = {off + p8} + 8 * n")
                    L.append("    else:")
                    L.append(f"        off = {off}")
                    off = None
            else:  # string[]
                pad(4)
                L.append(f"    items = {val(name)}")
                L.append("    parts.append(U32.pack(len(items)))")
                advance(4)
                if off is not None:
                    L.append(f"    off = {off}")
                    off = None
                # the strings' bytes depend only on the items and on off mod 4 (each string
                # aligns to 4): a tuple of items (constant name lists) is encoded once
                # and the same tuple object as last time (a model's constant names) is
                # recognised without hashing its strings
                L.append(f"    last = SL{i}")
                L.append("    if items is last[0] and off & 3 == last[1]:")
                L.append("        hit = last[2]")
                L.append("    else:")
                L.append("        key = (items, off & 3) if type(items) is tuple else None")
                L.append("        try:")
                L.append(f"            hit = SC{i}.get(key)")
                L.append("        except TypeError:")
                L.append("            key = hit = None")
                L.append("        if hit is None:")
                L.append("            sp = []; o = off")
                L.append("            for s in items:")
                L.append("                p = -o & 3")
                L.append("                b = s.encode() + b'\\x00'")
                L.append("                sp.append(Z[p]); sp.append(U32.pack(len(b))); sp.append(b)")
                L.append("                o += p + 4 + len(b)")
                L.append("            hit = (b''.join(sp), o - off)")
                L.append(f"            if key is not None and len(SC{i}) < 64:")
                L.append(f"                SC{i}[key] = hit")
                L.append("        if key is not None:")
                L.append(f"            SL{i}[:] = (items, off & 3, hit)")
                L.append("    parts.append(hit[0]); off += hit[1]")
        L.append("    return b''.join(parts)")
        if "off" in "\n".join(L[first + 1:]):
            L.insert(first + 1, "    off = 0")
        ns = self._namespace()
        exec(compile("\n".join(L), f"<cdr encoder {self.fields[0][0]}..>", "exec"), ns)
        return ns["encode"]

    @staticmethod
    def _f64_run(L: List[str], values: Sequence[str]) -> None:
        """Consecutive ``f64[]`` fields (``off`` known at run time).  When every one is a
        1-D float64 ndarray of stride 8 and all have the same length n > 0 (a drive
        frame's nine arrays), the layout is fixed: the first is padded to 4, its count,
        padded to 8, its data; each next one its count, 4 zero bytes (the pad to 8), its
        data.  Those go in as one list; anything else takes the per-field code."""
        k = len(values)
        L.append(f"    _A = ({', '.join(values)},)")
        L.append("    _a = _A[0]")
        L.append("    _n = _a.size if type(_a) is ndarray else 0")
        conds = " and ".join(f"type(_A[{j}]) is ndarray and _A[{j}].dtype is F8 and _A[{j}].strides == S8 "
                             f"and _A[{j}].size == _n" for j in range(k))
        L.append(f"    if _n and {conds}:")
        L.append("        p = -off & 3")
        L.append("        off += p + 4")
        L.append("        q = -off & 7")
        L.append("        parts.append(Z[p]); parts.append(U32.pack(_n)); parts.append(Z[q]); parts.append(_a)")
        L.append(f"        _L = [U32.pack(_n) + Z[4]] * {2 * (k - 1)}")
        L.append("        _L[1::2] = _A[1:]")
        L.append("        parts += _L")
        L.append(f"        off += q + 8 * _n + {k - 1} * (8 + 8 * _n)")
        L.append("    else:")
        for j in range(k):
            L.append("        p = -off & 3")
            L.append("        parts.append(Z[p]); off += p")
            L.append(f"        a = _A[{j}]")
            L.append("        if type(a) is not ndarray or a.dtype is not F8 or a.strides != S8:")
            L.append("            a = np.ascontiguousarray(a, dtype=F8)")
            L.append("        n = a.size")
            L.append("        parts.append(U32.pack(n))")
            L.append("        off += 4")
            L.append("        if n:")
            L.append("            p = -off & 7")
            L.append("            parts.append(Z[p]); parts.append(a); off += p + 8 * n")

    def _generate_decoder(self):
        L = ["def decode(data):",
             "    if len(data) < 4 or data[1] != 1:",
             "        raise ValueError(f'not a little-endian CDR message (encapsulation {bytes(data[:4])!r})')",
             "    buf = memoryview(data)[4:]",
             "    off = 0", "    out = {}"]
        for i, (kind, name) in enumerate(self._ops):
            if kind == "f64block":
                L.append("    off += -off & 7")
                L.append(f"    out.update(zip({tuple(name)!r}, B{i}.unpack_from(buf, off)))")
                L.append(f"    off += {8 * len(name)}")
            elif kind in _SCALARS:
                size = _SCALARS[kind][1]
                L.append(f"    off += -off & {size - 1}")
                L.append(f"    out[{name!r}] = S{i}.unpack_from(buf, off)[0]")
                L.append(f"    off += {size}")
            elif kind in ("time", "header"):
                L.append("    off += -off & 3")
                L.append("    sec, nsec = TI.unpack_from(buf, off)")
                L.append(f"    out[{name!r}] = sec * 1000000000 + nsec")
                L.append("    off += 8")
                if kind == "header":
                    L.append("    off += 4 + U32.unpack_from(buf, off)[0]")
            elif kind == "string":
                L.append("    off += -off & 3")
                L.append("    n = U32.unpack_from(buf, off)[0]")
                L.append(f"    out[{name!r}] = bytes(buf[off + 4:off + 3 + n]).decode()")
                L.append("    off += 4 + n")
            elif kind == "f64[]":
                L.append("    off += -off & 3")
                L.append("    n = U32.unpack_from(buf, off)[0]")
                L.append("    off += 4")
                L.append("    if n:")
                L.append("        off += -off & 7")
                L.append(f"        out[{name!r}] = np.frombuffer(buf, dtype=F8, count=n, offset=off)")
                L.append("        off += 8 * n")
                L.append("    else:")
                L.append(f"        out[{name!r}] = np.zeros(0)")
            else:  # string[]
                L.append("    off += -off & 3")
                L.append("    count = U32.unpack_from(buf, off)[0]")
                L.append("    off += 4")
                L.append("    items = []")
                L.append("    for _ in range(count):")
                L.append("        off += -off & 3")
                L.append("        n = U32.unpack_from(buf, off)[0]")
                L.append("        items.append(bytes(buf[off + 4:off + 3 + n]).decode())")
                L.append("        off += 4 + n")
                L.append(f"    out[{name!r}] = items")
        L.append("    return out")
        ns = self._namespace()
        exec(compile("\n".join(L), f"<cdr decoder {self.fields[0][0]}..>", "exec"), ns)
        return ns["decode"]
