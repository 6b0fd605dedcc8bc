"""velocity_observer's self-description and /diagnostics status (kept out of the node)."""

from __future__ import annotations

from typing import Any

from uav_corridor.util.health import Level


def describe(c: Any) -> str:
    """The estimator in a few words: method, known input, vision."""
    text = (f"kalman ({c.kalman.model})" if c.method == "kalman"
            else f"observer (poles {list(c.observer.poles_rad_s)} rad/s)")
    return text + (", command input" if c.command.enabled else "") + (
        f", vision {c.vision.input}" if c.vision.enabled else "")


def status(config: Any, core: Any, last_pose_s: float | None, now_s: float
           ) -> tuple[Level, str, dict[str, str]]:
    """WARN before the first pose, OK on vision alone, STALE without poses (mocap only)."""
    mode = core.mode(now_s)
    extra = {"method": describe(config), "mode": mode or "none",
             "command input active": str(core.input_active)}
    if last_pose_s is None:
        return Level.WARN, "no pose received yet", extra
    if mode == "vision":
        return Level.OK, "on vision (no pose)", extra
    if now_s - last_pose_s > config.stale_timeout_s:
        return Level.STALE, f"no pose for {now_s - last_pose_s:.2f} s", extra
    if not core.initialised:
        return Level.WARN, "waiting for a valid pose", extra
    return Level.OK, "ok", extra
