"""Motion-capture input: the Vicon stream as the ground station sees it (pure, no rclpy)."""
