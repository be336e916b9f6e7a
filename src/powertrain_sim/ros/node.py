"""driveline_estimator: the live node. Wiring only; the logic is ``live.LiveSession``.

Subscribes ``flywheel/joint_states`` (or a Float64), hands each message to the session,
publishes the topics of ``outputs`` (CDR bytes from the shared encoder), ``/diagnostics``,
``driveline/events`` and ``driveline/orders``; serves ``~/reset_metrics`` (std_srvs/Trigger).
The input is served on the main thread (``direct``), timers, services and /clock by
rclpy's executor on another: every callback holds one lock.
"""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Callable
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
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ..bag.cdr import decode_joint_velocity
from ..estimator import GateConfig
from ..live import STALE, InputSpec, LiveSession, Monitor, RecordingSpec, Thresholds
from ..live.monitor import Event
from ..live.session import DIAGNOSTICS, EVENTS, ORDERS
from ..offline import provenance
from ..outputs import OUTPUT_TOPICS, OutputMessages, encode_block
from ..params import DrivelineParams, load_params
from ..resources import config_path
from ..signals.inputs import RPM
from ..signals.orders import OrderTracker, clutch_band_hz, encode_columns
from . import parameters as P
from . import runtime
from .direct import DirectSubscription, spin_beside

NAME = "driveline_estimator"
# Start-up events are rare and wanted whole: reliable and latched (transient local, the last
# 10 kept), so that a subscriber that matches after the start-up, or asks with the same
# durability later, still gets them.
EVENTS_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TYPES = {"sensor_msgs/msg/JointState": JointState, "std_msgs/msg/Float64": Float64}


