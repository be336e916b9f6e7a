"""Vectorised CDR encoding of the few message layouts the estimator writes.

Every output message of a topic has the same layout (fixed joint names, fixed array
lengths, empty frame_id), so one message is laid out once by a small CDR writer
(little-endian, XCDR1 plain encapsulation ``00 01 00 00``, alignment relative to the
payload) which records where the stamp and the float64 values sit; a whole block is then
a tiled copy of that template with the fields written as numpy columns. The bytes equal
``rclpy.serialization.serialize_message`` of the same message except in the padding
bytes, which Fast CDR leaves uninitialised and this writes as zeros (deterministic
output); ``deserialize_message`` reads them back field for field (tested).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little-endian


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
        eff = w.doubles(len(names)) if with_effort else (w.u32(0) or None)
        return cls(ENCAPSULATION + bytes(w.buf), (pos + 4, vel + 4, eff + 4 if eff else None),
                   len(names))

    def encode(self, stamps_ns: np.ndarray, position: np.ndarray, velocity: np.ndarray,
               effort: np.ndarray | None = None) -> list[bytes]:
        """Messages for stamps (int64 ns) and (m, n) value arrays."""
        m = stamps_ns.shape[0]
        buf = np.tile(np.frombuffer(self.template, dtype=np.uint8), (m, 1))
        sec, nsec = np.divmod(stamps_ns.astype(np.int64), 1_000_000_000)
        buf[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(m, 4)
        buf[:, 8:12] = nsec.astype("<u4").view(np.uint8).reshape(m, 4)
        for off, values in zip(self.fields, (position, velocity, effort), strict=True):
            if off is not None and values is not None:
                raw = np.ascontiguousarray(values, dtype="<f8").reshape(m, self.n)
                buf[:, off: off + 8 * self.n] = raw.view(np.uint8).reshape(m, 8 * self.n)
        return [row.tobytes() for row in buf]


def encode_float64(values: np.ndarray) -> list[bytes]:
    """std_msgs/Float64 messages."""
    raw = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(-1, 8)
    buf = np.concatenate([np.tile(np.frombuffer(ENCAPSULATION, np.uint8), (raw.shape[0], 1)),
                          raw], axis=1)
    return [row.tobytes() for row in buf]
