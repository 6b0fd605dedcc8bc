"""The ROS 2 layer: nodes (one module each), QoS profiles, parameters, conversions.

Only modules in this sub-package import rclpy or message types.
"""
