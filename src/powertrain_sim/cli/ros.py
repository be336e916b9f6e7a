"""node, replay, demo: the ROS 2 side (rclpy is imported by these commands only)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import interrupt
from ..resources import bundled_bag
from ._common import PROG, given, non_negative, param_default, positive


def cmd_replay(args: argparse.Namespace) -> None:
    from ..ros.replay import ReplayOptions, parse_remap
    from ..ros.replay import main as replay_main

    opts = ReplayOptions(clock=args.clock, loop=args.loop, reliable=args.reliable,
                         topics=tuple(args.topics or ()),
                         remap=parse_remap(args.remap or ()),
                         **given(args, rate="rate", start_offset_s="start_offset",
                                 wait_for_subscribers_s="wait_for_subscribers"))
    n = replay_main(args.bag, opts, args.ros_args)
    print(f"{args.bag}: {n} messages published")
    interrupt.check()  # stopped by a signal: say so and exit 128 + signal


def cmd_node(args: argparse.Namespace) -> None:
    if args.help:
        from ..ros.parameters import help_text

        print(f"usage: {PROG} node [-h] [--managed] [--ros-args ...]\n\nthe live ROS 2 node "
              f"driveline_estimator (see docs/node.md)\n\n  --managed   a lifecycle (managed) node: "
              f"starts unconfigured, driven through\n              <node>/change_state\n\n{help_text()}")
        return
    if args.managed:
        from ..ros.managed import main as node_main
    else:
        from ..ros.node import main as node_main
    code = node_main(["powertrain-sim", *args.ros_args])
    if code:
        raise SystemExit(code)


def cmd_demo(args: argparse.Namespace) -> None:
    from ..ros.demo import DemoError, run_demo

    try:
        run_demo(out_dir=args.out, bag=args.bag, **given(args, rate="rate"))
    except DemoError as exc:
        print(f"{PROG}: error: demo: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("node", help="the live ROS 2 node driveline_estimator (--ros-args ...)",
                       add_help=False)
    p.add_argument("-h", "--help", action="store_true", help="the node's parameters")
    p.add_argument("--managed", action="store_true",
                   help="a lifecycle (managed) node, driven through <node>/change_state")
    p.set_defaults(func=cmd_node)

    p = sub.add_parser("replay", help="publish a bag with its recorded timing, like ros2 bag play")
    p.add_argument("bag", type=Path)
    replay = ("ros.replay", "ReplayOptions")
    p.add_argument("--rate", type=positive, default=param_default(*replay, "rate"),
                   help="playback speed factor (default %(default)s)")
    p.add_argument("--clock", action="store_true", help="publish /clock with the bag time")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--reliable", action="store_true",
                   help="publish best-effort topics reliable: a reliable subscriber then gets "
                        "every sample (best-effort ones still match)")
    p.add_argument("--start-offset", type=non_negative,
                   default=param_default(*replay, "start_offset_s"),
                   help="skip the first S seconds (default %(default)s)")
    p.add_argument("--topics", nargs="+", help="only these topics")
    p.add_argument("--remap", nargs="+", metavar="OLD:=NEW", help="publish OLD as NEW")
    p.add_argument("--wait-for-subscribers", type=non_negative,
                   default=param_default(*replay, "wait_for_subscribers_s"),
                   help="wait up to S seconds for every topic to have a subscriber "
                        "(default %(default)s)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("demo", help="the main job: node + replay of bags/startup_demo over DDS")
    p.add_argument("--bag", type=Path, default=bundled_bag("startup_demo"),
                   help="the bag to replay (default: the bundled start-up bag)")
    p.add_argument("--out", type=Path, default=Path("bags/recordings"),
                   help="a new folder driveline_<time> is made in it (default %(default)s, "
                        "under the working directory)")
    p.add_argument("--rate", type=positive, default=param_default("ros.demo", "run_demo", "rate"),
                   help="replay speed factor (default %(default)s)")
    p.set_defaults(func=cmd_demo)
