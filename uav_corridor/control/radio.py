"""The radio link's policy, protocol-independent: which channel values go out, and when.

Every frame is built from the latest finite command, turned into stick pulse widths by the
`StickMapping`, clamped to the endpoints and slew-rate limited per channel. Before the first
command nothing goes out (finding R10: a radio bridge restarted in flight must not disarm
the vehicle; the vehicle's own receiver failsafe covers the silence, `fc.failsafe_timeout_s`
after the last frame). Once commands flowed, whenever none arrived for `command_timeout_s`
the output is the failsafe:
- after a disarmed command: disarmed, throttle low, sticks centred;
- after an armed command (the ground station died in flight, or its controller restarts):
  level sticks and the arm switch kept on; for `failsafe_hold_s` the throttle the commands
  averaged over their last second (about the hover throttle: a controller restart is
  bridged at height), then `failsafe_descent_ratio` times it (a slow descent), until
  `failsafe_disarm_after_s` of silence; then disarmed.
  Cutting the motors in the air would drop the vehicle; holding the throttle would let it
  drift for ever. When commands come back they take over at once.
`DsmEncoder` turns the channels into DSM frames; `OutputLog` keeps what went out for the
node's log and /diagnostics.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.protocols.dsm import DsmFormat, FirmwareMapping, encode_frames
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.util.config import param
from uav_corridor.util.health import Level

#: time constant of the mean throttle the failsafe holds and descends from
THROTTLE_MEAN_S = 1.0


@dataclass(frozen=True)
class RadioLimits:
    """Failsafe and rate limits of the radio output."""

    command_timeout_s: float = param(0.1, "command silence after which failsafe frames go out",
                                     min=0.005, max=5.0, unit="s")
    failsafe_hold_s: float = param(
        1.0, "after an armed command the failsafe first holds the recent mean throttle this "
        "long (level), then descends", min=0.0, max=10.0, unit="s")
    failsafe_descent_ratio: float = param(
        0.9, "failsafe throttle after the hold, as a fraction of the recent mean throttle (a "
        "slow descent from a hover)", min=0.0, max=1.0)
    failsafe_disarm_after_s: float = param(
        10.0, "silence after which the failsafe frames disarm (the descent should have "
        "landed by then)", min=0.0, max=600.0, unit="s")
    stick_slew_us_per_s: float = param(10000.0, "max rate of change of a stick channel",
                                       min=1.0, unit="us/s")
    throttle_slew_us_per_s: float = param(10000.0, "max rate of change of the throttle",
                                          min=1.0, unit="us/s")


class OutputReason(enum.Enum):
    """Why the radio output is what it is."""

    COMMAND = "command"
    HOLD = "command silent: level hold"  # after an armed command, failsafe_hold_s
    DESCENT = "command silent: level descent"  # then
    DISARMED = "command silent: disarmed"  # after a disarmed one, or silent too long


@dataclass(frozen=True)
class RadioOutput:
    """What goes on the air now: every channel in microseconds and what they mean."""

    stamp_s: float
    channels_us: dict[int, float]
    command: AttitudeThrustCommand
    reason: OutputReason
    silent_s: float = 0.0  # how long no command came (in failsafe)

    @property
    def failsafe(self) -> bool:
        return self.reason is not OutputReason.COMMAND

    @property
    def text(self) -> str:
        return self.reason.value + (f" for {self.silent_s:.2f} s" if self.failsafe else "")


class RadioCore:
    """Latest command -> limited channel values; failsafe when there is none."""

    def __init__(self, sticks: StickMapping, limits: RadioLimits, channel_count: int) -> None:
        if channel_count <= max(sticks.channels):
            raise ValueError(f"channel_count {channel_count} does not cover the mapped "
                             f"channels {sticks.channels}")
        self.sticks = sticks
        self.limits = limits
        self.channel_count = channel_count
        self._cmd: AttitudeThrustCommand | None = None
        self._cmd_time_s = float("-inf")
        self._mean_throttle = 0.0  # of the commands, over about their last second
        self._last_us: dict[int, float] | None = None
        self._last_s = 0.0
        self.commands_accepted = 0

    def accept(self, cmd: AttitudeThrustCommand, now_s: float) -> None:
        """Take a new command (raises NonFiniteCommandError, keeping the previous one)."""
        cmd.require_finite()
        if self._cmd is None or not self._cmd.armed:
            self._mean_throttle = cmd.thrust
        else:
            dt = min(max(now_s - self._cmd_time_s, 0.0), THROTTLE_MEAN_S)
            self._mean_throttle += dt / THROTTLE_MEAN_S * (cmd.thrust - self._mean_throttle)
        self._cmd = cmd
        self._cmd_time_s = now_s
        self.commands_accepted += 1

    def silent_s(self, now_s: float) -> float:
        return now_s - self._cmd_time_s

    def failsafe_command(self, now_s: float) -> tuple[AttitudeThrustCommand, OutputReason]:
        """Level sticks: after an armed command the recent mean throttle for
        `failsafe_hold_s`, then a descent at `failsafe_descent_ratio` of it, until
        `failsafe_disarm_after_s` of silence; disarmed otherwise."""
        last, silent = self._cmd, self.silent_s(now_s)
        lim = self.limits
        if last is None or not last.armed or silent >= lim.failsafe_disarm_after_s:
            return AttitudeThrustCommand.disarmed(now_s), OutputReason.DISARMED
        if silent - lim.command_timeout_s < lim.failsafe_hold_s:
            thrust, reason = self._mean_throttle, OutputReason.HOLD
        else:
            thrust, reason = self._mean_throttle * lim.failsafe_descent_ratio, \
                OutputReason.DESCENT
        return AttitudeThrustCommand(now_s, 0.0, 0.0, 0.0, thrust, True), reason

    def output(self, now_s: float) -> RadioOutput | None:
        """What goes on the air now; None before the first command (send nothing)."""
        if self._cmd is None:
            return None
        silent = self.silent_s(now_s)
        if silent > self.limits.command_timeout_s:
            cmd, reason = self.failsafe_command(now_s)
        else:
            cmd, reason, silent = self._cmd, OutputReason.COMMAND, 0.0
        target = {ch: self.sticks.centre_us for ch in range(self.channel_count)}
        target.update(self.sticks.command_to_us(cmd))
        channels = self._limit(target, now_s)
        limited = self.sticks.us_to_command(channels, cmd.stamp_s)
        return RadioOutput(now_s, channels, limited, reason, silent)

    def _limit(self, target: dict[int, float], now_s: float) -> dict[int, float]:
        s = self.sticks
        out = {ch: min(s.high_us, max(s.low_us, us)) for ch, us in target.items()}
        if self._last_us is not None:
            dt = min(max(now_s - self._last_s, 0.0), 0.1)
            for ch, us in out.items():
                if ch == s.arm_channel:
                    continue
                slew = (self.limits.throttle_slew_us_per_s if ch == s.throttle_channel
                        else self.limits.stick_slew_us_per_s) * dt
                prev = self._last_us[ch]
                out[ch] = min(prev + slew, max(prev - slew, us))
        self._last_us, self._last_s = out, now_s
        return out


class DsmEncoder:
    """Channel pulse widths -> DSM frames for the receiving firmware's count mapping.

    Seven channels or fewer fit one frame; more take a pair, sent alternately one per frame
    period (the second repeats channels of the first in its free slots, as Spektrum does).
    """

    def __init__(self, fmt: DsmFormat, firmware: FirmwareMapping) -> None:
        self.fmt = fmt
        self.firmware = firmware
        self._next = 0

    def counts(self, channels_us: Mapping[int, float]) -> dict[int, int]:
        return {ch: self.firmware.to_count(us, self.fmt.bits) for ch, us in channels_us.items()}

    def next_frame(self, channels_us: Mapping[int, float], fades: int = 0) -> bytes:
        frames = encode_frames(self.counts(channels_us), self.fmt, fades, fill=True)
        frame = frames[self._next % len(frames)]
        self._next += 1
        return frame


class OutputLog:
    """What the bridge sent: frames, whether in failsafe (None: nothing sent yet), why."""

    def __init__(self) -> None:
        self.frames_sent = 0
        self.failsafe_frames = 0
        self.failsafe: bool | None = None
        self.reason = "no command yet: sending nothing"

    def sent(self, out: RadioOutput) -> tuple[bool, str] | None:
        """Count a frame; on a change between commanded and failsafe frames, (is it a
        warning, the log line)."""
        self.frames_sent += 1
        self.failsafe_frames += out.failsafe
        self.reason = out.reason.value
        if out.failsafe == self.failsafe:
            return None
        self.failsafe = out.failsafe
        if out.failsafe:
            return True, f"sending failsafe frames: {out.text}"
        return False, "commands flowing: sending commanded frames"

    def status(self, protocol: str, link: dict[str, str] | None
               ) -> tuple[Level, str, dict[str, str]]:
        """/diagnostics: `link` is the MAVLink summary (None on DSM2)."""
        extra = {"protocol": protocol, "frames_sent": str(self.frames_sent),
                 "output": self.reason, **(link or {})}
        if self.failsafe is None:
            return Level.WARN, self.reason, extra
        if self.failsafe:
            return Level.WARN, f"failsafe: {self.reason}", extra
        if link is not None and link.get("link") != "connected":
            return Level.WARN, f"vehicle link {link.get('link')}", extra
        return Level.OK, "sending commands", extra
