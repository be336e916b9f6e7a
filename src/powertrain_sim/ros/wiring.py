"""The node's wiring, shared by the plain node and the managed (lifecycle) node.

``Wiring`` owns everything a driveline_estimator creates on its rclpy node, in the
lifecycle's stages, so that both nodes run the same code:

- ``configure``: read and validate the structural parameters and the vehicle config,
  compile the kernels, create the publishers, the ``~/reset_metrics`` service
  (std_srvs/Trigger) and the (paused) timers;
- ``activate``: a fresh ``LiveSession`` (model state, counters, a new bag) and the input
  subscription (``direct``), served on the calling thread (plain node) or on a thread of
  its own (managed node, whose main thread serves the lifecycle services); the optional
  measured hub speed (``clutch_hub/joint_states``: its messages taken on the input's
  thread before each step, ``_take_hub``; the executor leaves it alone); timers run;
- ``deactivate``: the input stopped and its thread joined before anything is destroyed,
  what was received stepped, the recording finalised; timers paused;
- with ``estimator_mode`` observer the monitor drives an ``Observer`` (the hub speed held
  for each flywheel sample, ``live.hub``) and ``driveline/uncertainty`` is published;
- ``cleanup``: publishers, the service and timers destroyed.

The plain node runs configure + activate at start and deactivate + cleanup at exit.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from .. import interrupt
from ..bag import RELIABLE, SENSOR_DATA, recorder
from ..estimator import GateConfig
from ..live.foxglove import FoxgloveBridge, FoxgloveSpec
from ..live.monitor import STALE, Event, Monitor, Thresholds
from ..live.session import DIAGNOSTICS, EMITTED, EVENTS, ORDERS, InputSpec, LiveSession, RecordingSpec
from ..observe import Observer, ObserverConfig
from ..offline import provenance
from ..outputs import (
    OUTPUT_TOPICS,
    RESIDUALS_TOPIC,
    UNCERTAINTY_TOPIC,
    OutputMessages,
)
from ..params import DrivelineParams, load_params
from ..resources import config_path
from ..signals.inputs import RPM
from ..warmup import warm_live as compile_kernels
from . import parameters as P
from .direct import DirectSubscription, ServedHere

NAME = "driveline_estimator"
INPUT_TOPIC = "flywheel/joint_states"
HUB_TOPIC = "clutch_hub/joint_states"
# Events (start-ups, shut-downs, rattle episodes) are rare and wanted whole: reliable and
# latched (transient local, the last 10 kept), so that a subscriber that matches after the
# event, or asks with the same durability later, still gets them.
EVENTS_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TYPES = {"sensor_msgs/msg/JointState": JointState, "std_msgs/msg/Float64": Float64}
#: how long (s) the node goes by the subscribers of its outputs it last counted: a count
#: costs ~1-3 us a topic, six topics a sample; a subscriber that matches meanwhile gets its
#: topic at most this much later (a volatile writer sends nothing before it has matched a
#: reader anyway, and discovery itself takes up to seconds)
MATCHES_S = 0.05


@dataclass(frozen=True)
class Settings:
    """The structural parameters and the vehicle, read once (at configure)."""

    params: DrivelineParams
    model: str
    mode: str
    rate_hz: float
    float64: bool
    scale: float
    input_qos: str
    average: bool
    gate: GateConfig
    event_window_s: float
    metrics_window_s: float
    episode_min_s: float
    orders_rate_hz: float
    batch_period_s: float
    diagnostics_period_s: float
    record_dir: str
    hub_float64: bool = False
    hub_scale: float = 1.0
    residual_window_s: float = 0.2
    estimator_mode: str = "open_loop"
    hub_max_age_s: float = 0.005

    @property
    def input_driven(self) -> bool:
        return self.mode == "input-driven"

    @property
    def observer(self) -> bool:
        return self.estimator_mode == "observer"


def read_settings(get: Callable[[str], Any]) -> Settings:
    """The settings from the parameter values ``get(name)``; ValueError with one line
    (the first bad value, or what is wrong with the vehicle config)."""
    for name in P.SPECS:
        if why := P.check(name, get(name)):
            raise ValueError(why)
    if get("estimator_mode") == "observer" and get("model") != "4dof":
        raise ValueError(f"estimator_mode observer needs model 4dof, got model {get('model')!r}")
    return Settings(
        params=load_params(resolve_config(str(get("config")))), model=str(get("model")),
        mode=str(get("mode")), rate_hz=float(get("rate_hz")),
        float64=get("input_type") == "float64", scale=RPM if get("input_units") == "rpm" else 1.0,
        input_qos=str(get("input_qos")), average=get("output_filter") == "mean",
        gate=GateConfig(max_speed=get("max_speed_rpm") * RPM, max_gap=get("max_gap_s")),
        event_window_s=float(get("event_window_s")),
        metrics_window_s=float(get("metrics_window_s")), episode_min_s=float(get("episode_min_s")),
        orders_rate_hz=float(get("orders_rate_hz")), batch_period_s=float(get("batch_period_s")),
        diagnostics_period_s=float(get("diagnostics_period_s")), record_dir=str(get("record_dir")),
        hub_float64=get("hub_input_type") == "float64",
        hub_scale=RPM if get("hub_input_units") == "rpm" else 1.0,
        residual_window_s=float(get("residual_window_s")),
        estimator_mode=str(get("estimator_mode")), hub_max_age_s=float(get("hub_max_age_s")))


class Wiring:
    """Publishers, timers, the session and the input of one node, stage by stage."""

    def __init__(self, node: Node, lifecycle: bool = False, threaded_input: bool = False) -> None:
        self.node = node
        self.lifecycle = lifecycle  # lifecycle publishers: silent unless the node is active
        self.threaded_input = threaded_input
        # The input is served on its own thread (or the main one), timers, services and QoS
        # events by rclpy's executor on another: every callback holds this lock.
        self.lock = threading.RLock()
        self.settings: Settings | None = None
        self.pubs: dict[str, Any] = {}
        self._matched: list[tuple[str, Any]] = []  # the outputs with subscribers, last count
        self._matches_due = 0.0  # when (time.monotonic) to count them again
        self.diag_pub: Any = None
        self.event_pub: Any = None
        self.res_pub: Any = None
        self.unc_pub: Any = None  # observer mode only
        self.hub_sub: Any = None
        self.orders_pub: Any = None
        self.reset_srv: Any = None
        self.timers: list[Timer] = []
        self.session: LiveSession | None = None
        self.direct: DirectSubscription | None = None
        self._thread: threading.Thread | None = None
        self.foxglove: FoxgloveBridge | None = None
        self.last_tick: float | None = None

    def _p(self, name: str) -> Any:
        return self.node.get_parameter(name).value

    # --- stages -----------------------------------------------------------------------------
    def configure(self) -> Settings:
        """Settings, kernels, publishers, paused timers. ValueError (one line) on a bad value
        or vehicle config, with nothing created."""
        s = read_settings(self._p)
        self.node.get_logger().info("configuring: loading (or compiling) the kernels")
        # a cold compile takes seconds, minutes on a loaded machine: a signal ends it early
        if s.record_dir:  # its Python start runs beside the kernels' loading
            recorder.prestart()
        if not compile_kernels(s.params, s.model, s.average, stop=interrupt.requested,
                               observer=s.observer):
            interrupt.check()
        node = self.node
        create = node.create_lifecycle_publisher if self.lifecycle else node.create_publisher  # type: ignore[attr-defined]
        # No QoS-event handlers on the publishers: each one is a waitable that rclpy's
        # executor rebuilds into its wait set at every wake-up (~0.5 ms each time here)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        out_qos = qos_profile_sensor_data if self._p("output_qos") == "sensor_data" else 10
        self.pubs = {name: create(TYPES[typ], name, out_qos, event_callbacks=quiet)
                     for name, typ in OUTPUT_TOPICS}
        self.diag_pub = create(DiagnosticArray, "/diagnostics", 10, event_callbacks=quiet)
        self.event_pub = create(DiagnosticStatus, EVENTS[0], EVENTS_QOS, event_callbacks=quiet)
        self.res_pub = create(JointState, RESIDUALS_TOPIC[0], out_qos, event_callbacks=quiet)
        self.orders_pub = create(JointState, ORDERS[0], 10, event_callbacks=quiet)
        if s.observer:
            self.unc_pub = create(JointState, UNCERTAINTY_TOPIC[0], out_qos, event_callbacks=quiet)
            node.get_logger().info(
                "estimator_mode observer: the ensemble Kalman filter fuses the measured hub speed "
                f"on {node.resolve_topic_name(HUB_TOPIC)} (held up to {s.hub_max_age_s * 1e3:g} ms "
                f"per flywheel sample; without it, it predicts only); sigmas on "
                f"{node.resolve_topic_name(UNCERTAINTY_TOPIC[0])}")
        self.reset_srv = node.create_service(Trigger, "~/reset_metrics", self._on_reset)
        # Timers run on the steady clock: with use_sim_time a ROS-clock timer would follow
        # /clock (stop with the replay, jump with it); batching, HIL ticks and ~1 Hz
        # diagnostics are wall-clock duties. Stamps still come from the node's clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        duties: list[tuple[float, Callable[[], None]]] = [(s.diagnostics_period_s, self._on_diagnostics)]
        if s.input_driven and s.batch_period_s > 0:
            duties.append((s.batch_period_s, self._drain))
        if not s.input_driven:
            duties.append((1.0 / s.rate_hz, self._on_tick))
        self.timers = [node.create_timer(period, self.guarded(duty), clock=steady)
                       for period, duty in duties]
        for t in self.timers:
            t.cancel()  # until activate
        self.settings = s
        self.foxglove = self._foxglove(InputSpec(float64=s.float64).msgtype)  # last: nothing after it fails
        return s

    def activate(self) -> LiveSession:
        """A fresh session (recording to a new bag) and the input subscription; timers run.
        With ``threaded_input`` the input is served on a thread started here."""
        s = self.settings
        assert s is not None, "configure first"
        node = self.node
        # sensor-data QoS (best effort, volatile) with a deeper queue than its 5, so that a
        # burst (a chunk written to disk, a GC pause) does not drop samples on our side
        qos = QoSProfile(depth=1000)
        if s.input_qos == "sensor_data":
            qos.reliability = qos_profile_sensor_data.reliability
            qos.durability = qos_profile_sensor_data.durability
        spec = InputSpec(float64=s.float64, joint=str(self._p("flywheel_joint")), scale=s.scale)
        # one code path for both modes: the monitor drives either estimator
        est = (Observer(s.params, gate=s.gate, metrics_window_s=s.metrics_window_s)
               if s.observer else None)
        monitor = Monitor(s.params, self.thresholds({}), model=s.model, average=s.average,
                          gate=s.gate, event_window_s=s.event_window_s,
                          metrics_window_s=s.metrics_window_s, episode_min_s=s.episode_min_s,
                          orders_rate_hz=s.orders_rate_hz, residual_window_s=s.residual_window_s,
                          estimator=est, hub_max_age_s=s.hub_max_age_s)
        hub_spec = InputSpec(float64=s.hub_float64, joint=str(self._p("hub_joint")), scale=s.hub_scale)
        with self.lock:
            self.session = LiveSession(monitor, spec, clock_ns(node),
                                       time.monotonic, self._log, self._recording(s, qos),
                                       hub_spec=hub_spec)
            # the taps see resolved names, recording or not
            self.session.name_topics(node.resolve_topic_name(INPUT_TOPIC), self._output_names(),
                                     self._emitted_names(), node.resolve_topic_name(HUB_TOPIC),
                                     node.resolve_topic_name(RESIDUALS_TOPIC[0]),
                                     self._uncertainty_name(s))
            self.session.on_residuals = lambda rows: _publish_rows(self.res_pub, rows)
            self.session.on_uncertainty = lambda rows: _publish_rows(self.unc_pub, rows)
            if self.foxglove is not None:
                self.session.taps.append(self.foxglove.tap)
            self.last_tick = None
        events = SubscriptionEventCallbacks(
            incompatible_type=self.guarded(lambda _s: self._count("wrong_type", 1)),
            message_lost=self.guarded(lambda st: self._count("lost_in_dds", st.total_count_change)),
            use_default_callbacks=False)
        on_input = self.guarded(self._on_input)
        self.direct = DirectSubscription(node, TYPES[spec.msgtype], INPUT_TOPIC,
                                         lambda raw: on_input([raw]), qos, on_batch=on_input,
                                         event_callbacks=events)
        # the input's thread takes the hub messages before each step (_take_hub), so rclpy's
        # executor must not wake for them: a wake-up per message cost the open-loop node
        # ~33 % of a core and its p99 1.8-2.8 -> 28-33 ms (docs/performance.md); its QoS
        # events are served with the input's. rclpy requires a callback; none runs here.
        self.hub_sub = node.create_subscription(
            TYPES[hub_spec.msgtype], HUB_TOPIC, lambda _raw: None, qos, raw=True,
            callback_group=ServedHere())
        self.direct.serve_events_of(self.hub_sub)
        if self.threaded_input:
            self._thread = threading.Thread(target=self.direct.spin, name="flywheel-input", daemon=True)
            self._thread.start()
        for t in self.timers:
            t.reset()
        return self.session

    def deactivate(self) -> Path | None:
        """Input stopped (its thread joined, then destroyed), what it had received taken and
        stepped, the recording finalised; timers paused. The bag's folder, if any. Idempotent."""
        if self.direct is not None:
            self.direct.stop()
            if self._thread is not None:  # never under the lock: the input callback takes it
                self._thread.join()
                self._thread = None
            with self.lock:  # received by DDS, not yet taken: not lost at a stop either
                while self.session is not None and (raw := self.direct.take()) is not None:
                    self.session.receive(raw)
            self.direct.destroy()
            self.node.destroy_subscription(self.direct.sub)
            self.direct = None
        if self.hub_sub is not None:
            with self.lock:  # the hub messages DDS holds: recorded and used, not lost
                if self.session is not None:
                    self._take_hub(self.session)
            self.node.destroy_subscription(self.hub_sub)
            self.hub_sub = None
        for t in self.timers:
            t.cancel()
        with self.lock:
            if self.session is not None and self.settings is not None:
                # the last input and the rows not yet detected: out now, recorded and
                # shown to the taps alike
                self._drain()
                self._detect_now(self.session)
            session, self.session = self.session, None
            if session is not None and self.foxglove is not None:
                session.taps.remove(self.foxglove.tap)
            if session is None or self.settings is None:
                return None
            closed = session.close(self._publish, provenance(
                self.settings.params, {"input_counts": session.input_counts}))
        if closed is not None:
            self.node.get_logger().info(f"recording closed: {closed}")
        return closed

    def cleanup(self) -> None:
        """Everything ``configure`` created destroyed (after ``deactivate``). Idempotent."""
        self.deactivate()
        node = self.node
        for t in self.timers:
            node.destroy_timer(t)
        for pub in [*self.pubs.values(), self.diag_pub, self.event_pub, self.res_pub, self.orders_pub,
                    self.unc_pub]:
            if pub is None:
                continue
            if self.lifecycle:
                node.destroy_lifecycle_publisher(pub)  # type: ignore[attr-defined]
            else:
                node.destroy_publisher(pub)
        self.timers, self.pubs, self.diag_pub, self.event_pub, self.res_pub = [], {}, None, None, None
        self.orders_pub = self.unc_pub = None
        self._matched, self._matches_due = [], 0.0
        if self.reset_srv is not None:
            node.destroy_service(self.reset_srv)
            self.reset_srv = None
        if self.foxglove is not None:  # its threads stop and join here
            self.foxglove.close()
            self.foxglove = None
        recorder.discard_spare()
        self.settings = None

    # --- callbacks --------------------------------------------------------------------------
    def guarded(self, callback: Callable[..., None]) -> Callable[..., None]:
        """A callback that holds the node's lock, and logs and counts an unexpected error
        instead of ending the node."""

        def run(*args: object) -> None:
            with self.lock:
                try:
                    callback(*args)
                except Exception as exc:  # the node must outlive a bug met by one message
                    if self.session is None:
                        self.node.get_logger().error(f"internal error in {callback.__name__}: {exc!r}")
                        return
                    self.session.skipped["internal_errors"] += 1
                    self.session.warn("internal", f"internal error in {callback.__name__}: {exc!r}",
                                      error=True)

        return run

    def _count(self, reason: str, n: int) -> None:
        if self.session is not None:
            self.session.count(reason, n)

    def _log(self, text: str, error: bool) -> None:
        if error:  # two call sites: rclpy refuses one site logging at two severities
            self.node.get_logger().error(text)
        else:
            self.node.get_logger().warning(text)

    def _on_input(self, raws: list[bytes]) -> None:
        """What one wake-up of the input found: single samples while the node keeps up,
        more when it has fallen behind; one step serves them all."""
        session, s = self.session, self.settings
        if session is None or s is None:
            return  # deactivated between the take and the lock: nobody wants it
        for raw in raws:
            session.receive(raw)
        if s.input_driven and s.batch_period_s == 0:
            self._drain()

    def _take_hub(self, session: LiveSession, most: int = 1000) -> None:
        """The hub messages DDS holds, taken on the input's thread before the flywheel
        samples step, at each tick and at the stop. Served by the executor, on another
        thread and one message per wake-up, the hub input fell behind a busy input (the
        observer only predicted 76 % of the samples at load 9, measured), and each wake-up
        cost CPU; the executor leaves it alone since (``ServedHere``)."""
        sub = self.hub_sub
        if sub is None:
            return
        for _ in range(most):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
            if taken is None:
                return
            session.receive_hub(taken[0])

    def _uncertainty_name(self, s: Settings) -> str:
        return self.node.resolve_topic_name(UNCERTAINTY_TOPIC[0]) if s.observer else ""

    def _drain(self) -> None:
        if self.session is not None and self.settings is not None:
            self._take_hub(self.session)
            self._publish_events(self.session.drain(self._publish, step=self.settings.input_driven))
            self._publish_orders()

    def _on_tick(self) -> None:
        if self.session is None or self.settings is None:
            return
        self._take_hub(self.session)
        events = self.session.tick(self._publish, 1.0 / self.settings.rate_hz,
                                   float(self._p("stale_after_s")), self.last_tick)
        self.last_tick = time.monotonic()
        self._publish_events(events)
        self._publish_orders()

    def _publish(self, msgs: OutputMessages) -> None:
        # lazy publishing: a volatile topic without subscribers would drop the message
        # anyway, and each publish costs 5-40 us here (more right after idle)
        for name, pub in self._subscribed():
            for data in msgs.messages(name):
                pub.publish(data)

    def _subscribed(self) -> list[tuple[str, Any]]:
        """The output topics that have subscribers, read at most every ``MATCHES_S``."""
        now = time.monotonic()
        if now >= self._matches_due:
            self._matches_due = now + MATCHES_S
            self._matched = [(n, p) for n, p in self.pubs.items() if p.get_subscription_count()]
        return self._matched

    def _detect_now(self, session: LiveSession) -> None:
        """The detectors on the rows not yet detected (under ``DETECT_EVERY_S``), their
        events and order tracks published."""
        self._publish_events(session.detect())
        self._publish_orders()

    def _publish_orders(self) -> None:
        """The order tracks of the last step (the session recorded and tapped them)."""
        assert self.session is not None
        msgs, self.session.order_messages = self.session.order_messages, []
        if msgs and self.orders_pub.get_subscription_count():
            for data in msgs:
                self.orders_pub.publish(data)

    def _publish_events(self, events: list[Event]) -> None:
        assert self.session is not None
        for ev in events:
            data = ev.to_json()
            st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.node.get_name()}: {ev.kind}",
                                  message=ev.message, hardware_id="driveline")
            st.values = [KeyValue(key=k, value=_fmt(v, ".6g")) for k, v in data.items()]
            self.event_pub.publish(st)
            self.session.emit(EVENTS[0], self.node.get_clock().now().nanoseconds, serialize_message(st))
            self.node.get_logger().info(f"{ev.kind}: " + ", ".join(f"{k}={_fmt(v, '.4g')}"
                                                                   for k, v in data.items()))

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """~/reset_metrics: windows, since-start values, episodes and levels cleared. While
        the node is not active (managed node) there is nothing to clear: success false."""
        with self.lock:
            if self.session is None:
                response.success = False
                response.message = "not active: no metrics to reset"
                return response
            self.session.monitor.reset_metrics()
        response.success = True
        response.message = "metrics windows and episode state cleared"
        self.node.get_logger().info("metrics reset (~/reset_metrics)")
        return response

    def _on_diagnostics(self) -> None:
        session = self.session
        if session is None:
            return
        self._check_input_type(session)
        self._detect_now(session)  # a stream that stopped: the status after its last rows
        s = session.monitor.status()
        values = {**s.values, **session.report(), **(self.foxglove.report() if self.foxglove else {})}
        level, message = s.level, s.message
        if alarm := session.recording_alarm():  # the recording's trouble, said plainly
            level, message = max(level, alarm[0]), f"{alarm[1]}; {message}"
        st = DiagnosticStatus(level=bytes([level]), name=f"{self.node.get_name()}: estimator",
                              message=message, hardware_id="driveline")
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        now = self.node.get_clock().now()
        arr.header.stamp = now.to_msg()
        self.diag_pub.publish(arr)
        session.emit(DIAGNOSTICS[0], now.nanoseconds, serialize_message(arr))
        if level != STALE and level > 0:
            session.warn("status", message, every_s=10.0)

    def _check_input_type(self, session: LiveSession) -> None:
        if self.direct is None:
            return
        want = session.spec.msgtype
        topic = self.direct.topic_name
        wrong = [i for i in self.node.get_publishers_info_by_topic(topic) if i.topic_type != want]
        if wrong:
            session.skipped["wrong_type"] = len(wrong)
            session.warn("wrong_type_publisher", f"{len(wrong)} publisher(s) on {topic} of type "
                         f"{wrong[0].topic_type}, expected {want}: ignored", 10.0, error=True)

    # --- parameters and recording -----------------------------------------------------------
    def thresholds(self, changes: dict[str, Any]) -> Thresholds:
        return Thresholds(**{k: float(changes.get(k, self._p(k))) for k in P.THRESHOLDS})

    def on_set(self, params: list[Parameter], structural_fixed: bool = True) -> SetParametersResult:
        """Validate a set request and apply what applies at run time. ``structural_fixed``
        refuses the read-only ones (the managed node: while configured)."""
        with self.lock:
            changes = {p.name: p.value for p in params}
            for name, value in changes.items():
                if why := P.check(name, value):
                    return SetParametersResult(successful=False, reason=why)
                spec = P.SPECS.get(name)
                if structural_fixed and spec is not None and spec.read_only:
                    return SetParametersResult(successful=False, reason=(
                        f"{name} is fixed while the node is configured: deactivate and clean up "
                        "first"))
            if any(k in P.THRESHOLDS for k in changes):
                try:
                    th = self.thresholds(changes)
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                if self.session is not None:
                    self.session.monitor.thresholds = th
            if "flywheel_joint" in changes and self.session is not None:  # from the next message on
                spec_in = self.session.spec
                self.session.spec = InputSpec(spec_in.float64, spec_in.scale, str(changes["flywheel_joint"]))
            if "hub_joint" in changes and self.session is not None:
                hub = self.session.hub_spec
                self.session.hub_spec = InputSpec(hub.float64, hub.scale, str(changes["hub_joint"]))
            return SetParametersResult(successful=True)

    def _output_names(self) -> dict[str, str]:
        return {n: self.node.resolve_topic_name(n) for n, _ in OUTPUT_TOPICS}

    def _emitted_names(self) -> dict[str, str]:
        return {e.topic: self.node.resolve_topic_name(e.topic) for e in EMITTED}

    def _foxglove(self, input_type: str) -> FoxgloveBridge | None:
        """The Foxglove server on ``foxglove_port`` (0: none), fed by the session's tap."""
        port = int(self._p("foxglove_port"))
        if port == 0:
            return None
        node = self.node
        outputs = [(node.resolve_topic_name(n), t) for n, t in OUTPUT_TOPICS]
        topics = [(node.resolve_topic_name(INPUT_TOPIC), input_type), *outputs,
                  *((node.resolve_topic_name(e.topic), e.type) for e in EMITTED),
                  (node.resolve_topic_name(HUB_TOPIC), InputSpec(
                      float64=self._p("hub_input_type") == "float64").msgtype),
                  (node.resolve_topic_name(RESIDUALS_TOPIC[0]), RESIDUALS_TOPIC[1])]
        if self._p("estimator_mode") == "observer":
            topics.append((node.resolve_topic_name(UNCERTAINTY_TOPIC[0]), UNCERTAINTY_TOPIC[1]))
        bridge = FoxgloveBridge(FoxgloveSpec(port, str(self._p("foxglove_host")), node.get_name()),
                                topics)
        node.get_logger().info(f"foxglove server on {bridge.url} (no authentication)")
        return bridge

    def _recording(self, s: Settings, qos: QoSProfile) -> RecordingSpec | None:
        if not s.record_dir:
            return None
        node = self.node
        names = self._output_names()
        custom = provenance(s.params, {"node": node.get_fully_qualified_name()})
        best_effort = qos.reliability == qos_profile_sensor_data.reliability
        custom["powertrain_sim.metrics_window_s"] = str(s.metrics_window_s)
        custom["powertrain_sim.mode"] = s.estimator_mode.replace("_", "-")  # as estimate's
        if s.observer:
            custom["powertrain_sim.observer"] = json.dumps(
                {**asdict(ObserverConfig()), "hub_max_age_s": s.hub_max_age_s}, sort_keys=True)
        p = self._p
        return RecordingSpec(
            Path(s.record_dir), node.resolve_topic_name(INPUT_TOPIC), best_effort, names, custom,
            self._emitted_names(), hub_topic=node.resolve_topic_name(HUB_TOPIC),
            hub_best_effort=best_effort, residual_topic=node.resolve_topic_name(RESIDUALS_TOPIC[0]),
            uncertainty_topic=self._uncertainty_name(s),
            output_qos=SENSOR_DATA if p("output_qos") == "sensor_data" else RELIABLE,
            max_bytes=int(p("max_bag_size")), max_duration_s=float(p("max_bag_duration")),
            compression="" if p("record_compression") == "none" else "zstd",
            min_free_bytes=int(p("record_min_free_mb") * 1e6))


