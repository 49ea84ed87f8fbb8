"""Hardware profiles: the camera (resolution, field of view, rate, blur, latency), the fitted detection model of
the project's reader on it, and the wheel odometry's drift. Shipped as package data, one YAML (or JSON) file
each; the simulator, the benchmarks, the estimators and the ROS nodes all read the same files."""
