"""The demo's plan: which graph to start with which overrides, from the command's options.

Pure: it turns options into a GraphSpec (nodes, parameters) and says where the outputs go;
`uav_corridor.cli.demo_cmd` runs it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.graph.spec import GraphSpec, NodeEntry
from uav_corridor.util.net import free_port
from uav_corridor.util.paths import config_file

#: --vehicle -> (rotor arrangement, the seed's platform preset that has it by default)
VEHICLES = {"quad_plus": ("quad_plus", "micro_quad"), "quad_x": ("quad_x", "brushless_quad"),
            "hexa": ("hexa", "micro_hexa")}
#: whether the demo's sim waits for the ground station when not asked (issue 16)
LOCKSTEP_BY_DEFAULT = True
#: topics the bag leaves out: /clock (its times are in every header), ROS internals
BAG_EXCLUDE = r"^/(clock|rosout|parameter_events)$"


@dataclass(frozen=True)
class DemoOptions:
    vehicle: str = "quad_plus"
    platform: str = ""  # empty: the vehicle's default preset
    radio: str = "dsm2"
    speed_m_s: float = 0.4
    headless_fast: bool = False
    duration_s: float = 230.0  # wall-clock limit of the mission
    corridor_length_m: float = 0.0  # 0: the graph's corridor
    hover_s: float = 4.0
    free_ports: bool = False
    camera_rate_hz: float = 0.0  # 0: the sim's default
    vision_only: bool = False  # mocap only in the room, the corridor on the camera alone
    lockstep: bool | None = None  # None: LOCKSTEP_BY_DEFAULT (--headless-fast: always)


def _deep_update(params: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = params
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value


def corridor_of(spec: GraphSpec, length_m: float = 0.0) -> CorridorGeometry:
    """The corridor the graph flies in (from its shared corridor file), with a new length."""
    data = yaml.safe_load(config_file("corridor.yaml").read_text())
    c = dict(data["/**"]["ros__parameters"]["corridor"])
    if length_m > 0:
        c["length_m"] = length_m
    return CorridorGeometry(tuple(c["origin_m"]), c["yaw_rad"], c["length_m"], c["width_m"],
                            c["height_m"])


def platform_figures(name: str) -> dict[str, float]:
    from uav_corridor.common.platform import load_platform

    platform = load_platform(name)
    return {"mass_kg": platform.mass_kg, "max_thrust_n": platform.max_thrust_n,
            "max_thrust_accel_m_s2": platform.max_thrust_accel_m_s2}


def demo_graph(base: GraphSpec, options: DemoOptions, out_dir: Path) -> GraphSpec:
    """The corridor-flight graph with the demo's options applied to its nodes."""
    if options.vehicle not in VEHICLES:
        raise ValueError(f"unknown vehicle {options.vehicle!r} (one of {sorted(VEHICLES)})")
    frame, default_platform = VEHICLES[options.vehicle]
    platform = options.platform or default_platform
    figures = platform_figures(platform)
    corridor = corridor_of(base, options.corridor_length_m)
    sets: dict[str, dict[str, Any]] = {
        "sim_node": {"platform": platform, "frame": frame,
                     "real_time_factor": 0.0 if options.headless_fast else 1.0,
                     "corridor.length_m": corridor.length_m},
        "position_controller": {"platform": platform,
                                "mission.corridor_speed_m_s": options.speed_m_s,
                                "mission.takeoff_height_m": corridor.origin_m[2],
                                "corridor.length_m": corridor.length_m},
        "velocity_observer": {"command.max_thrust_accel_m_s2": figures["max_thrust_accel_m_s2"],
                              "vision.corridor.length_m": corridor.length_m},
        "radio_bridge": {"protocol": options.radio},
        "mission_node": {"plan.hover_start_s": options.hover_s,
                         "plan.hover_end_s": options.hover_s},
        "bag_recorder": {"output": str(out_dir / "flight"), "all_topics": True,
                         "exclude_regex": BAG_EXCLUDE},
    }
    lockstep = options.headless_fast or (LOCKSTEP_BY_DEFAULT if options.lockstep is None
                                         else options.lockstep)
    for node, values in timing_parameters(lockstep).items():
        sets.setdefault(node, {}).update(values)
    if options.vision_only:
        for node, values in vision_only_parameters(corridor).items():
            sets.setdefault(node, {}).update(values)
    if options.camera_rate_hz > 0:
        sets["sim_node"]["camera.rate_hz"] = options.camera_rate_hz
        sets["camera_node"] = {"rate_hz": options.camera_rate_hz}
    if options.free_ports:
        vicon, dsm2, mavlink, video = (free_port() for _ in range(4))
        sets["sim_node"].update({"vicon.port": vicon, "radio.dsm2_port": dsm2,
                                 "radio.mavlink_port": mavlink, "camera.video_port": video})
        sets["mocap_bridge"] = {"port": vicon}
        sets["radio_bridge"].update({"dsm2_port": dsm2,
                                     "mavlink_url": f"udpout:127.0.0.1:{mavlink}"})
        sets.setdefault("camera_node", {})["source"] = \
            f"http://127.0.0.1:{video}/stream.mjpg"
    spec = with_parameters(base, sets)
    if not options.vision_only:  # mocap everywhere: no visual odometry to run
        spec = dataclasses.replace(spec, nodes=tuple(
            n for n in spec.nodes if n.executable != "visual_odometry_node"))
    return spec


