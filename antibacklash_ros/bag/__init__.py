"""Bag tools: record, replay and compare rosbag2 bags of the twin with ``rosbags``.

Nothing here needs a ROS installation except :mod:`antibacklash_ros.bag.record`,
which uses rclpy. The physics lives in :mod:`antibacklash_ros.model`; this layer
only reads commands, schedules them on the simulator and writes its outputs.
"""

from __future__ import annotations

from antibacklash_ros.bag.errors import BagError

__all__ = ['BagError']
