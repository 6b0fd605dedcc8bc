"""The mission state machine against a scripted controller."""

from __future__ import annotations

from uav_corridor.mission.sequencer import MissionPhase, MissionPlan, MissionSequencer

PLAN = MissionPlan(hover_start_s=2.0, hover_end_s=1.0, ready_timeout_s=5.0,
                   step_timeout_s=30.0, max_request_attempts=2, retry_interval_s=0.5)


class FakeController:
    """Replies to requests and moves through phases the way the position controller does."""

    def __init__(self) -> None:
        self.phase = "disarmed"
        self.calls: list[str] = []

    def handle(self, service: str) -> tuple[bool, str]:
        self.calls.append(service)
        self.phase = {"arm": "idle", "takeoff": "takeoff", "follow_corridor": "corridor",
                      "land": "landing"}[service]
        return True, "ok"


def run(seq: MissionSequencer, ctl: FakeController, script: dict[float, str],
        until_s: float, step_s: float = 0.1) -> None:
    t = 0.0
    while t <= until_s and not seq.phase.finished:
        for when in sorted(script):
            if abs(t - when) < step_s / 2:
                ctl.phase = script[when]
        request = seq.update(t, ctl.phase, odometry_fresh=True)
        if request is not None:
            ok, message = ctl.handle(request.service)
            seq.on_reply(request, ok, message, t)
        t = round(t + step_s, 6)


def test_flies_the_whole_mission_in_order() -> None:
    seq, ctl = MissionSequencer(PLAN), FakeController()
    # the controller finishes its takeoff at 3 s, the corridor at 12 s, lands at 20 s
    run(seq, ctl, {3.0: "hover", 12.0: "hover", 20.0: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "follow_corridor", "land"]
    assert seq.phase is MissionPhase.DONE


def test_waits_for_fresh_odometry_then_times_out() -> None:
    seq = MissionSequencer(PLAN)
    assert seq.update(0.0, "disarmed", odometry_fresh=False) is None
    assert seq.update(6.0, "disarmed", odometry_fresh=False) is None
    assert seq.phase is MissionPhase.FAILED and "odometry" in seq.reason


def test_refused_requests_fail_the_mission_after_the_attempts() -> None:
    seq = MissionSequencer(PLAN)
    seq.update(0.0, "disarmed", True)
    request = seq.update(0.1, "disarmed", True)
    assert request is not None and request.service == "arm"
    seq.on_reply(request, False, "cannot arm", 0.1)
    assert seq.update(0.3, "disarmed", True) is None  # waits retry_interval_s
    request = seq.update(0.7, "disarmed", True)
    assert request is not None
    seq.on_reply(request, False, "cannot arm", 0.7)
    assert seq.phase is MissionPhase.FAILED and "cannot arm" in seq.reason


def test_a_disarm_in_flight_fails_the_mission_and_counts_the_failsafe() -> None:
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {3.0: "hover", 5.0: "failsafe", 9.0: "disarmed"}, 20.0)
    assert seq.phase is MissionPhase.FAILED
    assert seq.failsafes == 1 and "failsafe" in seq.reason


def test_recovery_from_a_failsafe_in_the_corridor_resumes_it() -> None:
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {3.0: "hover", 7.0: "failsafe", 8.0: "hover", 15.0: "hover",
                   20.0: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "follow_corridor", "follow_corridor", "land"]
    assert seq.phase is MissionPhase.DONE and seq.failsafes == 1


def test_an_aborted_takeoff_arms_and_takes_off_again() -> None:
    seq, ctl = MissionSequencer(PLAN), FakeController()
    # the controller gives the takeoff up at 2.5 s (the vehicle never left the floor)
    run(seq, ctl, {2.5: "disarmed", 6.0: "hover", 14.0: "hover", 22.0: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "arm", "takeoff", "follow_corridor", "land"]
    assert seq.phase is MissionPhase.DONE and seq.takeoff_aborts == 1


def test_takeoffs_that_never_leave_the_ground_fail_the_mission() -> None:
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {2.5: "disarmed", 5.5: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "arm", "takeoff"]
    assert seq.phase is MissionPhase.FAILED and seq.takeoff_aborts == 2
    assert "did not leave the ground" in seq.reason
