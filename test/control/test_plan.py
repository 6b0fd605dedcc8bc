"""The corridor plan: its offsets along x, its reference (consistent derivatives, no stop),
flown in and back by the controller, and the failsafe's braking."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.control.controller import Phase
from uav_corridor.control.plan import (
    CorridorPlanConfig,
    PlanReference,
    corridor_plan,
    plan_legs,
)

from .plant import Plant
from .test_controller import MASS, MAX_THRUST, Flight, make

CORRIDOR = CorridorGeometry()  # 12 m, 2 m x 2.5 m
CONFIG = CorridorPlanConfig(shape="offsets")


def test_the_plan_has_the_issues_offsets() -> None:
    plan = corridor_plan(CORRIDOR, CONFIG, (-4.0, 0.0, 0.0))
    assert plan.x_end_m == pytest.approx(8.0)  # 4 m before the end wall
    at = plan.offsets_m
    assert at(-4.0) == pytest.approx((0.0, 0.0))  # from the room's hover point
    assert at(0.0) == pytest.approx((0.3, 0.0))  # 0.3 half-widths left by the entrance
    assert at(3.4) == pytest.approx((0.3, 0.0))
    assert at(4.0)[0] == pytest.approx(0.0)  # the step is centred halfway
    assert at(4.6) == pytest.approx((-0.3, 0.0))  # 0.3 half-widths right after it
    assert at(4.8)[1] == pytest.approx(0.0)
    assert at(6.2)[1] == pytest.approx(0.3 * 1.25)  # 0.3 half-heights up, last third
    assert at(8.0) == pytest.approx((-0.3, 0.375))


def test_the_reference_is_smooth_and_consistent() -> None:
    plan = corridor_plan(CORRIDOR, dataclasses.replace(CONFIG, transition_m=1.0),
                         (-4.0, 0.0, 0.0))
    ref = PlanReference(CORRIDOR, plan, -4.0, plan.x_end_m, 0.0, 0.4, 1.0)
    t = np.arange(0.0, 40.0, 0.01)
    sp = [ref.sample(ti) for ti in t]
    p = np.array([s.position_m for s in sp])
    v = np.array([s.velocity_m_s for s in sp])
    a = np.array([s.accel_m_s2 for s in sp])
    dv = np.abs(np.gradient(p, t, axis=0) - v)[1:-1]
    da = np.abs(np.gradient(v, t, axis=0) - a)[2:-2]
    assert dv.max() < 0.01  # the acceleration steps of the profile: a dt / 2
    assert np.mean(da < 0.02) > 0.99  # but at those steps, the derivative is the acceleration
    moving = (t > 1.0) & (t < 30.0)
    assert v[moving, 0].min() > 0.39  # no stop at the step or the climb
    assert ref.finished(40.0) and np.allclose(ref.goal_m, CORRIDOR.to_world((8.0, -0.3, 0.375)))
    assert abs(ref.sample(10.0).yaw_rad - CORRIDOR.yaw_rad) < 1e-12


def test_legs_go_in_then_back_and_carry_on_after_an_interruption() -> None:
    plan = corridor_plan(CORRIDOR, CONFIG, (-4.0, 0.0, 0.0))
    world = CORRIDOR.to_world
    assert plan_legs(CORRIDOR, plan, world((-4.0, 0, 0)), -4.0, False)[1:] == (8.0, False)
    assert plan_legs(CORRIDOR, plan, world((3.0, 0, 0)), -4.0, False)[1:] == (8.0, False)
    assert plan_legs(CORRIDOR, plan, world((7.9, 0, 0)), -4.0, False)[1:] == (-4.0, True)
    assert plan_legs(CORRIDOR, plan, world((3.0, 0, 0)), -4.0, True)[1:] == (-4.0, True)
    assert plan_legs(CORRIDOR, plan, world((-3.9, 0, 0)), -4.0, True)[1:] == (8.0, False)


def test_the_controller_flies_the_plan_in_and_back_reversing() -> None:
    ctrl = make(corridor_speed_m_s=0.8)
    ctrl.config = dataclasses.replace(ctrl.config, plan=CONFIG)
    home = CORRIDOR.to_world((-4.0, 0.0, 0.0))
    f = Flight(ctrl, Plant(MASS, MAX_THRUST, position_m=(home[0], home[1], 0.0)))
    f.run(0.05)
    assert ctrl.arm(True, f.t).ok and ctrl.takeoff(f.t).ok
    f.run(5.0)
    assert ctrl.phase is Phase.HOVER
    start = CORRIDOR.to_corridor(ctrl.reference.sample(f.t).position_m)  # 1 m up: z = -0.25
    reply = ctrl.follow_corridor(f.t)
    assert reply.ok and "in to x = 8.0" in reply.message and ctrl.phase is Phase.CORRIDOR
    f.run(20.0)
    assert ctrl.phase is Phase.HOVER
    far = CORRIDOR.to_corridor(f.plant.p)
    assert far == pytest.approx((8.0, -0.3, 0.375), abs=0.05)
    mid = [CORRIDOR.to_corridor(p) for t, _, p, _ in f.log if t > 6]
    assert all(abs(c[1] - ctrl.plan.offsets_m(c[0])[0]) < 0.08 for c in mid)  # on the plan
    reply = ctrl.follow_corridor(f.t)
    assert reply.ok and "back to x = -4.0" in reply.message
    f.run(20.0)
    assert ctrl.phase is Phase.HOVER
    assert CORRIDOR.to_corridor(f.plant.p) == pytest.approx(start, abs=0.05)  # home again
    assert all(abs(math.remainder(y, 2 * math.pi)) < 0.05 for y in [ctrl.state.yaw_rad])


def test_the_failsafe_brakes_the_last_velocity_with_velocity_decay() -> None:
    ctrl = make()
    ctrl.config = dataclasses.replace(ctrl.config, failsafe=dataclasses.replace(
        ctrl.config.failsafe, velocity_decay_s=0.4))
    f = Flight(ctrl, Plant(MASS, MAX_THRUST, position_m=(0.0, 0.0, 0.0)))
    f.run(0.05)
    assert ctrl.arm(True, f.t).ok and ctrl.takeoff(f.t).ok
    f.run(5.0)
    ctrl.goto((3.0, 0.0, 1.0), None, f.t)
    f.run(2.5)  # moving along +x
    v0 = f.plant.v.copy()
    assert v0[0] > 0.3
    f.odometry = False  # no position left
    f.run(1.0)  # the level hold: braking the last velocity as if it decayed to 0
    assert ctrl.phase is Phase.FAILSAFE
    assert np.linalg.norm(f.plant.v[:2]) < 0.3 * np.linalg.norm(v0[:2])
    pitch = ctrl.tick(f.t).command.pitch_rad
    assert abs(pitch) < math.radians(1.0)  # the braking has faded
