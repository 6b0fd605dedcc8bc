"""PyBullet rigid-body physics of the vehicle in the world (DIRECT mode, own client id).

PyBullet integrates the rigid body (gravity, contacts with the room and corridor); the rotor
wrench and linear drag are applied as an external force and torque every step, in the world
frame (PyBullet clears external forces after each step, and its LINK_FRAME option is not
reliable for a multibody base). PyBullet's own velocity damping is switched off so that the
only drag is the platform's, and sleeping is disabled so a landed vehicle can take off.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from types import ModuleType

from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.common.platform import Platform
from uav_corridor.sim.fastmath import Quat, Vec3, mat_t_vec, mat_vec
from uav_corridor.sim.vehicle import linear_drag_body
from uav_corridor.sim.world import Box, WorldSpec, create_bodies


def import_pybullet() -> ModuleType:
    """PyBullet, imported on first use with its "build time" banner (written to stderr by the
    C module, outside Python's control) kept off the console of every node and command."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


@dataclass(frozen=True)
class Contact:
    """The vehicle touching a world body (position on the body's surface, world frame)."""

    body: int
    box: Box
    position_m: Vec3
    normal_force_n: float


class PhysicsWorld:
    """One PyBullet DIRECT client: the static world plus the vehicle body."""

    def __init__(self, spec: WorldSpec, platform: Platform, dt_s: float) -> None:
        p = self._p = import_pybullet()
        self.dt_s = dt_s
        self.platform = platform
        self.client = p.connect(p.DIRECT)
        cid = self.client
        p.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=cid)
        p.setTimeStep(dt_s, physicsClientId=cid)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        self.bodies = create_bodies(p, cid, spec, physics=True)
        half = tuple(s / 2 for s in platform.body_size_m)
        self.rest_height_m = half[2]
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        self.vehicle = p.createMultiBody(baseMass=platform.mass_kg,
                                         baseCollisionShapeIndex=collision,
                                         basePosition=(0.0, 0.0, 1.0), physicsClientId=cid)
        p.changeDynamics(self.vehicle, -1, localInertiaDiagonal=platform.inertia_kg_m2,
                         linearDamping=0.0, angularDamping=0.0, lateralFriction=0.6,
                         restitution=0.1,
                         activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                         physicsClientId=cid)
        self._drag = platform.linear_drag_n_s_m
        self._closed = False

    def reset_vehicle(self, position_m: Vec3, orientation_xyzw: Quat) -> None:
        p = self._p
        p.resetBasePositionAndOrientation(self.vehicle, position_m, orientation_xyzw,
                                          physicsClientId=self.client)
        p.resetBaseVelocity(self.vehicle, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                            physicsClientId=self.client)

    def state(self) -> tuple[Vec3, Quat, Vec3, Vec3]:
        """(position, orientation xyzw, linear velocity, angular velocity), all world frame."""
        p, cid = self._p, self.client
        pos, quat = p.getBasePositionAndOrientation(self.vehicle, physicsClientId=cid)
        vel, ang = p.getBaseVelocity(self.vehicle, physicsClientId=cid)
        return pos, quat, vel, ang

    def step(self, pos: Vec3, rot: tuple[float, ...], vel: Vec3,
             wrench: tuple[float, float, float, float]) -> None:
        """Apply the rotor wrench (base_link) and drag at the state just read, then step.

        `rot` is the row-major world_from_body matrix of the current orientation.
        """
        f_z, mx, my, mz = wrench
        drag = linear_drag_body(self._drag, mat_t_vec(rot, vel))
        force = mat_vec(rot, (drag[0], drag[1], f_z + drag[2]))
        torque = mat_vec(rot, (mx, my, mz))
        p, cid = self._p, self.client
        p.applyExternalForce(self.vehicle, -1, force, pos, p.WORLD_FRAME, physicsClientId=cid)
        p.applyExternalTorque(self.vehicle, -1, torque, p.WORLD_FRAME, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)

    def detect_contacts(self) -> list[Contact]:
        """Contacts of the current pose, without stepping (e.g. right after a reset)."""
        self._p.performCollisionDetection(physicsClientId=self.client)
        return self.contacts()

    def contacts(self) -> list[Contact]:
        """Contacts found by the last step."""
        p = self._p
        out = []
        for c in p.getContactPoints(bodyA=self.vehicle, physicsClientId=self.client):
            box = self.bodies.get(c[2])
            if box is not None:
                out.append(Contact(c[2], box, tuple(c[6]), float(c[9])))
        return out

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._p.disconnect(physicsClientId=self.client)