def timing_parameters(lockstep: bool) -> dict[str, dict[str, Any]]:
    """Free-running (the sim at real time, as hardware would be) or lockstep
    (--headless-fast, the fault flights, the soak: the sim waits for the ground station).
    Free-running, the radio bridge and the sim keep the wall clock (the radio's command
    timeout and MAVLink rate limit need real milliseconds, not /clock's 5 ms steps; the sim
    is the clock's source), MAVLink sends every command (the rate limit would drop the one
    a fresh pose brought), and the observer predicts through mocap drop-outs."""
    if lockstep:
        return {"sim_node": {"lockstep.enabled": True},
                "velocity_observer": {"predict_after_s": 0.0}}
    return {"sim_node": {"lockstep.enabled": False, "use_sim_time": False},
            "radio_bridge": {"use_sim_time": False, "mavlink_max_rate_hz": 1000.0},
            "velocity_observer": {"predict_after_s": 0.03}}


def vision_only_parameters(corridor: CorridorGeometry) -> dict[str, dict[str, Any]]:
    """The vision-only scenario (issue 15): the sim's Vicon covers the room only, the
    observer fuses the camera's corridor pose, the visual odometry runs."""
    return {
        # every frame rendered before the physics goes on: a loaded machine's renderer
        # otherwise falls behind the lockstep physics, and the camera misses seconds
        "sim_node": {"room.capture_volume": True, "camera.lockstep": True},
        "velocity_observer": {"vision.enabled": True, "vision.input": "odometry",
                              "vision.stamp_delay_s": 0.09, "vision.stamp_jitter_s": 0.06,
                              "command.attitude_lag_s": 0.15, "command.min_spacing_s": 0.01,
                              "gate_sigma": 5.0,
                              "max_gap_s": 1.5, "vision_lead_s": 0.3},
        "visual_odometry_node": {"corridor.length_m": corridor.length_m},
        # not_flying over 1.2 s instead of 0.6: the second difference of a vision height
        # (15 Hz, cm noise, a correction now and then) is 4 x less noisy, and a vehicle that
        # stops obeying (a deficit of about g) is still caught 0.3 s later than with mocap
        # (a loaded run's hexa flight was stopped as "did not fly as commanded" in the corridor)
        "position_controller": {"plan.shape": "offsets", "plan.vision_offsets": False,
                                "plan.transition_m": 2.0, "failsafe.velocity_decay_s": 0.4,
                                "not_flying.window_s": 1.2},
        "mission_node": {"plan.fly_back": True, "plan.hover_end_s": 3.0},
    }


def with_parameters(spec: GraphSpec, sets: dict[str, dict[str, Any]]) -> GraphSpec:
    """`spec` with dotted parameters (`{"sim_node": {"vicon.port": 1}}`) set per node name;
    ValueError for a node the graph lacks."""
    nodes = []
    for entry in spec.nodes:
        params = yaml.safe_load(yaml.safe_dump(entry.parameters)) or {}  # deep copy
        for dotted, value in sets.get(entry.name, {}).items():
            _deep_update(params, dotted, value)
        nodes.append(dataclasses.replace(entry, parameters=params))
    missing = set(sets) - {n.name for n in nodes}
    if missing:
        raise ValueError(f"graph {spec.name} lacks nodes {sorted(missing)}")
    return dataclasses.replace(spec, nodes=tuple(nodes))


def node_entry(spec: GraphSpec, name: str) -> NodeEntry:
    for entry in spec.nodes:
        if entry.name == name:
            return entry
    raise KeyError(name)
