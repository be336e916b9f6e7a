"""The state observer: an ensemble Kalman filter on the 4DOF model, fed the measured hub speed.

``Observer`` has the interface of ``Estimator`` (``push_ns``/``push`` -> ``Block``,
``counts``, ``finish``, ``window_metrics``, ``reset_metrics``) with one more input, the
measured clutch-hub speed at the flywheel samples' stamps (NaN or inf where there is none:
the filter only predicts there), and one more output, ``Block.std``: the members' standard
deviation of every frame column. The input gate, the metrics and the model (its
parameters packed for the kernel, state bounds, substep, per-mode exponentials) are the
``Estimator``'s and ``Stepper``'s own; the ensemble loop is in ``ensemble.py``; the
choice of filter and its noise levels are justified in docs/model.md ("State observer").

Deterministic: the process noise comes from ``numpy.random.default_rng(seed)``, drawn
sample by sample in arrival order, so a seed gives the same estimate however the input
is split into blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _jit
from ..estimator import Block, Estimator, model_origin_ns, row_stamp
from ..gate import GateConfig, InputCounts, InputGate
from ..integrate import DEFAULT_H_MAX
from ..integrate.kernel import METHOD_CODES
from ..integrate.stepper import as_samples, float_array, frame_record
from ..models import frame as F
from ..params import DrivelineParams
from ..signals.metrics import TransientMetrics
from ..signals.residuals import ResidualTracker
from .ensemble import NOISE, NX, NZ, observe_one, run_block

_A = np.ndarray
#: ``run_block``'s arguments (``Observer.run_args``)
RunArgs = tuple[int, _A, _A, _A, _A, _A, _A, _A, float, float, float, float, int, tuple[_A, ...],
                _A, _A, _A, float, _A, float, float, _A, _A, _A]

__all__ = ["Observer", "ObserverConfig"]

#: ``ObserverConfig.member_events``: the kernel's method for the members
MEMBER_EVENTS = {"substep_end": METHOD_CODES["exp_unlocated"], "located": METHOD_CODES["exp"]}


@dataclass(frozen=True)
class ObserverConfig:
    """Ensemble size, noise levels (SI) and seed of the observer (docs/model.md)."""

    members: int = 24  # ensemble size N
    seed: int = 0
    hub_noise: float = 0.7  # rad/s rms of the measured hub speed (R = hub_noise^2)
    q_drift: float = 200.0  # N m/sqrt(s): random walk of the disturbance torque
    q_torque: float = 0.2  # N m sqrt(s): white torque noise on the secondary side
    q_theta01: float = 0.15  # rad/sqrt(s): white noise on the damper angle
    inflation: float = 1.0  # of the anomalies, per sample
    init_theta01: float = 0.01  # rad, initial spread of the damper angle
    init_torque: float = 2.0  # N m, initial spread of the disturbance torque
    # how the members take a switch of the nonsmooth laws: "substep_end", at the end of the
    # 40 us substep in which it fired (half the cost); "located", as the open loop does
    member_events: str = "substep_end"

    def __post_init__(self) -> None:
        if int(self.members) != self.members or self.members < 2:
            raise ValueError(f"members must be a whole number >= 2, got {self.members!r}")
        if not self.hub_noise > 0:
            raise ValueError(f"hub_noise must be > 0 rad/s, got {self.hub_noise!r}")
        for name in ("q_drift", "q_torque", "q_theta01", "init_theta01", "init_torque"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.inflation >= 1.0:
            raise ValueError(f"inflation must be >= 1, got {self.inflation!r}")
        if self.member_events not in MEMBER_EVENTS:
            raise ValueError(f"member_events must be one of {sorted(MEMBER_EVENTS)}, "
                             f"got {self.member_events!r}")


class Observer:
    """Fuse a measured hub speed into the 4DOF state; ``Estimator``'s interface (see module)."""

    def __init__(self, params: DrivelineParams, config: ObserverConfig | None = None,
                 h_max: float = DEFAULT_H_MAX, gate: GateConfig | None = None,
                 metrics_window_s: float = 1.5) -> None:
        self.params = params
        self.config = cfg = config or ObserverConfig()
        # The Estimator's gate, metrics and time origin, and its Stepper's model pieces.
        self._est = Estimator(params, h_max=h_max, gate=gate, metrics_window_s=metrics_window_s)
        self.stepper = self._est.stepper
        self.metrics = self._est.metrics
        self.window = self._est.window
        self._rng = np.random.default_rng(cfg.seed)
        self._g = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, -params.ratio_head, params.ratio_out])
        self._q = np.array([cfg.q_drift, cfg.q_torque, cfg.q_theta01])
        self._i_red, self._r_var = params.I_reduced, cfg.hub_noise**2
        self._method = MEMBER_EVENTS[cfg.member_events]
        self.z = np.zeros((cfg.members, NZ))
        self.modes = np.zeros((cfg.members, 4), dtype=np.int64)
        self.member_resets = 0
        self._hub: dict[float, float] = {}  # hub speeds of samples the gate may still hold

    # --- the Estimator's interface -------------------------------------------------------
    @property
    def counts(self) -> InputCounts:
        return self._est.counts

    @property
    def origin_ns(self) -> int | None:
        return self._est.origin_ns

    @property
    def gate(self) -> InputGate:
        """The input gate (the Estimator's)."""
        return self._est.gate

    @property
    def residuals(self) -> ResidualTracker:
        """The Estimator's residual tracker: never fed, the observer consumes the hub speed."""
        return self._est.residuals

    def finish(self) -> None:
        self._est.finish()

    def since_start_metrics(self) -> TransientMetrics:
        return self._est.since_start_metrics()

    window_metrics = since_start_metrics  # the older name

    def windowed_metrics(self) -> TransientMetrics:
        return self._est.windowed_metrics()

    def reset_metrics(self) -> None:
        self._est.reset_metrics()

    def push_ns(self, stamps_ns: np.ndarray, omega0: np.ndarray | float,
                hub_omega: np.ndarray | float) -> Block:
        """Samples stamped in int64 ns, flywheel and measured hub speeds (rad/s, NaN: no
        hub measurement at that sample); the block's ``stamps_ns`` are in the same base."""
        est = self._est
        ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        if est.origin_ns is None and ns.size:
            est.origin_ns = model_origin_ns(int(ns[0]))
        origin = est.origin_ns or 0
        block = self.push((ns - origin) * 1e-9, omega0, hub_omega)
        block.stamps_ns += origin
        return block

    def push(self, t: np.ndarray | float, omega0: np.ndarray | float,
             hub_omega: np.ndarray | float) -> Block:
        """Samples at model times t (s): flywheel and measured hub speeds (rad/s)."""
        ts, ws = as_samples(t, omega0)
        hub = float_array(hub_omega)
        if hub.ndim > 1 or hub.size not in (1, ts.size):
            raise ValueError("hub_omega must be one value or one per sample")
        if hub.size != ts.size:
            hub = np.full(ts.shape, hub[0])
        if not np.isfinite(hub).all():  # +-inf counts as missing, as NaN does
            hub = np.where(np.isfinite(hub), hub, np.nan)
        one = self._push_one(ts, ws, hub) if ts.size == 1 else None
        if one is not None:
            return one
        segments = self._est.gate.split(ts, ws)
        if len(segments) == 1 and segments[0].t is ts and not self._hub:
            ys = [hub]  # the gate passed the call as it came (the usual case): no look-up
        else:
            self._hub.update(zip(ts.tolist(), hub.tolist(), strict=True))
            ys = [np.array([self._hub.pop(v, np.nan) for v in seg.t.tolist()])
                  for seg in segments]
            self._forget_held()
        pieces: list[np.ndarray] = []
        stds: list[np.ndarray] = []
        for seg, y in zip(segments, ys, strict=True):
            seg_t, seg_w = seg.t, seg.w
            if not self.stepper.started or seg.restart is not None:
                self._start(float(seg_t[0]), float(seg_w[0]))
                pieces.append(self.stepper.frame_now())
                stds.append(self._std_now())
                seg_t, seg_w, y = seg_t[1:], seg_w[1:], y[1:]
            if seg_t.size:
                frames, std = self._run(seg_t, seg_w, y)
                pieces.append(frames)
                stds.append(std)
        frames = F.joined(pieces)
        std = F.joined(stds)
        sub = frame_record(frames, self.params.b) if frames.size else np.empty((0, F.NSUB))
        return self._est.block_of(frames, frames, sub, [], std)

    def _push_one(self, ts: np.ndarray, ws: np.ndarray, hub: np.ndarray) -> Block | None:
        """``push`` of one sample in one compiled call (``ensemble.observe_one``, as the
        Estimator's ``_push_one``), where ``push`` would make exactly its calls."""
        if not (self.stepper.started and not self._hub and _jit.realized()
                and self._est.gate.passes(ts, ws)):
            return None
        args = self.run_args(ts, ws, hub)
        sub, run, win = np.empty((1, F.NSUB)), np.empty((1, 3)), np.empty((1, 9))
        theta0, i = observe_one(*args, sub, *self.metrics.accumulate_args(), run,
                                *self.window.slide_args(), win)
        frames, std = self._ran(args, theta0)
        self.window.finish(ts, sub, win, i)
        return Block(frames, frames, win[:, 0], win[:, 1], win[:, 2], [], sub, row_stamp(ts[0]),
                     window=win, std=std)

    # --- the filter ------------------------------------------------------------------------
    def _start(self, t: float, omega0: float) -> None:
        """Members at the drag equilibrium at omega0, spread in theta01 and the disturbance."""
        st, cfg = self.stepper, self.config
        st.reset(t, omega0)
        n = cfg.members
        self.z[:, :NX] = st.x
        self.z[:, NX] = 0.0
        e = self._rng.standard_normal((n, 2))
        e -= e.mean(axis=0)  # the mean stays at the equilibrium
        self.z[:, 0] += cfg.init_theta01 * e[:, 0]
        self.z[:, NX] += cfg.init_torque * e[:, 1]
        for i in range(n):
            self.modes[i] = st._model.mode_of(self.z[i, :NX], omega0, 0.0, st._p)
        st.x = self.z[:, :NX].mean(axis=0)

    def _std_now(self) -> np.ndarray:
        std = np.zeros((1, F.NCOL))
        std[0, F.THETA01:F.THETA01 + NX] = self.z[:, :NX].std(axis=0, ddof=1)
        return std

    def _run(self, ts: np.ndarray, ws: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        args = self.run_args(ts, ws, ys)
        return self._ran(args, run_block(*args))

    def run_args(self, ts: np.ndarray, ws: np.ndarray, ys: np.ndarray) -> RunArgs:
        """``run_block``'s arguments for samples ts, ws, ys (after the stepper's time), with
        their process noise drawn and new output arrays; a compiled caller passes them on."""
        st, cfg = self.stepper, self.config
        assert st.t is not None
        if float(ts[0]) <= st.t or (ts.size > 1 and np.any(np.diff(ts) <= 0)):
            raise ValueError("sample stamps must increase strictly")
        # writable C-contiguous arrays: any other kind is another type to the compiled loop
        ts, ws, ys = float_array(ts), float_array(ws), float_array(ys)
        noise = self._rng.standard_normal((ts.size, cfg.members, NOISE))
        frames = np.empty((ts.size, F.NCOL))
        std = np.empty((ts.size, F.NCOL))
        resets = np.zeros(ts.size, dtype=np.int64)
        return (self._method, self.z, self.modes, st._p, st._limits, ts, ws, ys, st.t,
                st.omega0, st.theta0, st.h_max, st.max_events, st._cache, st._counts, noise,
                self._g, self._i_red, self._q, self._r_var, cfg.inflation, frames, std, resets)

    def _ran(self, args: RunArgs, theta0: float) -> tuple[np.ndarray, np.ndarray]:
        """After ``run_block`` of ``args``: the stepper at the last sample; frames, std."""
        st, ts, ws = self.stepper, args[5], args[6]
        frames, std, resets = args[21], args[22], args[23]
        self.member_resets += int(resets[0]) if ts.size == 1 else int(resets.sum())
        t_b, w_b = (st.t, st.omega0) if ts.size == 1 else (float(ts[-2]), float(ws[-2]))
        assert t_b is not None  # started
        st.t, st.omega0, st.theta0 = float(ts[-1]), float(ws[-1]), float(theta0)
        st.a0 = (st.omega0 - w_b) / (st.t - t_b)
        # the ensemble's mean state: the frame's state columns are the members' mean
        st.x = frames[-1, F.THETA01:F.THETA01 + NX].copy()
        return frames, std

    def _forget_held(self) -> None:
        """Keep the hub speeds of only as many samples as the gate can hold."""
        keep = self._est.gate.held + 1
        if len(self._hub) > keep:
            for key in list(self._hub)[: len(self._hub) - keep]:
                del self._hub[key]