class DrivelineEstimator(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        self._declare_parameters()
        g = self._p
        self.params = load_params(_resolve(str(g("config"))))
        average = g("output_filter") == "mean"
        compile_kernels(self.params, str(g("model")), average)
        # The input is served on the main thread (``direct``), timers, services and QoS
        # events by rclpy's executor on another: every callback holds this lock.
        self._lock = threading.RLock()
        self.add_on_set_parameters_callback(self._on_set)
        # No QoS-event handlers on the publishers: each one is a waitable that rclpy's
        # executor rebuilds into its wait set at every wake-up (~0.5 ms each time here)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pubs = {name: self.create_publisher(TYPES[typ], name, 10, event_callbacks=quiet)
                     for name, typ in OUTPUT_TOPICS}
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10, event_callbacks=quiet)
        self.event_pub = self.create_publisher(DiagnosticStatus, "driveline/events", EVENTS_QOS,
                                               event_callbacks=quiet)
        self.orders_pub = self.create_publisher(JointState, ORDERS[0], 10, event_callbacks=quiet)
        # sensor-data QoS (best effort, volatile) with a deeper queue than its 5, so that a
        # burst (a chunk written to disk, a GC pause) does not drop samples on our side
        qos = QoSProfile(depth=1000)
        if g("input_qos") == "sensor_data":
            qos.reliability = qos_profile_sensor_data.reliability
            qos.durability = qos_profile_sensor_data.durability
        spec = InputSpec(float64=g("input_type") == "float64", joint=str(g("flywheel_joint")),
                         scale=RPM if g("input_units") == "rpm" else 1.0)
        input_topic = "flywheel/joint_states"
        events = SubscriptionEventCallbacks(
            incompatible_type=self._guarded(lambda _s: self.session.count("wrong_type", 1)),
            message_lost=self._guarded(lambda s: self.session.count("lost_in_dds", s.total_count_change)),
            use_default_callbacks=False)
        monitor = Monitor(self.params, self._thresholds({}), model=str(g("model")), average=average,
                          gate=GateConfig(max_speed=g("max_speed_rpm") * RPM, max_gap=g("max_gap_s")),
                          event_window_s=g("event_window_s"),
                          metrics_window_s=g("metrics_window_s"), episode_min_s=g("episode_min_s"),
                          orders_rate_hz=g("orders_rate_hz"))
        self.session = LiveSession(monitor, spec, lambda: self.get_clock().now().nanoseconds,
                                   time.monotonic, self._log, self._recording(input_topic, qos))
        self.sub = DirectSubscription(self, TYPES[spec.msgtype], input_topic,
                                      self._guarded(self._on_input), qos, event_callbacks=events)
        # Timers run on the steady clock: with use_sim_time a ROS-clock timer would follow
        # /clock (stop with the replay, jump with it); batching, HIL ticks and ~1 Hz
        # diagnostics are wall-clock duties. Stamps still come from the node's clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(g("diagnostics_period_s"), self._guarded(self._on_diagnostics), clock=steady)
        self.create_service(Trigger, "~/reset_metrics", self._on_reset)
        self.input_driven = g("mode") == "input-driven"
        self.batch_period = float(g("batch_period_s"))  # read per message: kept
        self.period = 1.0 / float(g("rate_hz"))
        self.last_tick: float | None = None
        if self.input_driven and self.batch_period > 0:
            self.create_timer(self.batch_period, self._guarded(self._drain), clock=steady)
        if not self.input_driven:
            self.create_timer(self.period, self._guarded(self._on_tick), clock=steady)
        # rclpy's first log call costs tens of ms (then ~1.4 ms each): pay it here, not in
        # the middle of a stream
        self.get_logger().info(f"ready: {g('mode')}, input {self.sub.topic_name}, model {g('model')}")

    def _declare_parameters(self) -> None:
        self.add_pre_set_parameters_callback(P.coerce_all)  # integers for doubles, at any time
        for name, spec in P.SPECS.items():
            given = self._parameter_overrides.get(name)  # -p and --params-file, checked here:
            if given is not None:  # one clear line, not rclpy's exception
                value = P.coerce(name, given.value)
                if why := P.check(name, value):
                    raise ValueError(why)
                self._parameter_overrides[name] = Parameter(name, value=value)
            self.declare_parameter(name, spec.default, P.descriptor(name, spec))

    def _guarded(self, callback: Callable[..., None]) -> Callable[..., None]:
        """A callback that holds the node's lock, and logs and counts an unexpected error
        instead of ending the node."""

        def run(*args: object) -> None:
            with self._lock:
                try:
                    callback(*args)
                except Exception as exc:  # the node must outlive a bug met by one message
                    self.session.skipped["internal_errors"] += 1
                    self.session.warn("internal", f"internal error in {callback.__name__}: {exc!r}",
                                      error=True)

        return run

    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _log(self, text: str, error: bool) -> None:
        if error:  # two call sites: rclpy refuses one site logging at two severities
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)

    # --- input, stepping, publishing --------------------------------------------------------
    def _on_input(self, raw: bytes) -> None:
        self.session.receive(raw)
        if self.input_driven and self.batch_period == 0:
            # take what else is queued already, so that one step serves them all: single
            # samples while the node keeps up, larger batches when it has fallen behind
            while (more := self.sub.take()) is not None:
                self.session.receive(more)
            self._drain()

    def _drain(self) -> None:
        self._publish_events(self.session.drain(self._publish, step=self.input_driven))
        self._publish_orders()

    def _publish_orders(self) -> None:
        msgs, self.session.order_messages = self.session.order_messages, []
        if msgs and self.orders_pub.get_subscription_count():
            for data in msgs:
                self.orders_pub.publish(data)

    def _on_tick(self) -> None:
        events = self.session.tick(self._publish, self.period, float(self._p("stale_after_s")),
                                   self.last_tick)
        self.last_tick = time.monotonic()
        self._publish_events(events)
        self._publish_orders()

    def _publish(self, msgs: OutputMessages) -> None:
        for name, pub in self.pubs.items():
            # lazy publishing: a volatile topic without subscribers would drop the message
            # anyway, and each publish costs 5-40 us here (more right after idle)
            if pub.get_subscription_count():
                for data in msgs.messages(name):
                    pub.publish(data)

    def _publish_events(self, events: list[Event]) -> None:
        for ev in events:
            data = ev.to_json()
            st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.get_name()}: {ev.kind}",
                                  message=ev.message, hardware_id="driveline")
            st.values = [KeyValue(key=k, value=_fmt(v, ".6g")) for k, v in data.items()]
            self.event_pub.publish(st)
            self.session.emit(EVENTS[0], self.get_clock().now().nanoseconds, serialize_message(st))
            self.get_logger().info(f"{ev.kind}: " + ", ".join(f"{k}={_fmt(v, '.4g')}"
                                                              for k, v in data.items()))

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """~/reset_metrics: windows, since-start values, episodes and levels cleared."""
        with self._lock:
            self.session.monitor.reset_metrics()
        response.success = True
        response.message = "metrics windows and episode state cleared"
        self.get_logger().info("metrics reset (~/reset_metrics)")
        return response

    def _on_diagnostics(self) -> None:
        self._check_input_type()
        s = self.session.monitor.status()
        st = DiagnosticStatus(level=bytes([s.level]), name=f"{self.get_name()}: estimator",
                              message=s.message, hardware_id="driveline")
        st.values = [KeyValue(key=k, value=v) for k, v in {**s.values, **self.session.report()}.items()]
        arr = DiagnosticArray(status=[st])
        now = self.get_clock().now()
        arr.header.stamp = now.to_msg()
        self.diag_pub.publish(arr)
        self.session.emit(DIAGNOSTICS[0], now.nanoseconds, serialize_message(arr))
        if s.level != STALE and s.level > 0:
            self.session.warn("status", s.message, every_s=10.0)

    def _check_input_type(self) -> None:
        want = self.session.spec.msgtype
        topic = self.sub.topic_name
        wrong = [i for i in self.get_publishers_info_by_topic(topic) if i.topic_type != want]
        if wrong:
            self.session.skipped["wrong_type"] = len(wrong)
            self.session.warn("wrong_type_publisher", f"{len(wrong)} publisher(s) on {topic} of type "
                              f"{wrong[0].topic_type}, expected {want}: ignored", 10.0, error=True)

    # --- parameters and recording -----------------------------------------------------------
    def _thresholds(self, changes: dict[str, Any]) -> Thresholds:
        return Thresholds(**{k: float(changes.get(k, self._p(k))) for k in P.THRESHOLDS})

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        with self._lock:
            changes = {p.name: p.value for p in params}
            for name, value in changes.items():
                if why := P.check(name, value):
                    return SetParametersResult(successful=False, reason=why)
            if any(k in P.THRESHOLDS for k in changes):
                try:
                    self.session.monitor.thresholds = self._thresholds(changes)
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            if "flywheel_joint" in changes:  # applies from the next message on
                self.session.spec = InputSpec(self.session.spec.float64, self.session.spec.scale,
                                              str(changes["flywheel_joint"]))
            return SetParametersResult(successful=True)

    def _recording(self, input_topic: str, qos: QoSProfile) -> RecordingSpec | None:
        folder = str(self._p("record_dir"))
        if not folder:
            return None
        names = {n: self.resolve_topic_name(n) for n, _ in OUTPUT_TOPICS}
        custom = provenance(self.params, {"node": self.get_fully_qualified_name()})
        best_effort = qos.reliability == qos_profile_sensor_data.reliability
        custom["powertrain_sim.metrics_window_s"] = str(self._p("metrics_window_s"))
        return RecordingSpec(Path(folder), self.resolve_topic_name(input_topic), best_effort, names,
                             custom, self.resolve_topic_name(EVENTS[0]),
                             self.resolve_topic_name(ORDERS[0]))

    def close(self) -> None:
        """Step what is pending, then finalise the recording (input counts included)."""
        closed = self.session.close(self._publish, provenance(
            self.params, {"input_counts": self.session.input_counts}))
        if closed is not None:
            self.get_logger().info(f"recording closed: {closed}")


