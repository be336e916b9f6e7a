"""The ROS 2 shell: the node, replay and the demo. The only package that imports rclpy."""
