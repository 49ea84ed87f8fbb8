"""What runs on the robot: the configuration tree and the stack (estimator, navigator, executor) that the ROS
navigator node and the simulator both drive."""
