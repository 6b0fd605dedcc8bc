"""The mission state machine against a scripted controller."""

from __future__ import annotations

import dataclasses

from uav_corridor.mission.sequencer import (
    MissionFailure,
    MissionPhase,
    MissionPlan,
    MissionSequencer,
)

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


def test_a_controller_restart_in_the_corridor_resumes_it() -> None:
    """Finding R10: the restarted controller comes up hovering where the vehicle is."""
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {3.0: "hover", 7.0: "starting", 7.5: "hover", 15.0: "hover",
                   20.0: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "follow_corridor", "follow_corridor", "land"]
    assert seq.phase is MissionPhase.DONE and seq.controller_restarts == 1


def test_phase_changes_between_updates_are_not_missed() -> None:
    """mission_node feeds every phase message: a restart's "starting" may last less than
    one mission tick, a takeoff abort's "disarmed" too."""
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {3.0: "hover"}, 6.0)
    assert seq.phase is MissionPhase.CORRIDOR
    seq.observe_controller("starting")  # between two updates
    request = seq.update(6.2, "hover", True)
    assert request is not None and request.service == "follow_corridor"

    seq = MissionSequencer(PLAN)
    seq.update(0.0, "disarmed", True)
    for t, service in ((0.1, "arm"), (0.2, "takeoff")):
        request = seq.update(t, "idle" if service == "takeoff" else "disarmed", True)
        assert request is not None and request.service == service
        seq.on_reply(request, True, "ok", t)
    seq.observe_controller("takeoff")
    seq.observe_controller("disarmed")  # aborted, and reported before the next update
    seq.update(2.0, "disarmed", True)
    assert seq.takeoff_aborts == 1 and seq.phase is MissionPhase.ARMING


def test_a_restart_while_landing_asks_for_the_landing_again() -> None:
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {3.0: "hover", 12.0: "hover", 14.0: "starting", 14.2: "hover",
                   25.0: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "follow_corridor", "land", "land"]
    assert seq.phase is MissionPhase.DONE


def test_not_flying_fails_the_mission_by_default() -> None:
    """Finding R5: the controller stopped a vehicle that did not fly as commanded."""
    seq, ctl = MissionSequencer(PLAN), FakeController()
    run(seq, ctl, {3.0: "hover", 7.0: "not_flying", 8.0: "disarmed"}, 40.0)
    assert seq.phase is MissionPhase.FAILED and seq.failure is MissionFailure.NOT_FLYING
    assert seq.reason == MissionFailure.NOT_FLYING.value and seq.not_flying_stops == 1
    assert ctl.calls == ["arm", "takeoff", "follow_corridor"]  # never armed again


def test_not_flying_with_the_rearm_policy_flies_the_mission_again() -> None:
    plan = dataclasses.replace(PLAN, rearm_when_not_flying=1)
    seq, ctl = MissionSequencer(plan), FakeController()
    run(seq, ctl, {3.0: "hover", 7.0: "not_flying", 8.0: "disarmed", 12.0: "hover",
                   20.0: "hover", 30.0: "disarmed"}, 40.0)
    assert ctl.calls == ["arm", "takeoff", "follow_corridor", "arm", "takeoff",
                         "follow_corridor", "land"]
    assert seq.phase is MissionPhase.DONE and seq.rearms == 1

    seq, ctl = MissionSequencer(plan), FakeController()
    run(seq, ctl, {3.0: "hover", 7.0: "not_flying", 8.0: "disarmed", 12.0: "hover",
                   14.0: "not_flying", 15.0: "disarmed"}, 40.0)
    assert seq.failure is MissionFailure.NOT_FLYING and seq.rearms == 1  # only once
