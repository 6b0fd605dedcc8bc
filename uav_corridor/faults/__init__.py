"""Fault injection outside the nodes under test: faults on the wire (a UDP fault proxy for the
Vicon and radio links, an MJPEG relay for the video link), timed scripts of faults, the
scenarios of issue 10 and the harness that flies them (docs/reliability.md, "Faults in
flight")."""
