"""Linear-programming relaxations: guidance for the heuristic, and certificates.

The exact problem is an integer program on binary ``x[r, k]`` (robot r takes
slot k) and ``y[c]`` (composite task c is served)::

    sum_r x[r, k] = y[c(k)]   for every slot k    (whole teams only)
    sum_k x[r, k] <= 1        for every robot r   (one sub-task per robot)

Dropping integrality gives an LP, which HiGHS solves quickly.  We use it twice:

* ``served_upper_bound``: no allocation serves more than ``floor(max sum y)``
  (solved on robots pooled by type, which is small and gives the same value).
* ``guide``: the cheapest way to serve at least ``n`` tasks; its ``y`` tells the
  heuristic which tasks the relaxation likes, and its slot prices give
  ``cost_lower_bound``.

The cost LP is solved on a *sparse candidate graph* (each slot's and each robot's
cheapest few partners) so they stay small on 1000-robot fleets.  That makes the
LP values themselves not bounds for the full problem — but LP duality gives
bounds from *any* slot prices, so we take the LP's prices and evaluate the dual
objective over *all* allowed pairs.  The numbers reported are therefore proven
bounds whatever the sparsification dropped (just a little weaker if it dropped
something that mattered).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import coo_matrix, csr_matrix, vstack

from .problem import Problem

CANDIDATES_PER_SLOT = 20
CANDIDATES_PER_ROBOT = 20


@dataclass(frozen=True, eq=False)
class Edges:
    """The sparse candidate pairs ``(robot[i], slot[i])`` with their ``cost[i]``."""

    robot: np.ndarray
    slot: np.ndarray
    cost: np.ndarray


def candidate_edges(
    problem: Problem, per_slot: int = CANDIDATES_PER_SLOT, per_robot: int = CANDIDATES_PER_ROBOT
) -> Edges:
    """Each slot's ``per_slot`` cheapest allowed robots plus each robot's ``per_robot`` cheapest slots."""
    keep = np.zeros(problem.cost.shape, dtype=bool)
    n_r, n_k = problem.cost.shape
    if n_r and n_k:
        if per_slot < n_r:
            nearest = np.argpartition(problem.cost, per_slot - 1, axis=0)[:per_slot]  # (per_slot, K)
            keep[nearest, np.arange(n_k)[None, :]] = True
        else:
            keep[:] = True
        if per_robot < n_k:
            nearest = np.argpartition(problem.cost, per_robot - 1, axis=1)[:, :per_robot]  # (R, per_robot)
            keep[np.arange(n_r)[:, None], nearest] = True
        else:
            keep[:] = True
    robot, slot = np.nonzero(keep & problem.allowed)
    return Edges(robot, slot, problem.cost[robot, slot])


def all_edges(problem: Problem) -> Edges:
    """Every allowed pair (for the exact ILP)."""
    robot, slot = np.nonzero(problem.allowed)
    return Edges(robot, slot, problem.cost[robot, slot])


def constraint_matrices(problem: Problem, edges: Edges) -> tuple[csr_matrix, csr_matrix]:
    """``(A_slot, A_robot)`` over the variables ``[x per edge..., y per task...]``.

    ``A_slot @ v == 0`` says each slot is staffed exactly when its task is
    served; ``A_robot @ v <= 1`` says each robot takes at most one slot.
    """
    n_x, n_k, n_c = len(edges.robot), problem.n_slots, problem.n_tasks
    n = n_x + n_c
    a_slot = coo_matrix(
        (
            np.concatenate([np.ones(n_x), -np.ones(n_k)]),
            (np.concatenate([edges.slot, np.arange(n_k)]), np.concatenate([np.arange(n_x), n_x + problem.slot_task])),
        ),
        shape=(n_k, n),
    ).tocsr()
    a_robot = coo_matrix((np.ones(n_x), (edges.robot, np.arange(n_x))), shape=(problem.n_robots, n)).tocsr()
    return a_slot, a_robot


def _time_left(deadline: float) -> float:
    return deadline - time.perf_counter()


def served_upper_bound(problem: Problem, type_of_robot: np.ndarray, type_allowed: np.ndarray) -> int:
    """A proven upper bound on how many composite tasks can be served at once.

    The LP "max sum y" with robots pooled by type (``feasibility.robot_types``):
    ``f[k, t]`` = how much of slot k type t covers, at most ``n_t`` in total per
    type.  Pooling does not change the LP optimum (spread each type's share
    evenly over its robots), and it has ``K * T`` variables instead of
    ``R * K``, so it is cheap even for 1000 robots.
    """
    n_k, n_c, n_t = problem.n_slots, problem.n_tasks, len(type_allowed)
    if not n_c or not n_t:
        return 0
    counts = np.bincount(type_of_robot[type_of_robot >= 0], minlength=n_t)
    t_idx, k_idx = np.nonzero(type_allowed)
    n_f = len(k_idx)
    a_slot = coo_matrix(
        (
            np.concatenate([np.ones(n_f), -np.ones(n_k)]),
            (np.concatenate([k_idx, np.arange(n_k)]), np.concatenate([np.arange(n_f), n_f + problem.slot_task])),
        ),
        shape=(n_k, n_f + n_c),
    ).tocsr()
    a_type = coo_matrix((np.ones(n_f), (t_idx, np.arange(n_f))), shape=(n_t, n_f + n_c)).tocsr()
    res = linprog(
        np.concatenate([np.zeros(n_f), -np.ones(n_c)]),
        A_ub=a_type,
        b_ub=counts.astype(float),
        A_eq=a_slot,
        b_eq=np.zeros(n_k),
        bounds=[(0, None)] * n_f + [(0, 1)] * n_c,
        method="highs",
    )
    if res.status != 0:  # cannot happen for this always-feasible LP, but never claim a false bound
        return n_c
    return min(n_c, int(math.floor(-res.fun + 1e-6)))


@dataclass(frozen=True, eq=False)
class Guide:
    """The LP "cheapest way to serve >= n tasks": fractional service ``y`` and slot ``prices``."""

    n_served: int
    y: np.ndarray
    prices: np.ndarray


def guide(problem: Problem, edges: Edges, n_served: int, deadline: float) -> Guide | None:
    """Solve the cost LP on ``edges``; None if out of time, or infeasible on this sparse graph."""
    if n_served <= 0 or deadline - time.perf_counter() <= 0:
        return None
    a_slot, a_robot = constraint_matrices(problem, edges)
    n_x = len(edges.robot)
    count_row = csr_matrix(np.concatenate([np.zeros(n_x), -np.ones(problem.n_tasks)])[None, :])
    res = linprog(
        np.concatenate([edges.cost, np.zeros(problem.n_tasks)]),
        A_ub=vstack([a_robot, count_row]).tocsr(),
        b_ub=np.concatenate([np.ones(problem.n_robots), [-n_served]]),
        A_eq=a_slot,
        b_eq=np.zeros(problem.n_slots),
        bounds=(0, 1),
        method="highs",
        options={"time_limit": max(deadline - time.perf_counter(), 0.01)},
    )
    if res.status != 0:
        return None
    return Guide(n_served, res.x[n_x:], np.asarray(res.eqlin.marginals))


def cost_lower_bound_from_prices(problem: Problem, prices: np.ndarray, n_served: int) -> float:
    """A lower bound on the cost of serving at least ``n_served`` tasks, from any slot prices.

    This is the LP dual objective ``n*t - sum_r max(0, max_k(u_k - c_rk)) -
    sum_c max(0, t - U_c)`` (``U_c`` = sum of the prices of c's slots) with
    the best ``t`` for the given prices, evaluated over *all* allowed pairs.
    """
    if n_served <= 0:
        return 0.0
    with np.errstate(invalid="ignore"):  # inf - inf on pairs that are masked out anyway
        surplus = np.where(problem.allowed, prices[None, :] - problem.cost, -np.inf).max(axis=1, initial=-np.inf)
    robots_keep = np.maximum(surplus, 0.0).sum()
    task_price = np.sort(np.add.reduceat(prices, problem.task_start[:-1]))
    if n_served > len(task_price):
        return math.inf
    t = max(float(task_price[n_served - 1]), 0.0)
    if not math.isfinite(t):
        return math.inf  # fewer than n_served tasks have every slot staffable at all
    bound = n_served * t - np.maximum(t - task_price, 0.0).sum() - robots_keep
    return max(0.0, float(bound))


def cost_lower_bound(problem: Problem, n_served: int, lp: Guide | None = None) -> float:
    """A proven lower bound on the cost of serving at least ``n_served`` tasks.

    The cheapest-robot prices (each slot pays its nearest allowed robot) give a
    bound instantly; the prices of a cost LP solved for at least as many
    served tasks give a better one.
    """
    bound = cost_lower_bound_from_prices(problem, cheapest_prices(problem), n_served)
    if lp is not None:
        bound = max(bound, cost_lower_bound_from_prices(problem, lp.prices, n_served))
    return bound


def cheapest_prices(problem: Problem) -> np.ndarray:
    """Each slot's cheapest allowed cost (+inf where none: such a task cannot be served)."""
    return problem.cost.min(axis=0, initial=np.inf)
