"""The football field of the thesis (chapter 5) in PyBullet, headless by default.

Frame: origin at the centre spot, x towards the goal at x = +10 m, y to the left, metres; yaw
counter-clockwise from +x. Geography: the centre spot is at GEO_ORIGIN (examples/football/README.md).
Robots are primitive bodies (kinds.py) whose velocity the drive models set every physics step, so
they push the ball and each other through real contacts; the ball is a free sphere.

The physics client is an argument (a pybullet_utils BulletClient), never a global: two worlds can
live in one process. Sim time is steps × PHYSICS_DT.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from . import drive
from .kinds import DEFAULT_KIND, KINDS, Kind

PHYSICS_DT = 1.0 / 200.0
GEO_ORIGIN = (60.36915, 5.35078)
M_PER_DEG_LAT = 111_320.0
FIELD_LENGTH, FIELD_WIDTH = 20.0, 13.0
GOAL_WIDTH, GOAL_DEPTH, GOAL_HEIGHT = 3.0, 0.6, 1.0
BALL_START = (7.0, 0.0)
BALL_RADIUS, BALL_MASS = 0.11, 0.43
CMD_TIMEOUT = 0.5  # a robot whose cmd_vel is this old (sim s) stops, as a base controller would


def field_to_geo(x: float, y: float) -> tuple[float, float]:
    lat0, lng0 = GEO_ORIGIN
    return lat0 + y / M_PER_DEG_LAT, lng0 + x / (M_PER_DEG_LAT * math.cos(math.radians(lat0)))


def geo_to_field(lat: float, lng: float) -> tuple[float, float]:
    lat0, lng0 = GEO_ORIGIN
    return (lng - lng0) * M_PER_DEG_LAT * math.cos(math.radians(lat0)), (lat - lat0) * M_PER_DEG_LAT


@dataclass
class Body:
    name: str
    kind: Kind
    uid: int
    velocity: tuple = (0.0, 0.0, 0.0)  # body frame: forward, left, turn
    command: tuple = (0.0, 0.0, 0.0)
    goal: tuple = (0.0, 0.0, 0.0)  # what the drive can do of the command (drive.target)
    command_time: float = -math.inf
    trail: list = field(default_factory=list)


class World:
    def __init__(self, client, robots: dict[str, dict], seed: int = 0) -> None:
        """`robots`: name -> {"kind": name in KINDS, "start": [x, y, yaw]}."""
        self.p = client
        self.time = 0.0
        self.rng = random.Random(seed)
        p = client
        p.resetSimulation()
        p.setGravity(0, 0, -9.81)
        p.setTimeStep(PHYSICS_DT)
        p.setPhysicsEngineParameter(numSolverIterations=10, deterministicOverlappingPairs=1)
        ground = p.createCollisionShape(p.GEOM_BOX, halfExtents=[FIELD_LENGTH, FIELD_WIDTH, 0.05])
        self.ground = p.createMultiBody(0, ground, p.createVisualShape(
            p.GEOM_BOX, halfExtents=[FIELD_LENGTH / 2 + 1, FIELD_WIDTH / 2 + 1, 0.05], rgbaColor=[0.2, 0.6, 0.2, 1]),
            basePosition=[0, 0, -0.05])
        p.changeDynamics(self.ground, -1, lateralFriction=0.8, rollingFriction=0.002, spinningFriction=0.002)
        self.goals = [self._goal(+FIELD_LENGTH / 2, +1), self._goal(-FIELD_LENGTH / 2, -1)]
        self._walls()
        ball_shape = p.createCollisionShape(p.GEOM_SPHERE, radius=BALL_RADIUS)
        ball_visual = p.createVisualShape(p.GEOM_SPHERE, radius=BALL_RADIUS, rgbaColor=[1, 1, 1, 1])
        self.ball = p.createMultiBody(BALL_MASS, ball_shape, ball_visual, basePosition=[*BALL_START, BALL_RADIUS])
        p.changeDynamics(self.ball, -1, lateralFriction=0.5, rollingFriction=0.003, spinningFriction=0.003,
                         restitution=0.6, linearDamping=0.3, angularDamping=0.3)
        self.bodies: dict[str, Body] = {}
        for i, (name, spec) in enumerate(sorted(robots.items())):
            kind = KINDS[spec.get("kind") or DEFAULT_KIND]
            start = spec.get("start") or [-8.0 + 1.5 * (i % 10), -5.0 + 1.5 * (i // 10), 0.0]
            self.bodies[name] = self._robot(name, kind, start)
        self.ball_trail: list = []

    # ---------------------------------------------------------------- building
    def _box(self, half, pos, color, mass=0.0):
        p = self.p
        uid = p.createMultiBody(mass, p.createCollisionShape(p.GEOM_BOX, halfExtents=half),
                                p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=color), basePosition=pos)
        p.changeDynamics(uid, -1, restitution=0.5, lateralFriction=0.3)
        return uid

    def _goal(self, x: float, side: int) -> dict:
        w, d, h, t = GOAL_WIDTH / 2, GOAL_DEPTH, GOAL_HEIGHT, 0.06
        white = [1, 1, 1, 1]
        parts = [self._box([t, t, h / 2], [x, +w, h / 2], white), self._box([t, t, h / 2], [x, -w, h / 2], white),
                 self._box([t, w, t], [x, 0, h], white),
                 self._box([t, w + t, h / 2], [x + side * d, 0, h / 2], [0.9, 0.9, 0.9, 0.5])]
        return {"x": x, "y": 0.0, "width": GOAL_WIDTH, "parts": parts}

    def _walls(self) -> None:
        gray = [0.5, 0.5, 0.5, 1]
        hl, hw, m = FIELD_LENGTH / 2 + 1.0, FIELD_WIDTH / 2 + 0.5, 0.1
        self._box([hl, m, 0.2], [0, +hw, 0.2], gray)
        self._box([hl, m, 0.2], [0, -hw, 0.2], gray)
        self._box([m, hw, 0.2], [+hl, 0, 0.2], gray)
        self._box([m, hw, 0.2], [-hl, 0, 0.2], gray)

    def _robot(self, name: str, kind: Kind, start) -> Body:
        p = self.p
        shape, *dims = kind.body
        if shape == "cylinder":
            r, h = dims
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r, length=h, rgbaColor=list(kind.color))
            z = h / 2
        else:
            hx, hy, hz = (d / 2 for d in dims)
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, hz])
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[hx, hy, hz], rgbaColor=list(kind.color))
            z = hz
        x, y, yaw = (float(v) for v in start)
        uid = p.createMultiBody(kind.mass, col, vis, basePosition=[x, y, z + 0.002],
                                baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]))
        p.changeDynamics(uid, -1, lateralFriction=0.0, spinningFriction=0.0, rollingFriction=0.0,
                         linearDamping=0.0, angularDamping=0.0, restitution=0.2)
        return Body(name, kind, uid)

    # ---------------------------------------------------------------- running
    def command(self, name: str, vx: float, vy: float, wz: float) -> None:
        b = self.bodies.get(name)
        if b is not None:
            b.command = (float(vx), float(vy), float(wz))
            b.goal = drive.target(b.kind, *b.command)
            b.command_time = self.time

    def pose(self, name: str) -> tuple[float, float, float]:
        pos, orn = self.p.getBasePositionAndOrientation(self.bodies[name].uid)
        return pos[0], pos[1], self.p.getEulerFromQuaternion(orn)[2]

    def ball_state(self) -> tuple[float, float, float, float]:
        (x, y, _), _ = self.p.getBasePositionAndOrientation(self.ball)
        (vx, vy, _), _ = self.p.getBaseVelocity(self.ball)
        return x, y, vx, vy

    def step(self, seconds: float) -> None:
        """Advance `seconds` of sim time (a whole number of physics steps).

        Per robot and physics step: its velocity moves towards what its command asks (drive model),
        it is set upright if it tipped, and its base velocity is set in the world frame. This loop
        is most of the cost of the physics (pybullet's own step is a third of it), so the engine's
        functions are bound once, the yaw is read from the quaternion without a call, and a drive
        already at its target is not recomputed.
        """
        p = self.p
        get_pose, get_velocity = p.getBasePositionAndOrientation, p.getBaseVelocity
        set_velocity, step_simulation = p.resetBaseVelocity, p.stepSimulation
        still = (0.0, 0.0, 0.0)
        for _ in range(max(1, round(seconds / PHYSICS_DT))):
            for b in self.bodies.values():
                goal = b.goal if self.time - b.command_time <= CMD_TIMEOUT else still
                if goal != b.velocity:
                    b.velocity = drive.approach(b.kind, b.velocity, goal, PHYSICS_DT)
                pos, (qx, qy, qz, qw) = get_pose(b.uid)
                if qx * qx + qy * qy >= 1e-4:  # tilted by more than 0.02 rad: check roll and pitch
                    roll, pitch, yaw = p.getEulerFromQuaternion((qx, qy, qz, qw))
                    if abs(roll) > 0.05 or abs(pitch) > 0.05:  # primitives on flat ground stay upright
                        p.resetBasePositionAndOrientation(b.uid, pos, p.getQuaternionFromEuler([0, 0, yaw]))
                    c, s = math.cos(yaw), math.sin(yaw)
                else:  # the yaw's cosine and sine, from the quaternion of an upright body
                    num, den = 2.0 * (qx * qy + qw * qz), qw * qw + qx * qx - qy * qy - qz * qz
                    r = math.hypot(num, den) or 1.0
                    c, s = den / r, num / r
                vx, vy, wz = b.velocity
                vz = get_velocity(b.uid)[0][2]
                set_velocity(b.uid, [c * vx - s * vy, s * vx + c * vy, vz if vz < 0.0 else 0.0], [0, 0, wz])
            step_simulation()
            self.time += PHYSICS_DT

    def record(self) -> None:
        """Remember where everything is (for --record): robots' and ball's trails."""
        for name, b in self.bodies.items():
            x, y, yaw = self.pose(name)
            b.trail.append((self.time, x, y, yaw))
        bx, by, _, _ = self.ball_state()
        self.ball_trail.append((self.time, bx, by))
