"""antibacklash_ros: a ROS 2 digital twin of a three-pinion, one-rack antibacklash mechanism."""

__version__ = '0.1.0'
