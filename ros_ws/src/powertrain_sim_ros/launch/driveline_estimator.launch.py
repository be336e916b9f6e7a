"""Launch driveline_estimator on a full ROS 2 install (``ros2 launch``).

    ros2 launch powertrain_sim_ros driveline_estimator.launch.py \\
        [params_file:=FILE] [namespace:=NS] [flywheel_topic:=TOPIC] [remaps:="OLD:=NEW ..."] \\
        [use_sim_time:=true] [managed:=true [autostart:=true]] [foxglove_port:=PORT]

``managed:=true`` starts the lifecycle node (``driveline_estimator_managed``), unconfigured
unless ``autostart:=true`` (configure, then activate, as launch events); a bench
orchestrator drives it through ``<node>/change_state``. ``foxglove_port`` is passed as
the node's parameter only when given. ``launch`` and ``launch_ros`` are imported when the
description is generated, so that ``node_options`` can be tested without them.
"""

from __future__ import annotations

import os

PACKAGE = "powertrain_sim_ros"
NAME = "driveline_estimator"
INPUT = "flywheel/joint_states"
ARGUMENTS = {  # name: (default, description)
    "params_file": ("", "node parameters YAML (default: the package's config/driveline_estimator.yaml)"),
    "namespace": ("", "namespace of the node and its topics"),
    "flywheel_topic": ("", f"remap the input {INPUT} to this topic"),
    "remaps": ("", "more remaps, space-separated OLD:=NEW pairs"),
    "use_sim_time": ("false", "the node's clock from /clock"),
    "managed": ("false", "true: the lifecycle (managed) node"),
    "autostart": ("false", "managed:=true only: configure and activate at launch"),
    "foxglove_port": ("", "Foxglove WebSocket port, passed as parameter foxglove_port when given"),
}


def _true(text: str) -> bool:
    return text.strip().lower() in ("true", "1", "yes", "on")


def node_options(args: dict[str, str], share: str) -> dict:
    """The Node / LifecycleNode keyword arguments for the launch arguments ``args`` (text,
    as launch gives them); ``share`` is the package's share directory. ValueError on a bad
    argument, naming it."""
    get = {k: args.get(k, d) for k, (d, _) in ARGUMENTS.items()}
    params: list = [get["params_file"] or os.path.join(share, "config", "driveline_estimator.yaml")]
    extra: dict = {}
    if _true(get["use_sim_time"]):
        extra["use_sim_time"] = True
    if get["foxglove_port"].strip():
        try:
            port = int(get["foxglove_port"])
        except ValueError:
            raise ValueError(f"foxglove_port must be an integer, got {get['foxglove_port']!r}") from None
        if not 0 <= port <= 65535:
            raise ValueError(f"foxglove_port must lie in [0, 65535], got {port}")
        extra["foxglove_port"] = port
    if extra:
        params.append(extra)
    remaps = []
    if get["flywheel_topic"].strip():
        remaps.append((INPUT, get["flywheel_topic"].strip()))
    for pair in get["remaps"].split():
        old, sep, new = pair.partition(":=")
        if not (sep and old and new):
            raise ValueError(f"remaps: {pair!r} is not OLD:=NEW")
        remaps.append((old, new))
    managed = _true(get["managed"])
    return {"package": PACKAGE, "name": NAME, "namespace": get["namespace"].strip(),
            "executable": f"{NAME}_managed" if managed else NAME, "parameters": params,
            "remappings": remaps, "output": "screen"}


def generate_launch_description():
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
    from launch.events import matches_action
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import LifecycleNode, Node
    from launch_ros.event_handlers import OnStateTransition
    from launch_ros.events.lifecycle import ChangeState
    from lifecycle_msgs.msg import Transition

    def launch_node(context, *_a, **_k):
        args = {k: LaunchConfiguration(k).perform(context) for k in ARGUMENTS}
        opts = node_options(args, get_package_share_directory(PACKAGE))
        if opts["executable"] == NAME:
            return [Node(**opts)]
        node = LifecycleNode(**opts)
        if not _true(args["autostart"]):
            return [node]

        def change(transition: int) -> EmitEvent:
            return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                               transition_id=transition))

        # once, after the first configure: a bench's later deactivate stays deactivated
        activate = RegisterEventHandler(OnStateTransition(
            target_lifecycle_node=node, start_state="configuring", goal_state="inactive",
            entities=[change(Transition.TRANSITION_ACTIVATE)], handle_once=True))
        return [node, activate, change(Transition.TRANSITION_CONFIGURE)]

    declared = [DeclareLaunchArgument(k, default_value=d, description=text)
                for k, (d, text) in ARGUMENTS.items()]
    return LaunchDescription([*declared, OpaqueFunction(function=launch_node)])
