"""The values the allocator reads and returns.

Everything here is a frozen dataclass so an allocation can be handed from the
auctioneer to the dispatcher (or cached, or compared in a test) without anyone
mutating it on the way.  No numpy here: these are the public, plain-Python
types; the solvers work on the arrays built in ``problem.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


@dataclass(frozen=True)
class Robot:
    """A robot as the allocator sees it: where it is and what it can do.

    ``actions`` are the action names the robot implements; a robot may only
    receive a sub-task whose every action is in this set.  A robot that is not
    ``available`` (busy with an earlier task) bids on nothing.
    """

    name: str
    lat: float
    lng: float
    actions: frozenset[str]
    available: bool = True


@dataclass(frozen=True)
class SubTask:
    """One role of a composite task, to be performed by exactly one robot."""

    name: str
    actions: frozenset[str]


@dataclass(frozen=True)
class CompositeTask:
    """A team task: served whole (one distinct robot per sub-task) or not at all."""

    id: str
    name: str
    lat: float
    lng: float
    tasks: tuple[SubTask, ...]


class Reason(str, Enum):
    """Why a composite task was left unserved, from the most to the least basic.

    The first reason that applies is reported, so "no_capable_robot" wins over
    "no_capable_robot_available" and so on.
    """

    NO_CAPABLE_ROBOT = "no_capable_robot"
    """Some sub-task is implemented by no robot at all, busy or not."""
    NO_CAPABLE_ROBOT_AVAILABLE = "no_capable_robot_available"
    """Some sub-task has capable robots, but all of them are busy."""
    TOO_FEW_ROBOTS = "too_few_robots"
    """Each sub-task has a free capable robot, but not distinct ones for all of them at once."""
    ROBOTS_ASSIGNED_ELSEWHERE = "robots_assigned_elsewhere"
    """The task could be served alone; its robots went to other composite tasks."""
    SEQUENTIAL_PICK = "sequential_pick"
    """(``thesis`` only) Robots for it are free, but the thesis's pick, sub-task by sub-task without
    backtracking, gave an earlier sub-task the robot a later one needed; an exact method serves it."""


@dataclass(frozen=True)
class Assignment:
    """One robot given to one sub-task of a served composite task."""

    composite_task: str
    task: str
    robot: str
    cost: float


@dataclass(frozen=True)
class Unassigned:
    """A composite task left unserved, with a machine-readable reason and a sentence for humans."""

    composite_task: str
    reason: Reason
    detail: str


@dataclass(frozen=True)
class Allocation:
    """The result of one allocation.

    ``lower_bound`` is a proven lower bound on the total cost of *any*
    allocation that serves at least ``served`` composite tasks (``None`` when
    the method computes none, e.g. ``thesis``).  When it equals
    ``total_cost`` the allocation is optimal for that number of served tasks.
    ``served_upper_bound`` is a proven upper bound on how many composite tasks
    any allocation can serve (``None`` when not computed); when it equals
    ``served`` the served count is optimal.
    """

    assignments: tuple[Assignment, ...]
    unassigned: tuple[Unassigned, ...]
    served: int
    total_cost: float
    lower_bound: float | None
    served_upper_bound: int | None
    method: str
    seconds: float

    def to_json(self) -> dict:
        """The documented JSON shape (see docs/allocation.md)."""
        return {
            "assignments": [
                {"composite_task": a.composite_task, "task": a.task, "robot": a.robot, "cost": a.cost}
                for a in self.assignments
            ],
            "unassigned": [
                {"composite_task": u.composite_task, "reason": u.reason.value, "detail": u.detail}
                for u in self.unassigned
            ],
            "served": self.served,
            "total_cost": self.total_cost,
            "lower_bound": self.lower_bound,
            "served_upper_bound": self.served_upper_bound,
            "method": self.method,
            "seconds": self.seconds,
        }
