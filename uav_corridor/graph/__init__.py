"""Graph files and the process runner behind `uav-corridor up` (what `ros2 launch` would do
on a full ROS install). Pure: processes and files only, no rclpy."""
