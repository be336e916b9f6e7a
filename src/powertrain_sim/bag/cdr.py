"""Vectorised CDR encoding of the few message layouts the estimator writes.

Every output message of a topic has the same layout (fixed joint names, fixed array
lengths, empty frame_id), so one message is laid out once by a small CDR writer
(little-endian, XCDR1 plain encapsulation ``00 01 00 00``, alignment relative to the
payload) which records where the stamp and the float64 values sit; a whole block is then
a tiled copy of that template with the fields written as numpy columns. The bytes equal
``rclpy.serialization.serialize_message`` of the same message except in the padding
bytes, which Fast CDR leaves uninitialised and this writes as zeros (deterministic
output); ``deserialize_message`` reads them back field for field (tested).

The compiled row filler lives in ``cdr_kernels`` and is imported on first encode, so that
reading a bag (and the CLI's start) does not import numba.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache, cached_property
from operator import itemgetter
from typing import Any

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little-endian
_ENCAPSULATION_ARRAY = np.frombuffer(ENCAPSULATION, dtype=np.uint8)


class _Cdr:
    def __init__(self) -> None:
        self.buf = bytearray()

    def align(self, n: int) -> None:
        self.buf += b"\x00" * (-len(self.buf) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def doubles(self, n: int) -> int:
        """Sequence header and n zero doubles; returns the offset of the first."""
        self.u32(n)
        self.align(8)
        off = len(self.buf)
        self.buf += b"\x00" * (8 * n)
        return off


@dataclass(frozen=True)
class JointStateLayout:
    """Template of a JointState with fixed names and arrays of len(names) (or empty)."""

    template: bytes
    fields: tuple[int | None, int | None, int | None]  # byte offsets: position, velocity, effort
    n: int

    @classmethod
    def build(cls, names: Sequence[str], with_effort: bool = True) -> JointStateLayout:
        w = _Cdr()
        w.buf += b"\x00" * 8  # stamp sec (int32), nanosec (uint32)
        w.string("")  # frame_id
        w.u32(len(names))
        for name in names:
            w.string(name)
        pos = w.doubles(len(names))
        vel = w.doubles(len(names))
        eff: int | None = None
        if with_effort:
            eff = w.doubles(len(names))
        else:
            w.u32(0)  # an empty effort sequence
        return cls(ENCAPSULATION + bytes(w.buf), (pos + 4, vel + 4, eff + 4 if eff else None),
                   len(names))

    def encode(self, stamps_ns: np.ndarray, position: np.ndarray, velocity: np.ndarray,
               effort: np.ndarray | None = None) -> list[bytes]:
        """Messages for stamps (int64 ns) and (m, n) value arrays."""
        return [row.tobytes() for row in self.encode_rows(stamps_ns, position, velocity, effort)]

    def encode_rows(self, stamps_ns: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                    effort: np.ndarray | None = None) -> np.ndarray:
        """The same messages as rows of one (m, size) uint8 array."""
        m = stamps_ns.shape[0]
        blocks = []
        for off, values in zip(self.fields, (position, velocity, effort), strict=True):
            if off is not None:  # an array of the layout left out: zeros
                blocks.append(np.zeros((m, self.n)) if values is None
                              else np.asarray(values, dtype=np.float64).reshape(m, self.n))
        values = np.concatenate(blocks, axis=1) if blocks else np.empty((m, 0))
        return self.rows_from_values(stamps_ns, values)

    def rows_from_values(self, stamps_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Rows from the (m, k n) values of this layout's arrays side by side, in field order."""
        out = np.empty((stamps_ns.shape[0], len(self.template)), dtype=np.uint8)
        _kernels().fill_rows(self._template_array, np.ascontiguousarray(stamps_ns, dtype=np.int64),
                   self._offsets, np.ascontiguousarray(values, dtype=np.float64), self.n, out)
        return out

    @cached_property
    def _offsets(self) -> np.ndarray:
        return np.array([f for f in self.fields if f is not None], dtype=np.int64)

    @cached_property
    def _template_array(self) -> np.ndarray:
        return np.frombuffer(self.template, dtype=np.uint8)


@cache
def _kernels() -> Any:
    """``cdr_kernels``, imported on the first encode (a function-level import statement
    costs its look-up at every call: the node encodes a row per sample)."""
    from . import cdr_kernels

    return cdr_kernels


def encode_float64(values: np.ndarray) -> list[bytes]:
    """std_msgs/Float64 messages."""
    return [row.tobytes() for row in encode_float64_rows(values)]


def encode_float64_rows(values: np.ndarray) -> np.ndarray:
    """std_msgs/Float64 messages as rows of one (m, 12) uint8 array."""
    raw = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(-1, 8)
    out = np.empty((raw.shape[0], 12), dtype=np.uint8)
    out[:, :4] = _ENCAPSULATION_ARRAY
    out[:, 4:] = raw
    return out