def clock_ns(node: Node) -> Callable[[], int]:
    """The node's clock (ROS time: simulated under use_sim_time) in int ns, read as
    ``Clock.now`` reads it without building a ``Time`` (the input path reads it two or three
    times a sample; ``now().nanoseconds`` cost ~10 us a read here)."""
    handle = node.get_clock().handle

    def now() -> int:
        with handle:
            return int(handle.get_now().nanoseconds)

    return now


def _publish_rows(pub: Any, rows: np.ndarray) -> None:
    """Each row of an (m, size) uint8 array as one message, where someone subscribes."""
    if pub is not None and pub.get_subscription_count():
        for row in rows:
            pub.publish(row.tobytes())


def declare_parameters(node: Node, strict: bool, read_only: bool = True) -> dict[str, str]:
    """Declare every parameter of ``P.SPECS`` on ``node``, checking the values given at start
    (-p, --params-file) here: one clear line, not rclpy's exception. ``strict``: the first
    bad value raises ValueError; else bad values are declared at their default and returned
    by name with the reason (the managed node refuses to configure while any stands).
    ``read_only``: the structural parameters are read-only (plain node)."""
    node.add_pre_set_parameters_callback(P.coerce_all)  # integers for doubles, at any time
    bad: dict[str, str] = {}
    overrides = node._parameter_overrides
    for name, spec in P.SPECS.items():
        given = overrides.get(name)
        if given is not None:
            value = P.coerce(name, given.value)
            if why := P.check(name, value):
                if strict:
                    raise ValueError(why)
                bad[name] = why
                del overrides[name]
            else:
                overrides[name] = Parameter(name, value=value)
        node.declare_parameter(name, spec.default, P.descriptor(name, spec, read_only))
    return bad


def resolve_config(path: str) -> Path:
    """A relative config path: against the working directory, else the package's bundled
    config (``config/truck_4dof.yaml`` or ``truck_4dof.yaml`` alike, as in a checkout)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    bundled = config_path(p.name if p.parent == Path("config") else str(p))
    return bundled if bundled.exists() else p  # else the loader's error names the path given


def _fmt(value: float | int | str, spec: str) -> str:
    return value if isinstance(value, str) else format(value, spec)
