"""The ground station and the vehicle as two hosts: network namespaces joined by a veth pair.

The vehicle host (10.77.0.2) runs sim_node; the ground-station host (10.77.0.1) runs
mocap_bridge, camera_node and two radio_bridges (DSM2 and MAVLink), configured by parameters
only: peer addresses, bind addresses, allow-lists. DDS discovers across the link with
ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (+ ROS_STATIC_PEERS), and Fast DDS is held to UDPv4
(FASTDDS_BUILTIN_TRANSPORTS) as between two real machines (the namespaces share /dev/shm,
which would otherwise carry the data). A probe in the ground-station namespace records what
arrives there. Each wire protocol must work across the link:

- Vicon UDP: sim (vehicle) -> mocap_bridge (ground station) -> /mocap/uav/pose;
- video link: sim's MJPEG server -> camera_node -> /camera/image_raw;
- radio: radio_bridge DSM2 frames and MAVLink -> the sim's receivers (its diagnostics), and
  the vehicle's HEARTBEAT back to the MAVLink bridge (link "connected");
- DDS: /sim/ground_truth and the sim's /diagnostics cross from the vehicle host.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from uav_corridor.util.netns import Host, TwoHosts, unavailable_reason

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

PROBE = Path(__file__).with_name("probe.py")
DSM2_PORT, MAVLINK_PORT, VICON_PORT, VIDEO_PORT = 15000, 14560, 51001, 8090
#: wall-clock budget for every process to start and every link to carry traffic
SETTLE_S = 150.0


def ros_env(peer: Host) -> dict[str, str]:
    """What a real host of the lab sets (docs/hosts.md)."""
    return {"ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"],
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": peer.address,
            "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "RCUTILS_LOGGING_BUFFERED_STREAM": "1",
            "PYTHONUNBUFFERED": "1"}


class Lab:
    """The two hosts with their nodes, and what the ground-station probe saw."""

    def __init__(self, hosts: TwoHosts, workdir: Path) -> None:
        self.hosts, self.workdir = hosts, workdir
        self.gs, self.vehicle = hosts.a, hosts.b
        self.logs: dict[str, Path] = {}
        self.observed: dict[str, Any] = {}

    def start(self, host: Host, executable: str, name: str, parameters: dict[str, Any]
              ) -> None:
        params = self.workdir / f"{name}.yaml"
        params.write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}))
        peer = self.vehicle if host is self.gs else self.gs
        self.logs[name] = self.workdir / f"{name}.log"
        self.hosts.popen(host, [sys.executable, "-m", "uav_corridor", "run", executable,
                                "--ros-args", "-r", f"__node:={name}", "--params-file",
                                str(params)], self.logs[name], ros_env(peer))

    def start_probe(self, seconds: float, fly: bool = False) -> Path:
        out = self.workdir / "probe.json"
        self.logs["probe"] = self.workdir / "probe.log"
        self.hosts.popen(self.gs, [sys.executable, str(PROBE), str(out), str(seconds),
                                   *(["fly"] if fly else [])],
                         self.logs["probe"], ros_env(self.vehicle))
        return out

    def wait(self, out: Path, done: Any, timeout_s: float) -> None:
        """Read the probe's JSON until `done(observed)` or the wall-clock deadline."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not done(self.observed):
            time.sleep(1.0)
            if out.exists():
                self.observed = json.loads(out.read_text())

    def describe(self) -> str:
        tails = []
        for name, path in self.logs.items():
            text = path.read_text(errors="replace") if path.exists() else ""
            tails.append(f"--- {name}\n" + "\n".join(text.splitlines()[-12:]))
        return (f"observed: {json.dumps(self.observed, indent=1)[:4000]}\n"
                f"{self.hosts.addresses(self.gs)}{self.hosts.addresses(self.vehicle)}"
                + "\n".join(tails))


def diagnostics(observed: dict[str, Any], node: str) -> dict[str, Any]:
    return observed.get("diagnostics", {}).get(node, {})


def every_link_works(observed: dict[str, Any]) -> bool:
    counts = observed.get("counts", {})
    sim = diagnostics(observed, "sim_node")
    return (counts.get("mocap/uav/pose", 0) >= 50 and counts.get("camera/image_raw", 0) >= 5
            and counts.get("sim/ground_truth", 0) >= 50
            and int(sim.get("dsm2 frames", 0)) > 0 and int(sim.get("mavlink messages", 0)) > 0
            and diagnostics(observed, "radio_mavlink").get("link") == "connected"
            and {"sim_node", "mocap_bridge", "camera_node", "radio_dsm2"}
            <= set(observed.get("diagnostics", {})))


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    reason = unavailable_reason()
    if reason is not None:
        pytest.skip(f"the two-host test needs network namespaces: {reason}")
    with TwoHosts() as hosts:
        lab = Lab(hosts, tmp_path_factory.mktemp("hosts"))
        gs, veh = lab.gs.address, lab.vehicle.address
        lab.start(lab.vehicle, "sim_node", "sim_node", {
            "real_time_factor": 1.0,
            "vicon": {"host": gs, "port": VICON_PORT},
            "radio": {"bind_address": veh, "dsm2_port": DSM2_PORT,
                      "mavlink_port": MAVLINK_PORT, "allowed_senders": [gs]},
            "camera": {"enabled": True, "video_host": veh, "video_port": VIDEO_PORT}})
        lab.start(lab.gs, "mocap_bridge", "mocap_bridge", {
            "bind_address": gs, "port": VICON_PORT, "stream": {"allowed_senders": [veh]}})
        lab.start(lab.gs, "camera_node", "camera_node", {
            "source": f"http://{veh}:{VIDEO_PORT}/stream.mjpg"})
        lab.start(lab.gs, "radio_bridge", "radio_dsm2", {
            "protocol": "dsm2", "dsm2_host": veh, "dsm2_port": DSM2_PORT})
        lab.start(lab.gs, "radio_bridge", "radio_mavlink", {
            "protocol": "mavlink", "mavlink_url": f"udpout:{veh}:{MAVLINK_PORT}"})
        lab.wait(lab.start_probe(SETTLE_S + 30.0), every_link_works, SETTLE_S)
        yield lab


