"""The node's parameters: declared with descriptions and ranges, validated on change.

SI units (REP-103); rpm only where the name says so. Structural parameters are read-only
(they shape the model and the topics); thresholds can be changed at run time and are
validated as a whole before they reach the monitor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.parameter import Parameter

from ..params import DEFAULT_CONFIG


@dataclass(frozen=True)
class Spec:
    default: Any
    description: str
    read_only: bool = False
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None


SPECS: dict[str, Spec] = {
    "config": Spec(str(DEFAULT_CONFIG), "vehicle parameter YAML (config/truck_4dof.yaml)", True),
    "model": Spec("4dof", "driveline model", True, choices=("4dof", "2dof")),
    "estimator_mode": Spec("open_loop", "open_loop: the model driven by the flywheel speed; "
                           "observer: an ensemble Kalman filter that also fuses the measured hub "
                           "speed (clutch_hub/joint_states) and publishes driveline/uncertainty "
                           "(4dof model only; docs/node.md)", True,
                           choices=("open_loop", "observer")),
    "hub_max_age_s": Spec(0.005, "observer: a flywheel sample is corrected with the latest hub "
                          "sample stamped at most this much before it, else only predicted (s)",
                          True, (0.0, 1.0)),
    "mode": Spec("input-driven", "input-driven: each sample advances the model to its stamp; "
                 "fixed-rate: a wall-clock timer at rate_hz steps with the latest input held",
                 True, choices=("input-driven", "fixed-rate")),
    "rate_hz": Spec(1000.0, "fixed-rate mode: step and publish rate (Hz)", True, (1.0, 10000.0)),
    "input_type": Spec("joint_state", "flywheel/joint_states as sensor_msgs/JointState, or "
                       "std_msgs/Float64 (stamped by arrival)", True,
                       choices=("joint_state", "float64")),
    "input_units": Spec("rad_s", "units of a Float64 input", True, choices=("rad_s", "rpm")),
    "input_qos": Spec("sensor_data", "QoS of the input subscription", True,
                      choices=("sensor_data", "reliable")),
    "flywheel_joint": Spec("flywheel", "joint name of the flywheel in the JointState input"),
    "hub_input_type": Spec("joint_state", "clutch_hub/joint_states (optional measured clutch-hub "
                           "speed) as sensor_msgs/JointState, or std_msgs/Float64 (stamped by "
                           "arrival)", True, choices=("joint_state", "float64")),
    "hub_input_units": Spec("rad_s", "units of a Float64 hub input", True, choices=("rad_s", "rpm")),
    "hub_joint": Spec("clutch_hub_joint", "joint name of the clutch hub in its JointState input"),
    "residual_window_s": Spec(0.2, "window of the running rms of the hub speed residual "
                              "(driveline/residuals) (s)", True, (0.001, 60.0)),
    "residual_warn_rad_s": Spec(10.0, "WARN when the windowed rms of the hub speed residual "
                                "(measured - estimated) exceeds this (rad/s): a model or sensor "
                                "fault", False, (0.0, 1e5)),
    "output_filter": Spec("mean", "published states: mean over the substeps of each output "
                          "interval (anti-aliased) or instantaneous", True, choices=("mean", "none")),
    "max_speed_rpm": Spec(10000.0, "input gate: faster samples are rejected (rpm)", True,
                          (1.0, 1e5)),
    "max_gap_s": Spec(0.05, "input gate: longer gaps re-initialise the model (s)", True,
                      (1e-4, 60.0)),
    "pp_warn_rpm": Spec(400.0, "WARN above this windowed dtheta01 peak-to-peak (rpm); left "
                        "below 90 % of it", False, (0.0, 1e5)),
    "pp_error_rpm": Spec(800.0, "ERROR above this windowed dtheta01 peak-to-peak (rpm); left "
                         "below 90 % of it", False, (0.0, 1e5)),
    "rattle_warn_pct": Spec(30.0, "WARN above this windowed rattle metric (%), left below 90 % "
                            "of it; also the rattle episodes' threshold", False, (0.0, 1e3)),
    "rattle_error_pct": Spec(60.0, "ERROR above this windowed rattle metric (%); left below 90 % "
                             "of it", False, (0.0, 1e3)),
    "metrics_window_s": Spec(1.5, "sliding window of the published metrics and the levels (s)",
                             True, (1e-3, 3600.0)),
    "episode_min_s": Spec(0.5, "a rattle episode: windowed rattle above rattle_warn_pct for at "
                          "least this long (s)", True, (0.0, 3600.0)),
    "orders_rate_hz": Spec(15.0, "order tracks on driveline/orders about this often (Hz, the "
                           "nearest whole number of STFT hops); 0: order tracking off", True,
                           (0.0, 100.0)),
    "stale_after_s": Spec(1.0, "STALE when no input arrived for this long (s)", False, (0.01, 3600.0)),
    "event_window_s": Spec(1.5, "start-up event window after leaving rest (s)", True, (0.1, 60.0)),
    "batch_period_s": Spec(0.0, "input-driven mode: 0 steps on arrival, together with any "
                           "samples queued behind it; > 0 steps what was received every this often "
                           "(s), in one block (same output either way)", True, (0.0, 1.0)),
    "diagnostics_period_s": Spec(1.0, "period of /diagnostics (s)", True, (0.05, 60.0)),
    "record_dir": Spec("bags/recordings", "record input and outputs to a new bag in this folder "
                       "(empty: no recording)", True),
    "max_bag_size": Spec(0.0, "split the recording into files of about this size (bytes; "
                         "0: no limit), as ros2 bag record --max-bag-size", True, (0.0, 1e15)),
    "max_bag_duration": Spec(0.0, "split the recording into files of this log-time span (s; "
                             "0: no limit), as ros2 bag record --max-bag-duration", True, (0.0, 1e9)),
    "record_compression": Spec("none", "MCAP chunk compression of the recording", True,
                               choices=("none", "zstd")),
    "record_min_free_mb": Spec(200.0, "stop the recording cleanly when the disk has less free "
                               "space than this (MB; WARN below twice it)", True, (0.0, 1e9)),
    "output_qos": Spec("reliable", "QoS of the high-rate outputs: reliable (depth 10) or "
                       "sensor_data (best effort, depth 5; REP-2003)", True,
                       choices=("reliable", "sensor_data")),
    "foxglove_port": Spec(0, "serve a Foxglove WebSocket (live view, no ROS on the viewer's side) "
                          "on this TCP port; 0: off. The protocol has no authentication", True,
                          (0, 65535)),
    "foxglove_host": Spec("127.0.0.1", "address the Foxglove server binds to (0.0.0.0: every "
                          "interface; prefer an SSH tunnel, see docs/node.md)", True),
}

THRESHOLDS = ("pp_warn_rpm", "pp_error_rpm", "rattle_warn_pct", "rattle_error_pct", "stale_after_s",
              "residual_warn_rad_s")


def descriptor(name: str, spec: Spec, read_only: bool = True) -> ParameterDescriptor:
    """The parameter's descriptor; ``read_only=False`` leaves every parameter writable (the
    managed node fixes the structural ones itself, while it is configured)."""
    d = ParameterDescriptor(name=name, read_only=spec.read_only and read_only)
    text = spec.description
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    d.description = text
    if isinstance(spec.default, float):
        d.type = ParameterType.PARAMETER_DOUBLE
        if spec.range:
            d.floating_point_range = [FloatingPointRange(from_value=spec.range[0],
                                                         to_value=spec.range[1], step=0.0)]
    elif isinstance(spec.default, int):
        d.type = ParameterType.PARAMETER_INTEGER
        if spec.range:
            d.integer_range = [IntegerRange(from_value=int(spec.range[0]),
                                            to_value=int(spec.range[1]), step=1)]
    else:
        d.type = ParameterType.PARAMETER_STRING
    return d


def coerce(name: str, value: Any) -> Any:
    """An integer given for a double parameter (``-p pp_warn_rpm:=300``, ``300`` in a YAML
    params file) as that double; everything else as it is."""
    spec = SPECS.get(name)
    if (spec is not None and isinstance(spec.default, float) and isinstance(value, int)
            and not isinstance(value, bool)):
        return float(value)
    return value


def coerce_all(params: list[Parameter]) -> list[Parameter]:
    """``coerce`` over a set request: rclpy's pre-set hook, before its type check."""
    return [Parameter(p.name, value=v) if (v := coerce(p.name, p.value)) is not p.value else p
            for p in params]


def check(name: str, value: Any) -> str | None:
    """Why a value is invalid, or None."""
    spec = SPECS.get(name)
    if spec is None:
        return None
    kind = type(spec.default)
    if not isinstance(value, kind) or isinstance(value, bool):
        want = {float: "a number", int: "an integer"}.get(kind, "a string")
        return f"{name} must be {want}, got {value!r}"
    if spec.choices and value not in spec.choices:
        return f"{name} must be one of {spec.choices}, got {value!r}"
    if spec.range and not (spec.range[0] <= float(value) <= spec.range[1]):
        return f"{name} must lie in [{spec.range[0]:g}, {spec.range[1]:g}], got {value!r}"
    return None


def help_text() -> str:
    """Every parameter with its default, for ``node --help``."""
    lines = ["parameters (-p NAME:=VALUE or --params-file FILE; * = read-only after start):"]
    for name, spec in SPECS.items():
        d = descriptor(name, spec)
        lines.append(f"  {name}{'*' if spec.read_only else ''} = {spec.default!r}: {d.description}")
    return "\n".join(lines)
