"""The live monitor around the estimator: rates, margins, levels, orders and events.

The session (``session.py``) hands in samples; the monitor steps the estimator and keeps
what /diagnostics reports about it. Tested without DDS. Levels follow diagnostic_msgs:
OK 0, WARN 1, ERROR 2, STALE 3.

Levels come from the windowed metrics (``signals.window``) after every block, with
hysteresis: a quantity enters WARN above its warn threshold and leaves it only below
``RELEASE`` (90 %) of it; the same for ERROR (back to WARN or OK by the same rule). pp
and rattle (the larger pair) each have their own level; the status is the higher.
Events: start-ups and shut-downs (``signals.events``), rattle episodes
(``signals.episodes``, threshold ``rattle_warn_pct``), with the order tracker's
(``signals.orders``) columns for their dominant order.

Either estimator drives it (``estimator=``): the open-loop ``Estimator`` (the default,
built from the keyword arguments) or an ``observe.Observer``, which is given the measured
hub speed held for each flywheel sample (``live.hub.HubHold``) instead of computing
residuals from it.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..estimator import Block, Estimator, GateConfig, Residuals
from ..models import frame as F
from ..observe import Observer
from ..params import DrivelineParams
from ..signals.episodes import RELEASE, EpisodeDetector, EpisodeEvent
from ..signals.events import ShutdownDetector, ShutdownEvent, StartupDetector, StartupEvent
from ..signals.inputs import RPM
from ..signals.orders import NAMES, OrderColumn, OrderTracker, clutch_band_hz
from ..signals.residuals import NO_RESIDUALS
from .hub import HubHold

OK, WARN, ERROR, STALE = 0, 1, 2, 3
#: what ``push`` reports besides the block: start-ups, shut-downs, rattle episodes
Event = StartupEvent | ShutdownEvent | EpisodeEvent


def hysteresis(level: int, value: float, warn: float, error: float) -> int:
    """The next OK/WARN/ERROR level of one quantity: entered above a threshold, left only
    below ``RELEASE`` of it."""
    if value > error or (level == ERROR and value >= RELEASE * error):
        return ERROR
    if value > warn or (level >= WARN and value >= RELEASE * warn):
        return WARN
    return OK


@dataclass(frozen=True)
class Thresholds:
    """WARN/ERROR limits of the live rattle monitor: dtheta01_pp (rpm), rattle (%)."""

    pp_warn_rpm: float = 400.0
    pp_error_rpm: float = 800.0
    rattle_warn_pct: float = 30.0
    rattle_error_pct: float = 60.0
    stale_after_s: float = 1.0
    residual_warn_rad_s: float = 10.0  # windowed rms of the hub speed residual

    def __post_init__(self) -> None:
        if not (0 < self.pp_warn_rpm <= self.pp_error_rpm and
                0 < self.rattle_warn_pct <= self.rattle_error_pct and self.stale_after_s > 0
                and self.residual_warn_rad_s >= 0):
            raise ValueError("thresholds: need 0 < warn <= error, stale_after_s > 0 and "
                             "residual_warn_rad_s >= 0")


@dataclass(frozen=True)
class Status:
    """A diagnostic_msgs level (OK, WARN, ERROR, STALE), its message and key values."""

    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


class Monitor:
    """The estimator with input rates, real-time margin, start-up events and a status."""

    def __init__(self, params: DrivelineParams, thresholds: Thresholds | None = None,
                 gate: GateConfig | None = None, model: str = "4dof", average: bool = True,
                 event_window_s: float = 1.5, clock=time.monotonic, metrics_window_s: float = 1.5,
                 episode_min_s: float = 0.5, orders_rate_hz: float = 15.0,
                 residual_window_s: float = 0.2, estimator: Estimator | Observer | None = None,
                 hub_max_age_s: float = 0.005) -> None:
        self.estimator: Estimator | Observer = estimator or Estimator(
            params, model=model, gate=gate, average=average, metrics_window_s=metrics_window_s,
            residual_window_s=residual_window_s)
        #: observer mode: the hub speeds received, held for the flywheel samples (else None)
        self.hub: HubHold | None = (HubHold(round(hub_max_age_s * 1e9))
                                    if isinstance(self.estimator, Observer) else None)
        self.events = StartupDetector(params.b, window=event_window_s)
        self.shutdowns = ShutdownDetector(params.b)
        self._thresholds = thresholds or Thresholds()
        self.episodes = EpisodeDetector(self._thresholds.rattle_warn_pct, episode_min_s)
        #: the order tracker (None: off); its columns of the last push, the latest one
        self.orders = (OrderTracker(clutch_band_hz(params), rate_hz=orders_rate_hz)
                       if orders_rate_hz > 0 else None)
        self.order_columns: list[OrderColumn] = []
        self.last_orders: OrderColumn | None = None
        self._levels = {"pp": OK, "rattle": OK}  # metric levels, with hysteresis
        self._clock = clock
        self._arrivals: deque[tuple[float, int]] = deque()  # (wall time, samples) per push
        self._recent = 0  # samples within the last second
        self._last_arrival: float | None = None
        self.busy_s = 0.0  # wall time spent stepping
        self.model_s = 0.0  # model time advanced
        self.latency_s = 0.0  # wall time of the last push
        self.last_event: Event | None = None
        self._seen_bad = 0  # rejected + resets at the previous status
        self.last_values = {"theta01_dot_pp": 0.0, "rattle_23": 0.0, "rattle_34": 0.0}
        self.last_residual_rms: float | None = None  # rad/s, windowed, at the last residual
        self._undetected: list[Block] = []  # stepped, not yet seen by the detectors

    def push_hub_ns(self, stamps_ns: np.ndarray, omega1: np.ndarray) -> Residuals:
        """Measured hub speeds stamped in int64 ns: the residuals now computable (open
        loop), or held for the observer's next flywheel samples (no residuals)."""
        if self.hub is not None:
            if np.size(stamps_ns) == 1 == np.size(omega1):  # the node's one message
                self.hub.add_one(int(np.asarray(stamps_ns).flat[0]), float(np.asarray(omega1).flat[0]))
            else:
                self.hub.add(stamps_ns, omega1)
            return NO_RESIDUALS
        assert isinstance(self.estimator, Estimator)
        res = self.estimator.push_hub_ns(stamps_ns, omega1)
        self._note(res)
        return res

    def _note(self, res: Residuals) -> None:
        if res.size:
            self.last_residual_rms = float(res.rms[-1])

    @property
    def thresholds(self) -> Thresholds:
        """The level thresholds (the rattle warn one is the episodes' too)."""
        return self._thresholds

    @thresholds.setter
    def thresholds(self, th: Thresholds) -> None:
        self._thresholds = th
        self.episodes.threshold = th.rattle_warn_pct

    def push(self, t: np.ndarray | float, omega0: np.ndarray | float) -> tuple[Block, list[Event]]:
        """Samples in model time (s) (the observer: without a hub speed, predicting),
        stepped, then the detectors on every row not yet detected."""
        est = self.estimator
        if isinstance(est, Observer):
            return self._step(lambda t_, w_: est.push(t_, w_, np.nan), t, omega0), self.detect()
        return self._step(est.push, t, omega0), self.detect()

    def push_ns(self, stamps_ns: np.ndarray, omega0: np.ndarray) -> tuple[Block, list[Event]]:
        """Samples stamped in int64 ns (the observer: with the hub speed held for each),
        stepped, then the detectors on every row not yet detected."""
        return self.step_ns(stamps_ns, omega0), self.detect()

    def step_ns(self, stamps_ns: np.ndarray, omega0: np.ndarray) -> Block:
        """``push_ns`` without the detectors: the rows wait for ``detect``."""
        est, hold = self.estimator, self.hub
        if isinstance(est, Observer):
            assert hold is not None
            return self._step(lambda ns, w: est.push_ns(ns, w, hold.at(ns)), stamps_ns, omega0)
        return self._step(est.push_ns, stamps_ns, omega0)

    def step_one_ns(self, stamp_ns: int, omega0: float) -> Block:
        """``step_ns`` of one sample given as Python numbers (the live node's)."""
        est = self.estimator
        if isinstance(est, Observer):
            return self.step_ns(np.array([stamp_ns], dtype=np.int64), np.array([omega0]))
        return self._step(est.push_one_ns, stamp_ns, omega0)

    @property
    def predicting_only(self) -> bool:
        """Observer mode, and the last flywheel sample had no hub speed to correct it."""
        return self.hub is not None and self.hub.last_ok is False

    def _hub_values(self) -> dict[str, str]:
        h = self.hub
        if h is None:
            return {"estimator_mode": "open_loop"}
        return {"estimator_mode": "observer",
                "observer_hub": "predicting only (no measured hub speed)" if self.predicting_only
                else "correcting with the measured hub speed",
                "observer_hub_received": str(h.received),
                "observer_samples_corrected": str(h.used),
                "observer_samples_predicted_only": str(h.missing),
                "observer_member_resets": str(getattr(self.estimator, "member_resets", 0))}

    def reset_metrics(self) -> None:
        """Clear the windows (and since-start values), episodes in progress and the levels;
        rows not yet detected go with them."""
        self._undetected = []
        self.estimator.reset_metrics()
        self.episodes.reset()
        self._levels = dict.fromkeys(self._levels, OK)
        self.last_values = dict.fromkeys(self.last_values, 0.0)

    def _step(self, push: Any, t: Any, omega0: Any) -> Block:
        now = self._clock()
        n = int(np.size(t))
        self._arrivals.append((now, n))
        self._recent += n
        self._last_arrival = now
        while now - self._arrivals[0][0] > 1.0:
            self._recent -= self._arrivals.popleft()[1]
        t_before = self.estimator.stepper.t
        block = push(t, omega0)
        self._note(block.residuals)
        if block.frames.shape[0]:
            self._undetected.append(block)
        if t_before is not None and self.estimator.stepper.t is not None:
            self.model_s += self.estimator.stepper.t - t_before
        self.latency_s = self._clock() - now
        self.busy_s += self.latency_s
        return block

    def detect(self, due_s: float = 0.0) -> list[Event]:
        """Start-ups, shut-downs, order columns, rattle episodes and levels from the rows
        stepped since the detectors last ran, once those span ``due_s`` of model time (0:
        now). The detectors give the same events however the rows are split (tested), so
        the node runs them on ~50 ms of rows at a time, after the rows' outputs went out:
        per row they cost more than the model's step (docs/performance.md)."""
        rows = self._undetected
        self.order_columns = []
        if not rows:
            return []
        first, last = float(rows[0].frames[0, F.T]), float(rows[-1].frames[-1, F.T])
        if 0.0 <= last - first < due_s:  # (time that went back: now)
            return []
        self._undetected = []
        fr, sub, pub, r23, r34 = _joined(rows)
        events: list[Event] = [*self.events.update(fr, sub), *self.shutdowns.update(fr, sub)]
        if self.orders is not None:
            self.order_columns = self.orders.update(fr[:, F.T], pub[:, F.OMEGA0] - pub[:, F.OMEGA1],
                                                    pub[:, F.OMEGA0])
            if self.order_columns:
                self.last_orders = self.order_columns[-1]
        events += self.episodes.update(fr[:, F.T], r23, r34, fr[:, F.OMEGA0], self.order_columns)
        end = rows[-1]
        self.last_values = {"theta01_dot_pp": float(end.theta01_dot_pp[-1]),
                            "rattle_23": float(end.rattle_23[-1]),
                            "rattle_34": float(end.rattle_34[-1])}
        th, v = self._thresholds, self.last_values
        self._levels["pp"] = hysteresis(self._levels["pp"], v["theta01_dot_pp"] / RPM,
                                        th.pp_warn_rpm, th.pp_error_rpm)
        self._levels["rattle"] = hysteresis(self._levels["rattle"],
                                            max(v["rattle_23"], v["rattle_34"]),
                                            th.rattle_warn_pct, th.rattle_error_pct)
        if events:
            self.last_event = events[-1]
        return events

    @property
    def input_rate_hz(self) -> float:
        """Samples pushed within the last second (a block counts each)."""
        return float(self._recent)  # samples pushed within the last second (a block counts each)

    def status(self) -> Status:
        """The level, message and values /diagnostics reports now."""
        th, c = self.thresholds, self.estimator.counts
        v = self.last_values
        pp_rpm = v["theta01_dot_pp"] / RPM
        rattle = max(v["rattle_23"], v["rattle_34"])
        margin = self.model_s / self.busy_s if self.busy_s > 0 else float("inf")
        values = {
            "theta01_dot_pp_rpm": f"{pp_rpm:.2f}", "rattle_23_pct": f"{v['rattle_23']:.2f}",
            "rattle_34_pct": f"{v['rattle_34']:.2f}",
            "metrics_window_s": f"{self.estimator.window.window_s:g}",
            **self._since_start(), **self._order_values(),
            **{f"rattle_episode_{p}": "active" if on else "none"
               for p, on in self.episodes.active.items()},
            "input_rate_hz": f"{self.input_rate_hz:.1f}",
            "real_time_margin": f"{margin:.1f}", "latency_ms": f"{self.latency_s * 1e3:.3f}",
            **{f"input_{k}": str(n) for k, n in c.as_dict().items()},
            # held by the gate as a possible jump in time: neither accepted nor rejected yet
            "input_held": str(self.estimator.gate.held),
            **self._hub_values(),
        }
        res = self.estimator.residuals
        residual = self.last_residual_rms
        if res.seen:
            values["hub_residuals"] = str(res.count)
            values["hub_no_residual"] = str(res.late)
            if residual is not None:
                values["hub_residual_rms_rad_s"] = f"{residual:.4g}"
        if self._last_arrival is None or self._clock() - self._last_arrival > th.stale_after_s:
            return Status(STALE, "no flywheel input", values)
        level = max(self._levels.values())
        if level == ERROR:
            return Status(ERROR, f"severe clutch vibration or gear rattle (pp {pp_rpm:.0f} rpm, "
                                 f"rattle {rattle:.1f} %)", values)
        if residual is not None and residual > th.residual_warn_rad_s:
            return Status(WARN, f"hub speed residual rms {residual:.3g} rad/s above "
                                f"{th.residual_warn_rad_s:g}: a model or sensor fault", values)
        if level == WARN:
            return Status(WARN, f"clutch vibration or gear rattle (pp {pp_rpm:.0f} rpm, "
                                f"rattle {rattle:.1f} %)", values)
        bad = c.rejected + c.resets
        new, self._seen_bad = bad - self._seen_bad, bad
        if new > 0:
            return Status(WARN, f"{new} input samples rejected or model resets since the last "
                                f"report ({c.rejected} rejected, {c.resets} resets in all)", values)
        if self.predicting_only:
            return Status(OK, "running; the observer is predicting only: no measured hub speed "
                              "(clutch_hub/joint_states)", values)
        return Status(OK, "running", values)

    def _since_start(self) -> dict[str, str]:
        """The cumulative values since the start or the last reset (keys say so)."""
        try:
            m = self.estimator.since_start_metrics()
        except ValueError:
            return {}
        return {"theta01_dot_pp_since_start_rpm": f"{m.theta01_dot_pp / RPM:.2f}",
                "rattle_23_since_start_pct": f"{m.rattle_23:.2f}",
                "rattle_34_since_start_pct": f"{m.rattle_34:.2f}"}

    def _order_values(self) -> dict[str, str]:
        """The latest order column: amplitudes of dtheta01 (rpm) and the dominant one."""
        c = self.last_orders
        if c is None:
            return {}
        out = {f"{n}_rpm": f"{a / RPM:.2f}" for n, a in zip(NAMES, c.amplitude, strict=True)}
        out["dominant_order"] = c.dominant() or "none"
        return out


def _joined(blocks: list[Block]) -> tuple[Any, ...]:
    """Frames, records, published frames and both rattle columns of blocks, joined."""
    cols = [(b.frames, b.sub, b.published, b.rattle_23, b.rattle_34) for b in blocks]
    if len(cols) == 1:
        return cols[0]
    parts = zip(*cols, strict=True)
    return tuple(np.concatenate(p) for p in parts)
