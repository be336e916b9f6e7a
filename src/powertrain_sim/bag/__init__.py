"""rosbag2 bags: writing (MCAP, Jazzy metadata v9), reading (MCAP and sqlite3, v5-v9,
through rosbags), summary and recovery. Needs no rclpy."""

from .errors import BagError, SchemaError, UnfinalisedBagError
from .metadata import RELIABLE, SENSOR_DATA, Qos
from .reader import HUB_JOINT, HUB_TOPIC, FlywheelInput, bag_summary, open_bag, read_flywheel, read_hub
from .recover import RecoveryReport, recover
from .writer import BagWriter, Topic, WriteBatch

__all__ = [
    "HUB_JOINT",
    "HUB_TOPIC",
    "RELIABLE",
    "SENSOR_DATA",
    "BagError",
    "BagWriter",
    "FlywheelInput",
    "Qos",
    "RecoveryReport",
    "SchemaError",
    "Topic",
    "UnfinalisedBagError",
    "WriteBatch",
    "bag_summary",
    "open_bag",
    "read_flywheel",
    "read_hub",
    "recover",
]
