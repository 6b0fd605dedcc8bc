"""The simulator: PyBullet multirotor with its onboard flight controller and camera, the
corridor joined to the MOCA room, the Vicon system, and the radio receivers (no rclpy here;
`uav_corridor.ros.sim_node` is the node). See docs/sim.md."""
