"""Sliding-window metrics: Eqs. (8)-(9) and dtheta01_pp over the last ``window_s`` seconds.

After every output row i (time t_i) the window holds the rows j <= i with
t_j > t_i - window_s since the last reset, i.e. their metric records (``models.frame.
SUB_COLUMNS``), which cover (t_i - window_s, t_i] at the integrator's resolution. The
values equal ``transient_metrics`` over the same rows: max, min and t_max exactly (two
monotonic deques, the earliest of equal extremes kept at the front, as argmax), the
rattle to rounding (running sums, recomputed from the ring every ``capacity`` rows so the
subtractions cannot drift, and sooner when a sum collapses below 1e-3 of its peak, so that
its rounding stays relative to what it holds; a window without loss samples has rattle 0
exactly).

Per row O(1) amortised, compiled, strictly sequential: any split of the rows into blocks
gives the same bits. A row stamped before the previous one (a time reset of the input)
empties the window first. The ring grows (doubling) when a window holds more rows.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..models import frame as F
from .metrics import TransientMetrics, _t_abs_max, records_of

# state slots (float64 array)
(_HEAD, _COUNT, _DMAX_H, _DMAX_N, _DMIN_H, _DMIN_N, _SQ23, _SQ34, _N, _L23, _L34, _SINCE,
 _TLAST, _PK23, _PK34) = range(15)
_NSTATE = 15
#: a sum that fell below this fraction of its peak since the last recomputation is
#: recomputed (at most every _MIN_GAP rows): its rounding stays relative to what it holds
_COLLAPSE = 1e-3
_MIN_GAP = 32


@njit(cache=True, error_model="numpy")
def _recompute(ring: np.ndarray, state: np.ndarray) -> None:
    """The sums afresh from the rows in the window (bounds the rounding of subtraction)."""
    cap = ring.shape[0]
    head, count = int(state[_HEAD]), int(state[_COUNT])
    sq23 = sq34 = n = l23 = l34 = 0.0
    for k in range(count):
        r = (head + k) % cap
        sq23 += ring[r, F.SUB_SQ23]
        sq34 += ring[r, F.SUB_SQ34]
        n += ring[r, F.SUB_N]
        l23 += ring[r, F.SUB_LOSS23]
        l34 += ring[r, F.SUB_LOSS34]
    state[_SQ23], state[_SQ34], state[_N], state[_L23], state[_L34] = sq23, sq34, n, l23, l34
    state[_SINCE] = 0.0
    state[_PK23], state[_PK34] = sq23, sq34


@njit(cache=True, error_model="numpy")
def _slide(t: np.ndarray, sub: np.ndarray, width: float, b: float, ring: np.ndarray,
           times: np.ndarray, dmax: np.ndarray, dmin: np.ndarray, state: np.ndarray,
           out: np.ndarray, start: int) -> int:
    """Take rows start.. in order; out[i] = [pp, rattle_23, rattle_34, max, min, t_max,
    loss_23, loss_34, n]. Returns the first row not taken (the ring is full: grow it)."""
    cap = ring.shape[0]
    for i in range(start, t.shape[0]):
        ti = t[i]
        if ti < state[_TLAST]:  # time went back: a new stream, a new window
            state[_HEAD] = state[_COUNT] = 0.0
            state[_DMAX_H] = state[_DMAX_N] = state[_DMIN_H] = state[_DMIN_N] = 0.0
            state[_SQ23] = state[_SQ34] = state[_N] = state[_L23] = state[_L34] = 0.0
            state[_PK23] = state[_PK34] = 0.0
            state[_SINCE] = 0.0
        head, count = int(state[_HEAD]), int(state[_COUNT])
        # rows that leave: stamped at or before t_i - width
        while count > 0 and times[head] <= ti - width:
            state[_SQ23] -= ring[head, F.SUB_SQ23]
            state[_SQ34] -= ring[head, F.SUB_SQ34]
            state[_N] -= ring[head, F.SUB_N]
            state[_L23] -= ring[head, F.SUB_LOSS23]
            state[_L34] -= ring[head, F.SUB_LOSS34]
            # deques hold ring slots; the oldest row leaves their front if it is there
            if state[_DMAX_N] > 0 and int(dmax[int(state[_DMAX_H])]) == head:
                state[_DMAX_H] = (state[_DMAX_H] + 1) % cap
                state[_DMAX_N] -= 1
            if state[_DMIN_N] > 0 and int(dmin[int(state[_DMIN_H])]) == head:
                state[_DMIN_H] = (state[_DMIN_H] + 1) % cap
                state[_DMIN_N] -= 1
            head = (head + 1) % cap
            count -= 1
        if count == cap:
            state[_HEAD], state[_COUNT] = head, count
            return i
        slot = (head + count) % cap
        for c in range(F.NSUB):
            ring[slot, c] = sub[i, c]
        times[slot] = ti
        count += 1
        state[_HEAD], state[_COUNT], state[_TLAST] = head, count, ti
        # max deque: drop strictly smaller values from the back (equal ones stay: earliest first)
        h, m = int(state[_DMAX_H]), int(state[_DMAX_N])
        while m > 0 and ring[int(dmax[(h + m - 1) % cap]), F.SUB_MAX] < sub[i, F.SUB_MAX]:
            m -= 1
        dmax[(h + m) % cap] = slot
        state[_DMAX_N] = m + 1
        h, m = int(state[_DMIN_H]), int(state[_DMIN_N])
        while m > 0 and ring[int(dmin[(h + m - 1) % cap]), F.SUB_MIN] > sub[i, F.SUB_MIN]:
            m -= 1
        dmin[(h + m) % cap] = slot
        state[_DMIN_N] = m + 1
        state[_SQ23] += sub[i, F.SUB_SQ23]
        state[_SQ34] += sub[i, F.SUB_SQ34]
        state[_N] += sub[i, F.SUB_N]
        state[_L23] += sub[i, F.SUB_LOSS23]
        state[_L34] += sub[i, F.SUB_LOSS34]
        state[_SINCE] += 1.0
        state[_PK23] = max(state[_PK23], state[_SQ23])
        state[_PK34] = max(state[_PK34], state[_SQ34])
        if state[_SINCE] >= cap or (state[_SINCE] >= _MIN_GAP and (
                state[_SQ23] < _COLLAPSE * state[_PK23] or state[_SQ34] < _COLLAPSE * state[_PK34])):
            _recompute(ring, state)
        jmax = int(dmax[int(state[_DMAX_H])])
        jmin = int(dmin[int(state[_DMIN_H])])
        w_max, w_min = ring[jmax, F.SUB_MAX], ring[jmin, F.SUB_MIN]
        n = state[_N]
        sq23 = state[_SQ23] if state[_L23] > 0 else 0.0  # no loss sample: exactly 0
        sq34 = state[_SQ34] if state[_L34] > 0 else 0.0
        out[i, 0] = w_max - w_min
        if b > 0.0 and n > 0:
            out[i, 1] = np.sqrt(max(sq23, 0.0) / n) / b * 100.0  # Eq. (8)
            out[i, 2] = np.sqrt(max(sq34, 0.0) / n) / b * 100.0  # Eq. (9)
        else:
            out[i, 1] = out[i, 2] = 0.0
        out[i, 3], out[i, 4] = w_max, w_min
        out[i, 5] = _t_abs_max(w_max, ring[jmax, F.SUB_TMAX], w_min, ring[jmin, F.SUB_TMIN])
        out[i, 6] = state[_L23] / n if n > 0 else 0.0
        out[i, 7] = state[_L34] / n if n > 0 else 0.0
        out[i, 8] = n
    return t.shape[0]


class WindowedMetrics:
    """The metrics over the last ``window_s`` seconds of rows, after every row."""

    def __init__(self, b: float, window_s: float = 1.5, capacity: int = 2048) -> None:
        if not (isinstance(window_s, int | float) and np.isfinite(window_s) and window_s > 0):
            raise ValueError(f"metrics window must be > 0 s, got {window_s!r}")
        self.b = float(b)
        self.window_s = float(window_s)
        self._cap0 = max(4, int(capacity))
        self._last = np.full(9, np.nan)
        self.reset()

    def reset(self) -> None:
        """Empty the window (the next row starts a new one)."""
        self._alloc(self._cap0)
        self._state = np.zeros(_NSTATE)
        self._state[_TLAST] = -np.inf
        self._last = np.full(9, np.nan)

    def _alloc(self, cap: int) -> None:
        self._ring = np.empty((cap, F.NSUB))
        self._times = np.empty(cap)
        self._dmax = np.zeros(cap, dtype=np.int64)
        self._dmin = np.zeros(cap, dtype=np.int64)

    def _grow(self) -> None:
        """Twice the ring, the rows and deques moved to the front in order."""
        s, cap = self._state, self._ring.shape[0]
        head, count = int(s[_HEAD]), int(s[_COUNT])
        order = (head + np.arange(count)) % cap
        pos = np.empty(cap, dtype=np.int64)
        pos[order] = np.arange(count)  # old slot -> new slot
        ring, times = self._ring[order], self._times[order]
        qmax = pos[self._dmax[(int(s[_DMAX_H]) + np.arange(int(s[_DMAX_N]))) % cap]]
        qmin = pos[self._dmin[(int(s[_DMIN_H]) + np.arange(int(s[_DMIN_N]))) % cap]]
        self._alloc(2 * cap)
        self._ring[:count], self._times[:count] = ring, times
        self._dmax[:qmax.size], self._dmin[:qmin.size] = qmax, qmin
        s[_HEAD] = s[_DMAX_H] = s[_DMIN_H] = 0.0

    @property
    def rows(self) -> int:
        """Rows in the window now."""
        return int(self._state[_COUNT])

    def update(self, frames: np.ndarray, sub: np.ndarray | None = None) -> np.ndarray:
        """Take frame rows (and their metric records, else each frame is one sample); the
        windowed values after each row, (m, 9): pp, rattle_23, rattle_34, max, min, t_max,
        loss_fraction_23, loss_fraction_34, n (SI, %)."""
        if sub is None:
            sub = records_of(frames, self.b)
        t = np.ascontiguousarray(frames[:, F.T], dtype=np.float64)
        sub = np.ascontiguousarray(sub, dtype=np.float64)
        out = np.empty((t.shape[0], 9))
        return self.finish(t, sub, out, _slide(t, sub, *self.slide_args(), out, 0))

    def slide_args(self) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                  np.ndarray]:
        """``_slide``'s arguments after the rows, the output and the start, in its order:
        a compiled caller passes them on, then ``finish`` takes the rest."""
        return (self.window_s, self.b, self._ring, self._times, self._dmax, self._dmin,
                self._state)

    def finish(self, t: np.ndarray, sub: np.ndarray, out: np.ndarray, i: int) -> np.ndarray:
        """After a ``_slide`` of these rows that stopped at row i (the ring full), the rest,
        growing the ring; ``out``, every row's values."""
        while i < t.shape[0]:
            self._grow()
            i = _slide(t, sub, *self.slide_args(), out, i)
        if t.shape[0]:
            self._last = out[-1].copy()
        return out

    def value(self) -> TransientMetrics:
        """The metrics of the window after the last row."""
        v = self._last
        if not v[8] > 0:
            raise ValueError("no samples in the metrics window")
        return TransientMetrics(float(v[3]), float(v[4]), float(v[0]), float(v[5]),
                                float(v[1]), float(v[2]), float(v[6]), float(v[7]), int(v[8]))
