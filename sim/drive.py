"""Drive models: the commanded twist (cmd_vel, body frame) to the body's velocity, within the kind's
speed and acceleration limits. Pure; no engine."""

from __future__ import annotations

import math

from .kinds import Kind


def target(kind: Kind, vx: float, vy: float, wz: float) -> tuple[float, float, float]:
    """What the drive can do of a commanded (forward, left, turn)."""
    if kind.drive in ("differential", "skid"):
        vy = 0.0
    speed = math.hypot(vx, vy)
    if speed > kind.max_speed:
        vx, vy = vx * kind.max_speed / speed, vy * kind.max_speed / speed
    wz = max(-kind.max_turn, min(kind.max_turn, wz))
    if kind.drive == "skid":
        wz *= kind.turn_slip
    return vx, vy, wz


def _approach(current: float, goal: float, step: float) -> float:
    return goal if abs(goal - current) <= step else current + math.copysign(step, goal - current)


def step(kind: Kind, current: tuple[float, float, float], command: tuple[float, float, float],
         dt: float) -> tuple[float, float, float]:
    """The body-frame velocity after `dt` seconds of driving towards `command`."""
    return approach(kind, current, target(kind, *command), dt)


def approach(kind: Kind, current: tuple[float, float, float], goal: tuple[float, float, float],
             dt: float) -> tuple[float, float, float]:
    """The body-frame velocity after `dt` seconds of accelerating towards `goal` (a `target`)."""
    gx, gy, gw = goal
    cx, cy, cw = current
    dx, dy = gx - cx, gy - cy
    dist = math.hypot(dx, dy)
    limit = kind.max_accel * dt
    if dist <= limit:  # reached: exactly the goal, so a drive at its target is seen to be there
        return gx, gy, _approach(cw, gw, kind.max_turn_accel * dt)
    return cx + dx * limit / dist, cy + dy * limit / dist, _approach(cw, gw, kind.max_turn_accel * dt)


def to_world(vx: float, vy: float, yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx - s * vy, s * vx + c * vy


def to_body(wx: float, wy: float, yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * wx + s * wy, -s * wx + c * wy
