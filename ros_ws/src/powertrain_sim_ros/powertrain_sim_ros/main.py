"""Entry points for ``ros2 run powertrain_sim_ros driveline_estimator``,
``... driveline_estimator_managed`` (the lifecycle node) and ``... replay``."""

import sys


def main() -> int:
    from powertrain_sim.ros.node import main as node_main

    return node_main(sys.argv)


def managed() -> int:
    from powertrain_sim.ros.managed import main as node_main

    return node_main(sys.argv)


def replay() -> int:
    from powertrain_sim.cli import main as cli_main

    return cli_main(["replay", *sys.argv[1:]])