def _fmt(value: float | int | str, spec: str) -> str:
    return value if isinstance(value, str) else format(value, spec)


def _resolve(path: str) -> Path:
    """A relative config path: against the working directory, else the package's bundled
    config (``config/truck_4dof.yaml`` or ``truck_4dof.yaml`` alike, as in a checkout)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    bundled = config_path(p.name if p.parent == Path("config") else str(p))
    return bundled if bundled.exists() else p  # else the loader's error names the path given


def compile_kernels(params: DrivelineParams, model: str = "4dof", average: bool = True) -> None:
    """Compile (or load from the cache) every kernel of the stream before the first sample
    arrives, for the array layouts the stream uses: a block, then a single sample."""
    monitor = Monitor(params, model=model, average=average)
    for ns, w in (([0, 1_000_000], [0.0, 1.0]), ([2_000_000], [1.0])):
        block, _ = monitor.push_ns(np.array(ns, dtype=np.int64), np.array(w))
        msgs = encode_block(block, params)
        decode_joint_velocity(msgs.messages("driveline/clutch"), "clutch_damper")
    # the order tracker's grid filling, its first columns (FFT, scipy's window) and their
    # encoding: else paid at the first column of the stream
    tracker = OrderTracker(clutch_band_hz(params))
    t = np.arange(300) * 1e-3
    encode_columns(tracker.update(t, np.sin(t), np.full(300, 80.0)), 0)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``powertrain-sim node [--ros-args ...]`` and ``ros2 run``.

    SIGINT and SIGTERM end the spin within ``direct.POLL_S``, whatever the node was doing;
    then the executor thread is joined, the recording finalised, the node destroyed."""
    try:
        runtime.init(args)
    except Exception as exc:  # rclpy reports bad --ros-args as RCLError
        print(f"{NAME}: error: {str(exc).splitlines()[0]}")
        return 2
    node = None
    try:
        node = DrivelineEstimator()
        gc.collect()
        gc.freeze()  # start-up objects out of the collector's way: fewer long pauses later
        spin_beside(node, node.sub)
    except ValueError as exc:
        print(f"{NAME}: error: {exc}")
        return 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        runtime.shutdown()
    return 0
