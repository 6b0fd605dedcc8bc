"""Fault injection outside the nodes under test (docs/reliability.md, "Faults in flight").

Faults on the wire: a UDP fault proxy for the Vicon and radio links (`udp_proxy`, run in a
process of its own by `proxy_process`) and an MJPEG relay for the video link
(`mjpeg_relay`), following timed `schedule`s; `script` times them on mission phases in sim
time; `scenarios` are issue 10's flights, `flight` flies one, `evidence` reads its bag and
`outcomes` checks the expected outcome. `uav-corridor faults` is the command.
"""