# --- decoding ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _JsLayout:
    names: tuple[str, ...]
    vel: tuple[int, int]  # byte offset of velocity[0], count
    arrays: tuple[tuple[int, int], ...]  # (byte offset, count) of position, velocity, effort
    variable: tuple[tuple[int, int], ...]  # byte ranges that may differ: stamp, padding, arrays
    static: tuple[tuple[int, bytes], ...]  # (offset, bytes): the rest, as in the first message

    def fits(self, raw: bytes) -> bool:
        """Whether ``raw`` has this layout: its length, and the bytes outside ``variable``."""
        return len(raw) == self._length and self._slices(raw) == self._static_bytes

    @cached_property
    def _length(self) -> int:
        return self.static[-1][0] + len(self.static[-1][1])

    @cached_property
    def _slices(self) -> Callable[[bytes], tuple[bytes, ...]]:
        # the static pieces of a message, cut in one C call (a Python loop over them cost
        # more than the rest of a message's decoding); a dummy piece keeps it a tuple
        return itemgetter(slice(0, 0), *(slice(a, a + len(b)) for a, b in self.static))

    @cached_property
    def _static_bytes(self) -> tuple[bytes, ...]:
        return (b"", *(b for _, b in self.static))

    @cached_property
    def joints(self) -> dict[str, int]:
        """Each joint's index in the names (the first, if a name repeats)."""
        return {name: self.names.index(name) for name in self.names}


def _parse_joint_state(raw: bytes) -> _JsLayout | None:
    """Layout of one little-endian CDR JointState, or None if it is not one."""
    if len(raw) < 16 or raw[:2] != b"\x00\x01":
        return None
    base, p = 4, 12  # payload starts after the encapsulation; p after stamp sec, nanosec
    pads: list[tuple[int, int]] = []  # alignment padding: serialisers may leave it uninitialised

    def align(at: int, n: int) -> int:
        pad = -(at - base) % n
        if pad:
            pads.append((at, at + pad))
        return at + pad

    def u32(at: int) -> tuple[int, int]:
        at = align(at, 4)
        return struct.unpack_from("<I", raw, at)[0], at + 4

    try:
        n, p = u32(p)
        p += n  # frame_id
        count, p = u32(p)
        names = []
        for _ in range(count):
            n, p = u32(p)
            names.append(raw[p: p + n - 1].decode())
            p += n
        spans = []
        for _ in range(3):  # position, velocity, effort
            n, p = u32(p)
            if n:
                p = align(p, 8)
            spans.append((p, n))
            p += 8 * n
    except (struct.error, UnicodeDecodeError):
        return None
    if p != len(raw):
        return None
    variable = tuple(sorted([(4, 12), *pads, *((a, a + 8 * n) for a, n in spans if n)]))
    edges = [0, *(e for r in variable for e in r), len(raw)]
    static = tuple((a, raw[a:b]) for a, b in zip(edges[::2], edges[1::2], strict=True))
    return _JsLayout(tuple(names), spans[1], tuple(spans), variable, static)


def _layout_groups(raws: Sequence[bytes]) -> Iterator[tuple[_JsLayout, np.ndarray, np.ndarray]]:
    """Groups of messages that share one layout: (layout, their indices, their bytes as a
    (k, length) uint8 array). A group is the messages of one length whose bytes outside
    the stamp, the padding and the float64 arrays equal its first message's (same frame_id
    and names); the others, and anything that is not a little-endian JointState, are in no
    group."""
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
    for length in np.flatnonzero(np.bincount(lengths)).tolist():  # np.unique imports numpy.ma
        idx = np.flatnonzero(lengths == length)
        lay = _parse_joint_state(raws[int(idx[0])])
        if lay is None:
            continue
        joined = b"".join(raws if idx.size == len(raws) else [raws[i] for i in idx.tolist()])
        buf = np.frombuffer(joined, dtype=np.uint8).reshape(idx.size, length)
        static = np.ones(length, dtype=bool)
        for a, b in lay.variable:
            static[a:b] = False
        same = np.all(buf[:, static] == buf[0, static], axis=1)
        yield lay, idx[same], buf[same]


