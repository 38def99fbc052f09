"""ROS 2 adapters shared by the nodes (these modules import rclpy; the rest of the package does not)."""
