"""sensor_msgs/Joy <-> AttitudeThrustCommand (docs/ARCHITECTURE.md, "Command").

No standard attitude-setpoint message exists; the Joy layout carries physical units:
axes = (roll rad, pitch rad, yaw rate rad/s, thrust 0..1), buttons = (armed,).
"""

from __future__ import annotations

from sensor_msgs.msg import Joy

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s

#: Joy axes layout of the attitude/thrust command.
COMMAND_AXES = ("roll_rad", "pitch_rad", "yaw_rate_rad_s", "thrust")


def command_to_joy(cmd: AttitudeThrustCommand, frame_id: str = "base_link") -> Joy:
    msg = Joy()
    msg.header.stamp = s_to_stamp(cmd.stamp_s)
    msg.header.frame_id = frame_id
    msg.axes = [float(cmd.roll_rad), float(cmd.pitch_rad), float(cmd.yaw_rate_rad_s),
                float(cmd.thrust)]
    msg.buttons = [1 if cmd.armed else 0]
    return msg


def joy_to_command(msg: Joy) -> AttitudeThrustCommand:
    if len(msg.axes) != len(COMMAND_AXES) or len(msg.buttons) < 1:
        raise MessageConversionError(
            f"command Joy needs {len(COMMAND_AXES)} axes and 1 button, got "
            f"{len(msg.axes)} and {len(msg.buttons)}")
    roll, pitch, yaw_rate, thrust = (float(a) for a in msg.axes)
    cmd = AttitudeThrustCommand(stamp_to_s(msg.header.stamp), roll, pitch, yaw_rate, thrust,
                                bool(msg.buttons[0]))
    if not cmd.is_finite():
        raise MessageConversionError("non-finite command")
    return cmd
