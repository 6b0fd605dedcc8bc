# The corridor's geometry, given to every node of a graph (key /**), so that the simulator,
# the observer, the controller and the vision agree on where the corridor is.
# Corridor frame: x along it from the entrance, y left, z up, origin on the centre line at
# mid-height at the entrance (uav_corridor/common/corridor.py).
/**:
  ros__parameters:
    corridor:            # sim_node, position_controller
      origin_m: [4.0, 0.0, 1.25]
      yaw_rad: 0.0
      length_m: 12.0
      width_m: 2.0
      height_m: 2.5
    vision:              # velocity_observer (vision fusion)
      corridor:
        origin_m: [4.0, 0.0, 1.25]
        yaw_rad: 0.0
        length_m: 12.0
        width_m: 2.0
        height_m: 2.5
    estimator:           # vanishing_point_node, corridor_pose_node (metric y, z)
      corridor_width_m: 2.0
      corridor_height_m: 2.5
