"""Can this set of composite tasks be served at once?  Answered in microseconds.

Robots that may take exactly the same slots are interchangeable for this
question, and real fleets have few such "types" (one per action set with the
default cost).  With types, Hall's theorem gives an exact test: the slots of a
set of composite tasks can all get distinct robots iff for every set ``U`` of
robot types, the number of slots that only types in ``U`` can take is at most
the number of free robots of those types.  Each composite task's contribution
to those ``2**T`` counts is precomputed, so testing a set is one vector
comparison and adding a task is one vector addition.

With a custom cost model that forbids many individual pairs there can be too
many types for ``2**T`` counts; then the same questions are answered with a
bipartite matching (exact too, just slower).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from .problem import Problem

MAX_TYPES_FOR_HALL = 12
"""Above this many robot types the 2**T Hall counts get too big; use matchings instead."""


def robot_types(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Group the robots that may take exactly the same slots.

    Returns ``(type_of_robot, type_allowed)``: ``type_of_robot[r]`` (-1 for a
    robot that may take no slot, e.g. a busy one) and ``type_allowed[t, k]``.
    """
    packed = np.packbits(problem.allowed, axis=1)
    keys: dict[bytes, int] = {}
    type_of_robot = np.full(problem.n_robots, -1, dtype=np.intp)
    useful = problem.allowed.any(axis=1)
    for r in np.flatnonzero(useful):
        type_of_robot[r] = keys.setdefault(packed[r].tobytes(), len(keys))
    representative = np.zeros(len(keys), dtype=np.intp)
    representative[type_of_robot[useful]] = np.flatnonzero(useful)  # any member will do: rows are equal
    type_allowed = problem.allowed[representative] if len(keys) else np.zeros((0, problem.n_slots), dtype=bool)
    return type_of_robot, type_allowed


class Feasibility:
    """Exact "can these composite tasks all be served together?" tests for one problem."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.type_of_robot, self.type_allowed = type_of_robot, type_allowed = robot_types(problem)
        n_types = len(type_allowed)
        self.uses_hall = n_types <= MAX_TYPES_FOR_HALL
        if not self.uses_hall:
            return
        subsets = np.arange(2**n_types)
        # bit t of subset U says whether type t is in U
        members = (subsets[:, None] >> np.arange(n_types)[None, :]) & 1  # (2**T, T)
        counts = np.bincount(type_of_robot[type_of_robot >= 0], minlength=n_types)
        self.capacity = members @ counts  # free robots of the types in U
        slot_mask = (type_allowed.astype(np.int64) << np.arange(n_types)[:, None]).sum(axis=0)  # (K,)
        only_in = (slot_mask[:, None] & ~subsets[None, :]) == 0  # (K, 2**T): slot takes only types in U
        # per composite task: how many of its slots only types in U can take
        self.task_demand = (
            np.add.reduceat(only_in.astype(np.int64), problem.task_start[:-1], axis=0)
            if (problem.n_tasks and problem.n_slots)
            else np.zeros((problem.n_tasks, len(subsets)), dtype=np.int64)
        )

    def servable_alone(self) -> list[int]:
        """The composite tasks that could be served if they were the only one."""
        if self.uses_hall:
            return np.flatnonzero((self.task_demand <= self.capacity[None, :]).all(axis=1)).tolist()
        return [c for c in range(self.problem.n_tasks) if self.fits([c])]

    def demand_of(self, tasks: Iterable[int]) -> np.ndarray:
        """Hall counts of a set of tasks (only with ``uses_hall``)."""
        tasks = list(tasks)
        return self.task_demand[tasks].sum(axis=0) if tasks else np.zeros_like(self.capacity)

    def fits(self, tasks: Iterable[int]) -> bool:
        """True iff all slots of ``tasks`` can get distinct allowed robots at once."""
        tasks = list(tasks)
        if self.uses_hall:
            return bool((self.demand_of(tasks) <= self.capacity).all())
        return self.matched_slots(tasks) == int(sum(self.problem.task_size[c] for c in tasks))

    def extend(self, base: Iterable[int], order: Iterable[int]) -> list[int]:
        """Greedy insertion: go through ``order`` and keep each task that still fits with ``base`` + kept."""
        chosen = list(base)
        kept: list[int] = []
        if self.uses_hall:
            demand = self.demand_of(chosen)
            for c in order:
                trial = demand + self.task_demand[c]
                if (trial <= self.capacity).all():
                    demand = trial
                    kept.append(c)
            return kept
        for c in order:
            if self.fits(chosen + kept + [c]):
                kept.append(c)
        return kept

    def matched_slots(self, tasks: Iterable[int]) -> int:
        """Size of a maximum matching between the slots of ``tasks`` and the robots."""
        slots = [k for c in tasks for k in self.problem.slots(c)]
        if not slots:
            return 0
        graph = csr_matrix(self.problem.allowed[:, slots].T)
        return int((maximum_bipartite_matching(graph, perm_type="column") >= 0).sum())