def test_vicon_stream_reaches_mocap_bridge_across_the_link(lab: Lab) -> None:
    mocap = diagnostics(lab.observed, "mocap_bridge")
    assert lab.observed.get("counts", {}).get("mocap/uav/pose", 0) >= 50, lab.describe()
    assert int(mocap.get("frames", 0)) > 0 and int(mocap.get("rejected_sender", 0)) == 0, \
        lab.describe()


def test_video_link_reaches_camera_node_across_the_link(lab: Lab) -> None:
    assert lab.observed.get("counts", {}).get("camera/image_raw", 0) >= 5, lab.describe()


def test_dsm2_frames_reach_the_vehicle_across_the_link(lab: Lab) -> None:
    sim = diagnostics(lab.observed, "sim_node")
    assert int(sim.get("dsm2 frames", 0)) > 0, lab.describe()
    assert int(sim.get("dsm2 rejected_sender", 0)) == 0, lab.describe()


def test_mavlink_reaches_the_vehicle_and_its_heartbeat_comes_back(lab: Lab) -> None:
    sim = diagnostics(lab.observed, "sim_node")
    assert int(sim.get("mavlink messages", 0)) > 0, lab.describe()
    assert int(sim.get("mavlink rejected_sender", 0)) == 0, lab.describe()
    assert diagnostics(lab.observed, "radio_mavlink").get("link") == "connected", \
        lab.describe()


def test_dds_topics_cross_the_link(lab: Lab) -> None:
    counts = lab.observed.get("counts", {})
    assert counts.get("sim/ground_truth", 0) >= 50, lab.describe()
    assert {"sim_node", "mocap_bridge", "camera_node", "radio_dsm2"} <= set(
        lab.observed.get("diagnostics", {})), lab.describe()


# --- a short hover with the closed loop split across the two hosts ---------------------------

#: simulated seconds per wall second: five node processes and the renderer share 2 cores
FLIGHT_RTF = 0.5
#: stale-odometry / silent-command thresholds: DDS over the veth and a loaded machine add
#: scheduling stalls; the failsafes themselves are tested elsewhere (test_position_controller)
FLIGHT_STALE_S = 0.3
TAKEOFF_HEIGHT_M = 1.0


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    reason = unavailable_reason()
    if reason is not None:
        pytest.skip(f"the two-host flight needs network namespaces: {reason}")
    with TwoHosts(subnet_prefix="10.77.1") as hosts:
        lab = Lab(hosts, tmp_path_factory.mktemp("flight"))
        gs, veh = lab.gs.address, lab.vehicle.address
        sim_time = {"use_sim_time": True}
        lab.start(lab.vehicle, "sim_node", "sim_node", {
            **sim_time, "real_time_factor": FLIGHT_RTF, "platform": "micro_quad",
            "vicon": {"host": gs, "port": VICON_PORT},
            "radio": {"bind_address": veh, "dsm2_port": DSM2_PORT, "allowed_senders": [gs]},
            "camera": {"enabled": False}})
        lab.start(lab.gs, "mocap_bridge", "mocap_bridge", {
            **sim_time, "bind_address": gs, "port": VICON_PORT,
            "stream": {"allowed_senders": [veh]}})
        lab.start(lab.gs, "velocity_observer", "velocity_observer", sim_time)
        lab.start(lab.gs, "position_controller", "position_controller", {
            **sim_time, "platform": "micro_quad",
            "mission": {"takeoff_height_m": TAKEOFF_HEIGHT_M},
            "failsafe": {"odometry_timeout_s": FLIGHT_STALE_S}})
        lab.start(lab.gs, "radio_bridge", "radio_bridge", {
            **sim_time, "protocol": "dsm2", "dsm2_host": veh, "dsm2_port": DSM2_PORT,
            "limits": {"command_timeout_s": FLIGHT_STALE_S}})
        out = lab.start_probe(400.0, fly=True)
        lab.wait(out, lambda o: (o.get("flight") or {}).get("step") == "done", 240.0)
        yield lab


def test_short_hover_across_the_link(flight: Lab) -> None:
    report = flight.observed.get("flight") or {}
    hover = report.get("hover") or []
    assert report.get("step") == "done", flight.describe()
    assert len(hover) > 50, flight.describe()
    points = np.array(hover)[:, 1:]
    target = np.array([0.0, 0.0, TAKEOFF_HEIGHT_M])  # straight above the start (0, 0, 0)
    rms_m = float(np.sqrt(np.mean(np.sum((points - target) ** 2, axis=1))))
    print(f"hover across the link: RMS {rms_m * 100:.2f} cm over {len(hover)} samples; "
          f"phases {[p for _, p in report['phases']]}")
    assert rms_m <= 0.05, flight.describe()
    phases = [p for _, p in report["phases"]]
    assert "failsafe" not in phases, flight.describe()
    assert phases[-1] == "disarmed" and "landing" in phases, flight.describe()
