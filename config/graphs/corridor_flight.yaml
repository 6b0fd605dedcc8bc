# The closed-loop corridor flight: the simulated vehicle and MOCA room (sim_node) behind the
# lab's wire protocols, and the ground station's nodes in three containers (one process, one
# executor, one /clock subscription each: ros/container.py): control, vision and station.
#   uav-corridor up corridor_flight          (./run demo adds the flight report)
#   uav-corridor up corridor_flight --no-containers    (every node its own process)
# Parameter files are looked up next to this file, then in config/.
graph: corridor_flight
use_sim_time: true
params_files: [corridor.yaml]
environment:
  RCUTILS_COLORIZED_OUTPUT: "0"
nodes:
  - node: sim_node
    params_files: [sim_node.yaml]
    parameters:
      platform: micro_quad
      start_position_m: [0.0, 0.0, 0.0]
      clock_rate_hz: 200.0     # every node handles each /clock message: not more than needed
      camera:
        rate_hz: 15.0          # two cores: the CPU renderer and the vision share them
      lockstep:
        enabled: true
        # the controller ticks on odometry (below), so the loop closes without /clock:
        # creep only as a last resort, and give a stalled ground station 2 s of wall time
        creep_real_time_factor: 0.05
        wall_timeout_s: 2.0
  - node: camera_node
    container: vision
    params_files: [camera_node.yaml]
    parameters:
      source: http://127.0.0.1:8090/stream.mjpg
      rate_hz: 15.0
  - node: vanishing_point_node
    container: vision
    params_files: [vanishing_point_node.yaml]
  - node: corridor_pose_node
    container: vision
    params_files: [corridor_pose_node.yaml]
  - node: visual_odometry_node   # the camera's distance along the corridor (vision-only flight)
    container: vision
    params_files: [visual_odometry_node.yaml]
  - node: mocap_bridge
    container: control
    params_files: [mocap_bridge.yaml]
    parameters:
      stream:
        # the sim's Vicon frame n is the pose at n / 100 s of sim time: stamp from the frame
        # number, not from this process's /clock, which lags when the machine is busy
        stamp_mode: frame_number
  - node: velocity_observer
    container: control
    params_files: [velocity_observer.yaml]
    parameters:
      # no drop-out predictions in lockstep: commands computed from a prediction carry its
      # stamp, so the sim would run on while a stalled mocap chain delivers old poses (whose
      # odometry the controller then finds stale); the lockstep waits for the chain instead
      predict_after_s: 0.0
  - node: position_controller
    container: control
    params_files: [position_controller.yaml]
    parameters:
      platform: micro_quad
      # a command for every new odometry (the 200 Hz timer keeps running): the loop
      # sim -> mocap -> observer -> controller -> radio closes without waiting for /clock
      tick_on_odometry: true
      mission:
        takeoff_height_m: 1.25
  - node: radio_bridge
    container: control
    params_files: [radio_bridge.yaml]
    parameters:
      protocol: dsm2
  - node: mission_node
    container: station
    params_files: [mission_node.yaml]
  - node: bag_recorder
    container: station
    params_files: [bag_recorder.yaml]
    required: false
    parameters:
      all_topics: true
      exclude_regex: ^/(clock|rosout|parameter_events)$
containers:
  # Vicon in -> radio out in one process: the poses, odometry and commands never leave it
  control: {restart: on-failure, max_restarts: 3}
  # the camera, both vision stages and the visual odometry: images stay in the process
  vision: {restart: on-failure, max_restarts: 3}
  # the mission and the recorder: everything recorded crosses to it once
  station: {restart: on-failure, max_restarts: 3}
