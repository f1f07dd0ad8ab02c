"""The ROS 2 node of the digital twin (``twin_node``) and its ROS-free helpers."""
