"""ROS 2 glue (rclpy). Imported only by the nodes: the core never imports this package."""
