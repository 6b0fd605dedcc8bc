"""Arming as the vehicle reports it, and the MAVLink arming handshake (finding R4).

`VehicleArming` is what radio_bridge tells the position controller about the vehicle's
arming (topic `vehicle/arming`, latched): DSM2 carries nothing back (`NO_FEEDBACK`: the
controller goes by its own arm state and its takeoff check); over MAVLink the vehicle's
HEARTBEAT says whether it is armed, and the controller climbs only once it says so.

`ArmingHandshake` decides when radio_bridge sends COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM:
once when the wanted state changes, then again while the HEARTBEAT disagrees -
`retry_s` after a send that no COMMAND_ACK accepted (none came, or the vehicle answered
TEMPORARILY_REJECTED / DENIED / FAILED), `confirm_s` after an accepted one whose HEARTBEAT
did not follow (a HEARTBEAT comes once a second) - for at most `timeout_s` after the
change, then it gives up and reports `REFUSED` until the wanted state changes again.
No mode changes are sent (the vehicle flies in the mode it is in), so there is no mode
handshake.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from uav_corridor.util.config import param

#: COMMAND_ACK results (MAV_RESULT) that mean "the vehicle took the request"
ACK_ACCEPTED = frozenset({0, 5})  # MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS


class VehicleArming(enum.Enum):
    NO_FEEDBACK = "no feedback"  # the link tells nothing (DSM2)
    UNKNOWN = "unknown"  # no vehicle HEARTBEAT (not yet, or the link is lost)
    DISARMED = "disarmed"
    ARMING = "arming"  # arm requested, the HEARTBEAT still says disarmed
    ARMED = "armed"
    DISARMING = "disarming"  # disarm requested, the HEARTBEAT still says armed
    REFUSED = "refused"  # the vehicle did not follow the request within timeout_s

    @classmethod
    def parse(cls, text: str) -> VehicleArming:
        """The enum of a `vehicle/arming` message (ValueError for anything else)."""
        return cls(text.strip())


@dataclass(frozen=True)
class ArmingConfig:
    retry_s: float = param(0.25, "re-send ARM_DISARM this long after a send that no "
                           "COMMAND_ACK accepted, while the vehicle's HEARTBEAT disagrees",
                           min=0.02, max=10.0, unit="s")
    confirm_s: float = param(1.5, "after an accepted COMMAND_ACK, wait this long for the "
                             "HEARTBEAT to agree before sending again (HEARTBEATs come at "
                             "about 1 Hz)", min=0.1, max=30.0, unit="s")
    timeout_s: float = param(5.0, "give up this long after the wanted arm state changed: "
                             "reported as 'refused' on vehicle/arming and /diagnostics",
                             min=0.5, max=120.0, unit="s")


class ArmingHandshake:
    """When to send ARM_DISARM, and what to report. Counters: `sends`, `retries`,
    `acks_accepted`, `acks_rejected`, `gave_up`."""

    def __init__(self, config: ArmingConfig | None = None) -> None:
        self.config = config or ArmingConfig()
        self.want: bool | None = None
        self._since_s = 0.0
        self._last_send_s: float | None = None
        self._accepted_s: float | None = None
        self._gave_up = False
        self.sends = self.retries = self.acks_accepted = self.acks_rejected = 0
        self.gave_up = 0

    def due(self, want_armed: bool, vehicle_armed: bool | None, now_s: float) -> bool:
        """Whether an ARM_DISARM(`want_armed`) should go out now (counted as sent if so).
        `vehicle_armed`: the HEARTBEAT's arm flag, None without a HEARTBEAT."""
        if want_armed != self.want:
            self.want, self._since_s = want_armed, now_s
            self._last_send_s = self._accepted_s = None
            self._gave_up = False
            if vehicle_armed == want_armed:
                return False
        elif vehicle_armed == want_armed or self._gave_up:
            return False
        elif now_s - self._since_s > self.config.timeout_s:
            self._gave_up = True
            self.gave_up += 1
            return False
        elif vehicle_armed is None and self._last_send_s is not None:
            return False  # nobody to confirm it: sent once on the change
        elif self._accepted_s is not None:
            if now_s - self._accepted_s < self.config.confirm_s:
                return False
        elif self._last_send_s is not None and \
                now_s - self._last_send_s < self.config.retry_s:
            return False
        if self._last_send_s is not None:
            self.retries += 1
        self.sends += 1
        self._last_send_s, self._accepted_s = now_s, None
        return True

    def on_ack(self, result: int, now_s: float) -> None:
        """A COMMAND_ACK of ARM_DISARM from the vehicle."""
        if result in ACK_ACCEPTED:
            self.acks_accepted += 1
            self._accepted_s = now_s
        else:
            self.acks_rejected += 1
            self._accepted_s = None

    def state(self, vehicle_armed: bool | None) -> VehicleArming:
        if vehicle_armed is None:
            return VehicleArming.UNKNOWN
        if self.want is None or self.want == vehicle_armed:
            return VehicleArming.ARMED if vehicle_armed else VehicleArming.DISARMED
        if self._gave_up:
            return VehicleArming.REFUSED
        return VehicleArming.ARMING if self.want else VehicleArming.DISARMING

    def figures(self) -> dict[str, str]:
        return {"arm sends": str(self.sends), "arm retries": str(self.retries),
                "arm acks accepted": str(self.acks_accepted),
                "arm acks rejected": str(self.acks_rejected), "arm gave up": str(self.gave_up)}
