"""The corridor mission: its flight log, the metrics and the flight report (pure, no rclpy)."""
