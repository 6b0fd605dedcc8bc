"""The fault scenarios of issue 10, grouped into as few flights as their outcomes allow.

Each scenario is one closed-loop flight (fast mode, short corridor): a script of steps
(`faults.script`), the restart policies it needs, when the flight ends, and the outcome it
expects in words (the checks are in `faults.outcomes`, the measured figures in
docs/reliability.md "Faults in flight").

- `ride_through` (DSM2): faults the graph must fly through, the mission completing within
  the acceptance figures: 20 % random loss on the Vicon and radio links for the whole
  flight, a 0.3 s Vicon blackout in the first hover, vanishing_point_node killed (SIGKILL)
  in the first hover and restarted (`restart: on-failure`), a 2 s camera freeze, 2 s of
  black frames and 2 s of a corridor-less view in the corridor.
- `mocap_lost` (DSM2): a 3 s Vicon blackout in the first hover: the controller's
  stale-odometry failsafe (level hold, then an open-loop descent) until odometry returns in
  the air and the mission carries on; in the corridor mocap_bridge killed and restarted
  (`restart: on-failure`): the controller rides the restart out (or fails safe and flies
  on); later the Vicon lost for good: the same failsafe down to the floor, disarmed after
  failsafe.disarm_after_s; no wall contact.
- `radio_lost` (DSM2): a burst of damaged (cut-short) frames (counted, no effect), then the
  link cut for 6 s: the vehicle's receiver failsafe (level descent, disarm on touchdown);
  the controller notices that the vehicle does not fly as commanded (finding R5) and stops
  commanding flight, the mission fails saying so; no wall contact; the vehicle stays
  disarmed when the link returns.
- `restarts` (DSM2, finding R10): position_controller and then radio_bridge SIGKILLed in
  the corridor and restarted: the controller comes up hovering where the vehicle is and the
  mission flies the corridor on; while radio_bridge restarts the vehicle's receiver
  failsafe descends; the mission completes, or the vehicle lands safely; never a disarm in
  the air.
- `arming_refused` (MAVLink, finding R4): the vehicle refuses the first three arm requests
  and 20 % of the radio datagrams are lost both ways: the bridge re-sends ARM_DISARM until
  the HEARTBEAT says armed, the climb starts only then, the mission completes.
- `camera_frozen` (DSM2, finding R8): the camera's picture stops changing for 4 s while its
  frames keep their timing (the relay's `repeat`): the vision reports "frozen", publishes
  no offsets while frozen, and the flight carries on on mocap.
- `vision_lost` (DSM2, issue 15): the vision-only flight (mocap in the room only); in the
  corridor the camera goes black for good: no position source is left. The observer
  predicts for its max_gap_s, then the controller's failsafe brakes the last velocity
  estimate as if it decayed to zero (failsafe.velocity_decay_s) at hover thrust for
  hold_s, then descends level and disarms on the floor after disarm_after_s.

Frames with flipped bytes are characterised by unit tests instead
(test/faults/test_radio_corruption.py): MAVLink's CRC rejects every one; a DSM2 frame has
no checksum, and about three quarters of them decode (docs/reliability.md, finding R3).
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_corridor.faults.script import Step

#: how a flight ends: "mission" (the mission node reports done or failed) or "landed" (the
#: vehicle rests disarmed on the floor, `settle_s` after the last scripted fault ended, or
#: `settle_s` after the mission ended)
ENDS = ("mission", "landed")


@dataclass(frozen=True)
class Scenario:
    name: str
    summary: str
    expected: str
    steps: tuple[Step, ...]
    restart: tuple[tuple[str, str], ...] = ()  # (node, policy) for the graph entries
    end: str = "mission"
    settle_s: float = 3.0
    corridor_length_m: float = 4.0
    hover_s: float = 3.0
    radio: str = "dsm2"  # radio_bridge protocol: dsm2 or mavlink
    seed: int = 0
    #: extra node parameters (node, dotted name, value), e.g. the sim's refusals
    parameters: tuple[tuple[str, str, object], ...] = ()
    #: the vision-only flight of issue 15 (`mission.demo.vision_only_parameters`): mocap in
    #: the room only, the corridor flown on the camera
    vision_only: bool = False

    def __post_init__(self) -> None:
        if self.end not in ENDS:
            raise ValueError(f"scenario {self.name}: end must be one of {ENDS}")

    @property
    def kills(self) -> tuple[Step, ...]:
        return tuple(s for s in self.steps if s.is_kill)


RIDE_THROUGH = Scenario(
    "ride_through",
    "20 % loss on the Vicon and DSM2 links all flight; Vicon blackout 0.3 s; vision node "
    "killed and restarted; camera freeze, black frames, corridor-less view 2 s each in the "
    "corridor",
    "the mission completes within the acceptance figures and without contact; the 0.3 s "
    "blackout costs at most a level-hold failsafe shorter than failsafe.hold_s after which "
    "the interrupted phase carries on; vision reports nothing during each camera fault "
    "(the controller flies on mocap alone) and resumes after it; the killed node is "
    "restarted, nothing else exits, and its offsets come back",
    (
        Step("vicon", "loss", probability=0.2, direction="forward"),
        Step("radio", "loss", probability=0.2, direction="forward"),
        Step("node:vanishing_point_node", "kill", phase="hover_start", after_s=0.3),
        Step("vicon", "blackout", phase="hover_start", after_s=1.2, duration_s=0.3),
        Step("camera", "freeze", phase="corridor", after_s=3.0, duration_s=2.0),
        Step("camera", "black", phase="corridor", after_s=7.0, duration_s=2.0),
        Step("camera", "blank", phase="corridor", after_s=11.0, duration_s=2.0),
    ),
    restart=(("vanishing_point_node", "on-failure"),),
)

MOCAP_LOST = Scenario(
    "mocap_lost",
    "Vicon blackout of 3 s in the first hover; mocap_bridge killed and restarted in the "
    "corridor; later the Vicon lost for good in the corridor",
    "each time the controller's failsafe: odometry stale after failsafe.odometry_timeout_s, "
    "level attitude at the learnt hover thrust for failsafe.hold_s, then a level open-loop "
    "descent at failsafe.descent_thrust_ratio; after the 3 s blackout odometry returns "
    "while the vehicle is still in the air (failsafe.recover: it hovers where it is) and "
    "the mission carries on into the corridor; mocap_bridge killed (restart: on-failure): "
    "the same failsafe while it restarts, then flight resumes (hover there, the mission "
    "follows the corridor again); lost for good, the vehicle descends to the "
    "corridor floor and is disarmed failsafe.disarm_after_s after the failsafe began; no "
    "wall or ceiling contact; the mission fails (disarmed after a failsafe)",
    (Step("vicon", "blackout", phase="hover_start", after_s=1.0, duration_s=3.0),
     Step("node:mocap_bridge", "kill", phase="corridor", after_s=3.0),
     Step("vicon", "blackout", phase="corridor", after_s=14.0)),
    restart=(("mocap_bridge", "on-failure"),),
    end="landed",
)

RADIO_LOST = Scenario(
    "radio_lost",
    "DSM2: a 1 s burst of damaged frames (cut short, as bytes lost on a serial line), then "
    "the radio link cut for 6 s, in the first hover",
    "damaged frames are counted by the sim's receiver (truncated) and change nothing: no "
    "receiver failsafe, no disarm, no jolt; with the link cut, the vehicle's receiver "
    "failsafe after fc.failsafe_timeout_s: level descent at fc.failsafe_descent_hover_ratio "
    "x hover thrust, disarmed on touchdown; the controller notices the vehicle does not fly "
    "as commanded (not_flying.*), stops commanding flight and disarms, the mission fails "
    "saying so; no wall or ceiling contact; when the link returns the vehicle stays "
    "disarmed",
    (Step("radio", "truncate", phase="hover_start", after_s=0.5, duration_s=1.0,
          probability=0.5, direction="forward"),
     Step("radio", "blackout", phase="hover_start", after_s=3.0, duration_s=6.0)),
    end="landed",
    hover_s=8.0,
)

RESTARTS = Scenario(
    "restarts",
    "position_controller SIGKILLed in the corridor and restarted; later radio_bridge "
    "SIGKILLed and restarted (restart: on-failure), an 8 m corridor",
    "the restarted controller commands nothing until fresh odometry, then hovers where the "
    "vehicle is (radio_bridge's failsafe frames, a level descent, meanwhile) and reports it; "
    "the mission flies the corridor on from there; the restarted radio_bridge sends nothing "
    "until its first command, the vehicle's receiver failsafe (fc.failsafe_timeout_s) "
    "descends meanwhile; the controller may stop the flight (not flying as commanded) and "
    "land it; the mission completes or the vehicle lands safely; never a disarm above 0.1 m; "
    "no wall or ceiling contact",
    (Step("node:position_controller", "kill", phase="corridor", after_s=2.0),
     Step("node:radio_bridge", "kill", phase="corridor", after_s=10.0)),
    restart=(("position_controller", "on-failure"), ("radio_bridge", "on-failure")),
    end="landed",
    corridor_length_m=8.0,
)

ARMING_REFUSED = Scenario(
    "arming_refused",
    "MAVLink: the vehicle refuses the first 3 arm requests (fc.refuse_arm_requests); 20 % "
    "of the radio datagrams lost both ways all flight",
    "radio_bridge re-sends ARM_DISARM (COMMAND_ACK TEMPORARILY_REJECTED, lost packets) "
    "until the vehicle's HEARTBEAT says armed, within arming.timeout_s; the controller "
    "waits at idle thrust and climbs only once vehicle/arming says armed; no takeoff abort; "
    "the mission completes",
    (Step("radio", "loss", probability=0.2),),
    radio="mavlink",
    parameters=(("sim_node", "fc.refuse_arm_requests", 3),),
)

CAMERA_FROZEN = Scenario(
    "camera_frozen",
    "the camera's picture frozen for 4 s in the corridor while its frames keep coming on "
    "time (the relay repeats the last good frame)",
    "vanishing_point_node reports the camera frozen (failure reason 'frozen') once "
    "frozen.max_unchanged_frames frames over frozen.min_unchanged_s were unchanged, and "
    "publishes nothing while frozen: no corridor offsets; the controller flies on mocap, "
    "stays in 'corridor'; offsets come back after the fault; the mission completes",
    (Step("camera", "repeat", phase="corridor", after_s=3.0, duration_s=4.0),),
    corridor_length_m=6.0,
)

VISION_LOST = Scenario(
    "vision_lost",
    "vision-only flight (mocap in the room only); in the corridor, beyond the capture "
    "volume, the camera's frames black for good",
    "the vision stops (no corridor pose, no visual odometry); the observer predicts for "
    "its max_gap_s, then no odometry: the controller's failsafe within "
    "failsafe.odometry_timeout_s, braking the last velocity estimate as if it decayed to "
    "zero (failsafe.velocity_decay_s) at hover thrust for failsafe.hold_s, the vehicle "
    "nearly stopped; then a level open-loop descent at failsafe.descent_thrust_ratio, "
    "landing in place; disarmed failsafe.disarm_after_s after the failsafe began, on the "
    "floor; no wall or ceiling contact; the mission fails",
    # 13 s into the corridor phase (flown from the room at 0.4 m/s): the vehicle 0.9 m into
    # the corridor, about 1.4 s on the vision alone (the capture volume ends 0.5 m inside)
    (Step("camera", "black", phase="corridor", after_s=13.0),),
    end="landed",
    settle_s=1.0,
    corridor_length_m=8.0,
    vision_only=True,
)

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (RIDE_THROUGH, MOCAP_LOST, RADIO_LOST,
                                                      RESTARTS, ARMING_REFUSED,
                                                      CAMERA_FROZEN, VISION_LOST)}
