"""Wire protocols between the ground station and the vehicle (pure, no sockets, no rclpy).

`vicon`: Vicon Tracker UDP object stream; `dsm`: Spektrum DSM2/DSMX serial frames; `rc`:
attitude/thrust command <-> stick channels; `mavlink`: the MAVLink messages we exchange.
"""
