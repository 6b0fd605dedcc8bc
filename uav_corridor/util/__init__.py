"""Small pure helpers shared by the core and the nodes: config fields, health counters."""
