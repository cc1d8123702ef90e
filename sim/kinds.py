"""Robot kinds as data: body, drive and limits. Adding a kind is adding a row.

body: ("box", length, width, height) or ("cylinder", radius, height), metres; mass in kg.
drive: "differential" (forward + turn), "skid" (forward + turn, the turn slips: turn_slip is the
fraction of the commanded rate the wheels achieve), "holonomic" (forward, sideways and turn).
Limits: speed m/s, turn rad/s, accel m/s², turn_accel rad/s².
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Kind:
    name: str
    body: tuple
    mass: float
    drive: str
    max_speed: float
    max_turn: float
    max_accel: float
    max_turn_accel: float
    turn_slip: float = 1.0
    color: tuple = (0.6, 0.6, 0.6, 1.0)


KINDS = {k.name: k for k in (
    Kind("turtlebot", ("cylinder", 0.18, 0.2), 6.0, "differential", 0.26, 1.8, 1.0, 4.0, color=(0.2, 0.2, 0.2, 1)),
    Kind("pioneer3at", ("box", 0.5, 0.49, 0.28), 12.0, "skid", 0.7, 2.0, 1.5, 4.0, turn_slip=0.85,
         color=(0.8, 0.1, 0.1, 1)),
    Kind("youbot", ("box", 0.58, 0.38, 0.15), 20.0, "holonomic", 0.8, 1.5, 1.5, 3.0, color=(1.0, 0.55, 0.0, 1)),
    Kind("desk", ("box", 0.3, 0.3, 0.3), 5.0, "differential", 0.5, 1.5, 1.0, 3.0, color=(0.3, 0.4, 0.9, 1)),
)}
DEFAULT_KIND = "desk"
