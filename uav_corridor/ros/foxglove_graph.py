"""foxglove_bridge added to a graph (`./run demo --foxglove`), and how to connect to it."""

from __future__ import annotations

import dataclasses

from uav_corridor.graph.spec import GraphSpec, NodeEntry
from uav_corridor.util.net import free_port
from uav_corridor.util.paths import config_dir, config_file

NAME = "foxglove_bridge"
DEFAULT_PORT = 8765


def layout_file() -> str:
    return str(config_dir() / "foxglove" / "corridor_demo.json")


def with_foxglove_bridge(spec: GraphSpec, port: int = DEFAULT_PORT,
                         free_ports: bool = False, corridor_length_m: float = 0.0
                         ) -> tuple[GraphSpec, int]:
    """`spec` plus a foxglove_bridge node (its own process, not required: the flight goes on
    without it) checking the demo layout's topics; returns it and the port it serves."""
    if free_ports:
        port = free_port()
    params: dict[str, object] = {"port": port, "layout": layout_file()}
    if corridor_length_m > 0:
        params["corridor"] = {"length_m": corridor_length_m}
    # the graph's shared corridor file first, as the loader gives every node of the file
    entry = NodeEntry(NAME, NAME, params_files=(config_file("corridor.yaml"),
                                                config_file(f"{NAME}.yaml")),
                      parameters=params, required=False)
    return dataclasses.replace(spec, nodes=(*spec.nodes, entry)), port


def how_to_connect(port: int) -> str:
    return (f"Foxglove live view: in Foxglove, Open connection > Foxglove WebSocket > "
            f"ws://127.0.0.1:{port}, then Layouts > Import from file > {layout_file()}")
