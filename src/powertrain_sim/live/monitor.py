"""The live monitor around the estimator: rates, margins, thresholds and start-up events.

The session (``session.py``) hands in samples; the monitor steps the estimator and keeps
what /diagnostics reports about it. Tested without DDS. Levels follow diagnostic_msgs:
OK 0, WARN 1, ERROR 2, STALE 3.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..estimator import Block, Estimator, GateConfig, Residuals
from ..params import DrivelineParams
from ..signals.events import StartupDetector, StartupEvent
from ..signals.inputs import RPM

OK, WARN, ERROR, STALE = 0, 1, 2, 3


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
                 event_window_s: float = 1.5, clock=time.monotonic,
                 residual_window_s: float = 0.2) -> None:
        self.estimator = Estimator(params, model=model, gate=gate, average=average,
                                   residual_window_s=residual_window_s)
        self.events = StartupDetector(params.b, window=event_window_s)
        self.thresholds = thresholds or Thresholds()
        self._clock = clock
        self._arrivals: deque[tuple[float, int]] = deque()  # (wall time, samples) per push
        self._recent = 0  # samples within the last second
        self._last_arrival: float | None = None
        self.busy_s = 0.0  # wall time spent stepping
        self.model_s = 0.0  # model time advanced
        self.latency_s = 0.0  # wall time of the last push
        self.last_event: StartupEvent | None = None
        self._seen_bad = 0  # rejected + resets at the previous status
        self.last_values = {"theta01_dot_pp": 0.0, "rattle_23": 0.0, "rattle_34": 0.0}
        self.last_residual_rms: float | None = None  # rad/s, windowed, at the last residual

    def push_hub_ns(self, stamps_ns: np.ndarray, omega1: np.ndarray) -> Residuals:
        """Measured hub speeds stamped in int64 ns: the residuals now computable."""
        res = self.estimator.push_hub_ns(stamps_ns, omega1)
        self._note(res)
        return res

    def _note(self, res: Residuals) -> None:
        if res.size:
            self.last_residual_rms = float(res.rms[-1])

    def push(self, t: np.ndarray | float, omega0: np.ndarray | float) -> tuple[Block, list[StartupEvent]]:
        """Samples in model time (s)."""
        return self._push(self.estimator.push, t, omega0)

    def push_ns(self, stamps_ns: np.ndarray, omega0: np.ndarray) -> tuple[Block, list[StartupEvent]]:
        """Samples stamped in int64 ns."""
        return self._push(self.estimator.push_ns, stamps_ns, omega0)

    def _push(self, push: Any, t: Any, omega0: Any) -> tuple[Block, list[StartupEvent]]:
        now = self._clock()
        n = int(np.size(t))
        self._arrivals.append((now, n))
        self._recent += n
        self._last_arrival = now
        while now - self._arrivals[0][0] > 1.0:
            self._recent -= self._arrivals.popleft()[1]
        t_before = self.estimator.stepper.t
        block = push(t, omega0)
        events = self.events.update(block.frames, block.sub)
        self._note(block.residuals)
        if events:
            self.last_event = events[-1]
        if block.frames.shape[0]:
            self.last_values = {"theta01_dot_pp": float(block.theta01_dot_pp[-1]),
                                "rattle_23": float(block.rattle_23[-1]),
                                "rattle_34": float(block.rattle_34[-1])}
        if t_before is not None and self.estimator.stepper.t is not None:
            self.model_s += self.estimator.stepper.t - t_before
        self.latency_s = self._clock() - now
        self.busy_s += self.latency_s
        return block, events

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
            "rattle_34_pct": f"{v['rattle_34']:.2f}", "input_rate_hz": f"{self.input_rate_hz:.1f}",
            "real_time_margin": f"{margin:.1f}", "latency_ms": f"{self.latency_s * 1e3:.3f}",
            **{f"input_{k}": str(n) for k, n in c.as_dict().items()},
            # held by the gate as a possible jump in time: neither accepted nor rejected yet
            "input_held": str(self.estimator.gate.held),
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
        if pp_rpm > th.pp_error_rpm or rattle > th.rattle_error_pct:
            return Status(ERROR, f"severe clutch vibration or gear rattle (pp {pp_rpm:.0f} rpm, "
                                 f"rattle {rattle:.1f} %)", values)
        if residual is not None and residual > th.residual_warn_rad_s:
            return Status(WARN, f"hub speed residual rms {residual:.3g} rad/s above "
                                f"{th.residual_warn_rad_s:g}: a model or sensor fault", values)
        if pp_rpm > th.pp_warn_rpm or rattle > th.rattle_warn_pct:
            return Status(WARN, f"clutch vibration or gear rattle (pp {pp_rpm:.0f} rpm, "
                                f"rattle {rattle:.1f} %)", values)
        bad = c.rejected + c.resets
        new, self._seen_bad = bad - self._seen_bad, bad
        if new > 0:
            return Status(WARN, f"{new} input samples rejected or model resets since the last "
                                f"report ({c.rejected} rejected, {c.resets} resets in all)", values)
        return Status(OK, "running", values)
