"""Optimal robots for a *chosen* set of composite tasks: one rectangular assignment.

Once we know which composite tasks to serve, the best robots for all their
sub-tasks together is a plain min-cost assignment (each slot one robot, each
robot at most one slot), solved exactly by
``scipy.optimize.linear_sum_assignment``.  This is why the hard part of the
problem is only *which* tasks to serve, and why "every task can be served" is
solved exactly by a single call.  It also gives an optimal assignment inside
every coalition: a better one for a single team would make the whole cheaper.

A plan is ``{composite task index: (robot index per sub-task, ...)}``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy.optimize import linear_sum_assignment

from .problem import Problem

Plan = dict[int, tuple[int, ...]]


def assign(problem: Problem, tasks: Iterable[int]) -> Plan | None:
    """The cheapest robots for all sub-tasks of ``tasks`` at once, or None if impossible."""
    tasks = sorted(set(tasks))
    if not tasks:
        return {}
    if len(tasks) == problem.n_tasks:  # everything: skip copying the whole matrix
        slots = np.arange(problem.n_slots)
        robots = np.flatnonzero(problem.allowed.any(axis=1))
        matrix = problem.cost[robots].T if len(robots) < problem.n_robots else problem.cost.T
    else:
        slots = np.concatenate([problem.slot_range[c] for c in tasks])
        robots = np.flatnonzero(problem.allowed[:, slots].any(axis=1))
        matrix = problem.cost[np.ix_(robots, slots)].T
    if len(robots) < len(slots):
        return None
    try:
        rows, cols = linear_sum_assignment(matrix)  # rows: slots, cols: robots
    except ValueError:  # scipy: "cost matrix is infeasible" (some slot cannot be staffed)
        return None
    robot_of_slot = np.empty(problem.n_slots, dtype=np.intp)
    robot_of_slot[slots[rows]] = robots[cols]
    return {c: tuple(robot_of_slot[problem.slot_range[c]].tolist()) for c in tasks}


def plan_cost(problem: Problem, plan: Plan) -> float:
    """Total cost of a plan."""
    if not plan:
        return 0.0
    slots = np.concatenate([problem.slot_range[c] for c in plan])
    robots = np.fromiter((r for team in plan.values() for r in team), dtype=np.intp, count=len(slots))
    return float(problem.cost[robots, slots].sum())


def better(problem: Problem, a: Plan | None, b: Plan | None) -> bool:
    """True iff plan ``a`` is strictly better than ``b``: more tasks served, then lower cost."""
    if a is None:
        return False
    if b is None:
        return True
    if len(a) != len(b):
        return len(a) > len(b)
    return plan_cost(problem, a) < plan_cost(problem, b) - 1e-9 * max(1.0, plan_cost(problem, b))
