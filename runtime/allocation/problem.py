"""The arrays every solver works on, built once from the public dataclasses.

Sub-tasks of all composite tasks are laid end to end as "slots" ``0..K-1``;
``slot_task[k]`` says which composite task slot ``k`` belongs to and
``task_start[c]:task_start[c+1]`` are the slots of composite task ``c``.
``cost[r, k]`` is what it costs robot ``r`` to do slot ``k``, and ``+inf``
where robot ``r`` may not take slot ``k`` (it lacks an action, the cost model
says it cannot, or it is busy).  Solvers only ever look at finite entries, so
the three constraints of the issue (capability, one sub-task per robot, whole
teams) reduce to "pick finite entries, at most one per row, all or none of a
task's columns".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .costs import CostModel, geodesic_cost
from .model import CompositeTask, Robot


@dataclass(frozen=True, eq=False)
class Problem:
    """An allocation problem in array form (see the module docstring)."""

    robots: tuple[Robot, ...]
    tasks: tuple[CompositeTask, ...]
    cost: np.ndarray
    """(R, K) float, +inf where the pair is not allowed (including busy robots)."""
    capable: np.ndarray
    """(R, K) bool: the robot implements the slot's actions at finite cost, busy or not (for reasons)."""
    available: np.ndarray
    """(R,) bool."""
    slot_task: np.ndarray
    """(K,) int: composite task index of each slot."""
    task_start: np.ndarray
    """(C + 1,) int: slots of task c are task_start[c]:task_start[c + 1]."""

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def n_tasks(self) -> int:
        return len(self.tasks)

    @property
    def n_slots(self) -> int:
        return int(self.task_start[-1])

    def slots(self, c: int) -> range:
        """The slot indices of composite task ``c``."""
        return range(int(self.task_start[c]), int(self.task_start[c + 1]))

    @cached_property
    def allowed(self) -> np.ndarray:
        """(R, K) bool: finite cost, i.e. robot r may take slot k now."""
        return np.isfinite(self.cost)

    @cached_property
    def slot_range(self) -> tuple[np.ndarray, ...]:
        """Per composite task, the array of its slot indices."""
        return tuple(np.arange(self.task_start[c], self.task_start[c + 1]) for c in range(self.n_tasks))

    @cached_property
    def task_size(self) -> np.ndarray:
        """(C,) int: number of sub-tasks of each composite task."""
        return np.diff(self.task_start)


def capability_mask(robots: Sequence[Robot], tasks: Sequence[CompositeTask]) -> np.ndarray:
    """(R, K) bool: robot r implements every action of slot k.

    Robots come in few types (same action set), so the subset test is done once
    per distinct action set and then broadcast: this is what keeps 1000 robots
    x 900 sub-tasks cheap.
    """
    slot_actions = [sub.actions for task in tasks for sub in task.tasks]
    kinds: dict[frozenset[str], int] = {}
    robot_kind = np.array([kinds.setdefault(r.actions, len(kinds)) for r in robots], dtype=np.intp)
    by_kind = np.zeros((len(kinds), len(slot_actions)), dtype=bool)
    for actions, i in kinds.items():
        by_kind[i] = [needed <= actions for needed in slot_actions]
    return by_kind[robot_kind] if len(robots) else np.zeros((0, len(slot_actions)), dtype=bool)


def _check_names(robots: Sequence[Robot], tasks: Sequence[CompositeTask]) -> None:
    """The output names robots, composite tasks and sub-tasks, so those names must be unambiguous."""
    if len({r.name for r in robots}) != len(robots):
        raise ValueError("robot names must be unique")
    if len({t.id for t in tasks}) != len(tasks):
        raise ValueError("composite task ids must be unique")
    for t in tasks:
        if not t.tasks:
            raise ValueError(f"composite task {t.id!r} has no sub-task")
        if len({s.name for s in t.tasks}) != len(t.tasks):
            raise ValueError(f"composite task {t.id!r} has two sub-tasks with the same name")


def build_problem(
    robots: Sequence[Robot], tasks: Sequence[CompositeTask], cost_model: CostModel | None = None
) -> Problem:
    """Turn the dataclasses into a ``Problem``; raises ``ValueError`` on a bad cost matrix."""
    robots = tuple(robots)
    tasks = tuple(tasks)
    _check_names(robots, tasks)
    sizes = np.array([len(t.tasks) for t in tasks], dtype=np.intp)
    task_start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
    n_slots = int(task_start[-1])
    slot_task = np.repeat(np.arange(len(tasks), dtype=np.intp), sizes)

    raw = np.asarray((cost_model or geodesic_cost)(robots, tasks), dtype=float)
    if raw.shape not in ((len(robots), len(tasks)), (len(robots), n_slots)):
        raise ValueError(
            f"cost model returned shape {raw.shape}; expected (robots, composite tasks) = "
            f"{(len(robots), len(tasks))} or (robots, sub-tasks) = {(len(robots), n_slots)}"
        )
    if np.isnan(raw).any():
        raise ValueError("cost model returned NaN")
    if (raw < 0).any():
        raise ValueError("cost model returned a negative cost; costs must be >= 0 (+inf = impossible)")
    per_slot = raw[:, slot_task] if raw.shape[1] != n_slots else raw

    capable = capability_mask(robots, tasks)
    capable &= np.isfinite(per_slot)
    available = np.array([r.available for r in robots], dtype=bool)
    cost = np.where(capable & available[:, None], per_slot, np.inf)
    return Problem(robots, tasks, cost, capable, available, slot_task, task_start)