def decode_joint_velocity(raws: Sequence[bytes], joint: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps (int64 ns; 0 where status != 0), velocity of ``joint`` (rad/s) and a status
    per message, vectorised.

    Messages are grouped by length; a group whose bytes outside the stamp and the float64
    arrays equal its first message's (same frame_id and names) is decoded in one pass.
    Status: 0 decoded, 1 joint absent, 2 velocity array too short, 3 needs the general
    decoder (another layout or not a little-endian JointState).
    """
    n = len(raws)
    if n == 0:
        return np.empty(0, np.int64), np.empty(0), np.empty(0, np.int8)
    if n == 1:  # the live node's usual call
        t1, w1, s1 = decode_one_velocity(raws[0], joint)
        return np.array([t1], dtype=np.int64), np.array([w1]), np.array([s1], dtype=np.int8)
    if n <= SMALL_BATCH:  # a few: plain Python beats numpy's overhead
        ts, ws, statuses = zip(*(decode_one_velocity(raw, joint) for raw in raws), strict=True)
        return np.array(ts, dtype=np.int64), np.array(ws), np.array(statuses, dtype=np.int8)
    t, w = np.zeros(n, dtype=np.int64), np.full(n, np.nan)
    status = np.full(n, 3, dtype=np.int8)
    for lay, rows, sub in _layout_groups(raws):
        if joint not in lay.names:
            status[rows] = 1
            continue
        j = lay.names.index(joint)
        if j >= lay.vel[1]:
            status[rows] = 2
            continue
        sec = sub[:, 4:8].copy().view("<i4")[:, 0]
        nsec = sub[:, 8:12].copy().view("<u4")[:, 0]
        off = lay.vel[0] + 8 * j
        t[rows] = sec.astype(np.int64) * 1_000_000_000 + nsec
        w[rows] = sub[:, off: off + 8].copy().view("<f8")[:, 0]
        status[rows] = 0
    return t, w, status


SMALL_BATCH = 8  # up to this many messages, one by one: ~7 us each against ~95 us a group
#: the layouts of the last messages decoded alone, the latest first: a stream keeps its
#: layout, and the observer's node interleaves two (flywheel and hub), which a single
#: remembered layout would parse again at every message (a parse ~19 us, a message of a
#: known layout decoded in ~8 us, measured beside a test run)
_LAYOUTS: list[_JsLayout] = []
_KEEP_LAYOUTS = 4


def _layout_of(raw: bytes) -> _JsLayout | None:
    for i, lay in enumerate(_LAYOUTS):
        if lay.fits(raw):
            if i:
                _LAYOUTS.insert(0, _LAYOUTS.pop(i))
            return lay
    new = _parse_joint_state(raw)
    if new is not None:
        _LAYOUTS.insert(0, new)
        del _LAYOUTS[_KEEP_LAYOUTS:]
    return new


def decode_one_velocity(raw: bytes, joint: str) -> tuple[int, float, int]:
    """``decode_joint_velocity`` of one message as Python numbers (stamp ns, rad/s,
    status), with the same arithmetic and status codes."""
    t, w = 0, math.nan
    lay = _layout_of(raw)
    if lay is None:
        status = 3
    elif (j := lay.joints.get(joint)) is None:
        status = 1
    elif j >= lay.vel[1]:
        status = 2
    else:
        status = 0
        sec, nsec = struct.unpack_from("<iI", raw, 4)
        t = sec * 1_000_000_000 + nsec
        w = struct.unpack_from("<d", raw, lay.vel[0] + 8 * j)[0]
    return t, w, status


@dataclass(frozen=True)
class JointStateArrays:
    """Decoded JointStates of one fixed layout: stamps (int64 ns), (m, n) position, velocity,
    effort (NaN where a message's array is empty), and ``ok`` per input message (False: the
    message has another layout and needs the general decoder)."""

    names: tuple[str, ...]
    stamps_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    ok: np.ndarray


def decode_joint_states(raws: Sequence[bytes], names: Sequence[str]) -> JointStateArrays:
    """All arrays of JointStates named ``names`` (in that order), vectorised.

    A group of equal-length messages whose bytes outside the stamp and the arrays equal its
    first message's, and whose names are ``names``, is decoded in one pass; every other
    message is left with ``ok`` False for the caller's general decoder.
    """
    m, n = len(raws), len(names)
    ns = np.zeros(m, dtype=np.int64)
    arrays = [np.full((m, n), np.nan) for _ in range(3)]
    ok = np.zeros(m, dtype=bool)
    for lay, rows, sub in _layout_groups(raws):
        if lay.names != tuple(names) or any(c not in (0, n) for _, c in lay.arrays):
            continue
        sec = sub[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        ns[rows] = sec * 1_000_000_000 + sub[:, 8:12].copy().view("<u4")[:, 0]
        for out, (off, count) in zip(arrays, lay.arrays, strict=True):
            if count:
                out[rows] = sub[:, off: off + 8 * n].copy().view("<f8")
        ok[rows] = True
    position, velocity, effort = arrays
    return JointStateArrays(tuple(names), ns, position, velocity, effort, ok)


def __getattr__(name: str) -> Any:
    # the compiled helpers, importable from here as before they moved (outputs.py inlines
    # write_stamp in its own kernel)
    if name == "write_stamp":
        from .cdr_kernels import write_stamp

        return write_stamp
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
