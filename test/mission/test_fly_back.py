"""The vision-only mission's way back (`fly_back`): the corridor in, the end hover, the
corridor back (the same controller service, at the far end), a hover in the room, land."""

from __future__ import annotations

import dataclasses

from uav_corridor.mission.sequencer import MissionPhase, MissionSequencer

from .test_sequencer import PLAN, FakeController, run


class BackController(FakeController):
    def handle(self, service: str) -> tuple[bool, str]:
        ok, message = super().handle("follow_corridor" if service == "follow_corridor_back"
                                     else service)
        self.calls[-1] = service
        return ok, message


def test_flies_in_hovers_flies_back_hovers_and_lands() -> None:
    seq, ctl = MissionSequencer(dataclasses.replace(PLAN, fly_back=True)), BackController()
    phases: list[str] = []
    t_done = {3.0: "hover", 12.0: "hover", 25.0: "hover", 40.0: "disarmed"}
    t = 0.0
    while t <= 50.0 and not seq.phase.finished:
        if t in t_done:
            ctl.phase = t_done[t]
        request = seq.update(t, ctl.phase, odometry_fresh=True)
        if request is not None:
            seq.on_reply(request, *ctl.handle(request.service), t)
        if not phases or phases[-1] != seq.phase.value:
            phases.append(seq.phase.value)
        t = round(t + 0.1, 6)
    assert ctl.calls == ["arm", "takeoff", "follow_corridor", "follow_corridor_back", "land"]
    assert seq.phase is MissionPhase.DONE
    assert phases == ["arming", "takeoff", "hover_start", "corridor", "hover_end",
                      "corridor_back", "hover_back", "landing", "done"]


def test_a_failsafe_on_the_way_back_carries_on_back() -> None:
    seq, ctl = MissionSequencer(dataclasses.replace(PLAN, fly_back=True)), BackController()
    run(seq, ctl, {3.0: "hover", 12.0: "hover", 17.0: "failsafe", 17.5: "hover"}, 20.0)
    assert seq.phase is MissionPhase.CORRIDOR_BACK
    assert ctl.calls[-2:] == ["follow_corridor_back", "follow_corridor_back"]
