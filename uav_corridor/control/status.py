"""What the position controller reports: /diagnostics level, message and figures, and the
figures behind an event for a log line."""

from __future__ import annotations

from uav_corridor.control.controller import PositionController
from uav_corridor.control.phases import Phase, TickReason
from uav_corridor.util.health import Level


def detail(ctrl: PositionController) -> str:
    """The figures behind the last event, for a log line."""
    if ctrl.not_flying_cause is not None and ctrl.phase in (Phase.NOT_FLYING,
                                                            Phase.DISARMED):
        return (f": {ctrl.not_flying_cause.value} (deficit "
                f"{ctrl.not_flying.last.deficit_m_s2:.1f} m/s^2)")
    if ctrl.state is not None and ctrl.last_reason is TickReason.RESUMED_IN_FLIGHT:
        return f" (z = {ctrl.state.position_m[2]:.2f} m)"
    return ""


def status(ctrl: PositionController, now_s: float) -> tuple[Level, str, dict[str, str]]:
    """Level, message and figures for /diagnostics."""
    cause = ctrl.not_flying_cause
    extra = {"phase": ctrl.phase.value, "reason": ctrl.last_reason.value,
             "law": ctrl.config.law,
             "not flying": cause.value if cause else "no",
             "not flying deficit (m/s^2)": f"{ctrl.not_flying.last.deficit_m_s2:.2f}"}
    if ctrl.phase is Phase.FAILSAFE:
        return Level.WARN, f"failsafe: {ctrl.last_reason.value}", extra
    if cause is not None and ctrl.phase in (Phase.NOT_FLYING, Phase.DISARMED):
        return Level.ERROR, f"not flying as commanded: {cause.value}", extra
    if ctrl.phase is Phase.STARTING:
        return Level.WARN, TickReason.STARTING.value, extra
    if ctrl.phase.airborne and not ctrl.odometry_fresh(now_s):
        return Level.WARN, "odometry stale", extra
    return Level.OK, ctrl.phase.value, extra
