"""The compiled part of ``cdr``: template rows with stamps and float64 fields written in.

Its own module so that importing ``cdr`` (decoding, layouts) does not import numba.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit


@njit(cache=True)
def write_stamp(row: np.ndarray, at: int, stamp_ns: int) -> None:
    """A builtin_interfaces/Time at byte ``at`` of ``row``: int32 sec, uint32 nanosec (LE)."""
    sec = stamp_ns // 1_000_000_000
    nsec = stamp_ns - sec * 1_000_000_000
    for k in range(4):
        row[at + k] = (sec >> (8 * k)) & 0xFF
        row[at + 4 + k] = (nsec >> (8 * k)) & 0xFF


@njit(cache=True)
def fill_rows(template: np.ndarray, stamps_ns: np.ndarray, offsets: np.ndarray,
              values: np.ndarray, n: int, out: np.ndarray) -> None:
    """Rows = template with the stamp (int32 sec, uint32 nanosec, little-endian) and blocks
    of n float64 from ``values`` written at ``offsets``."""
    for i in range(out.shape[0]):
        out[i, :] = template
        write_stamp(out[i], 4, stamps_ns[i])
        raw = values[i].view(np.uint8)
        for f in range(offsets.shape[0]):
            a = offsets[f]
            out[i, a: a + 8 * n] = raw[8 * n * f: 8 * n * (f + 1)]
