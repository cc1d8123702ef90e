"""The fast heuristic behind ``default`` on instances too big for the exact ILP.

The hard part is choosing *which* composite tasks to serve; for a chosen set,
one rectangular assignment gives the best robots exactly (``assignment.py``).
So the heuristic only searches over sets:

1. **Order** the tasks: by how much the LP relaxation ("cheapest way to serve
   as many tasks as the upper bound allows") serves them (``y``, most first),
   then by their cheapest independent coalition (each sub-task's nearest
   capable robot).  Without the LP (no time left) it is a plain cost-aware
   greedy.
2. **Insert** them greedily in that order, keeping each one whose team still
   fits beside the ones already kept (the exact Hall test of
   ``feasibility.py``).
3. **More tasks**: while fewer are served than the proven upper bound allows,
   try dropping one served task to make room for two.
4. **Cheaper**: swap one served task for one unserved task whenever the new
   set's optimal assignment is cheaper, most promising swaps first, until no
   swap helps or the deadline passes.

Each step keeps a valid allocation in hand, so stopping at the deadline at any
point still returns a sound answer.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .assignment import Plan, assign, plan_cost
from .feasibility import Feasibility
from .problem import Problem
from .relaxation import Edges, Guide, guide


def independent_cost(problem: Problem) -> np.ndarray:
    """(C,) each task's cost if every sub-task got its nearest allowed robot (ignoring everyone else)."""
    cheapest = problem.cost.min(axis=0, initial=np.inf)
    return np.add.reduceat(cheapest, problem.task_start[:-1]) if problem.n_tasks else np.zeros(0)


def heuristic(
    problem: Problem,
    feas: Feasibility,
    candidates: Sequence[int],
    edges: Edges,
    upper: int,
    deadline: float,
) -> tuple[Plan, Guide | None]:
    """Steps 1-4 of the module docstring on the ``candidates`` (tasks servable alone).

    ``upper`` is a proven bound on the served count (the count the LP is asked
    for).  Returns the plan and the LP it was guided by (None if the LP could
    not be solved in time), whose prices also certify a cost lower bound.
    """
    estimate = independent_cost(problem)
    by_cost = sorted(candidates, key=lambda c: estimate[c])
    lp = guide(problem, edges, upper, deadline)
    if lp is None:  # maybe the sparse graph cannot serve `upper`: ask for what plain greedy serves
        lp = guide(problem, edges, len(feas.extend([], by_cost)), deadline)
    level = np.round(lp.y, 6) if lp is not None else np.zeros(problem.n_tasks)
    order = sorted(by_cost, key=lambda c: -level[c])  # stable: cost order among equal levels
    served = _more_tasks(feas, feas.extend([], order), order, upper, deadline)
    plan = assign(problem, served)
    assert plan is not None, "the Hall test said this set fits"
    return _cheaper(problem, feas, plan, order, estimate, deadline), lp


def _more_tasks(feas: Feasibility, served: list[int], order: list[int], bound: int, deadline: float) -> list[int]:
    """Drop one task to insert two, while that raises the count and time allows."""
    while len(served) < bound and time.perf_counter() < deadline:
        for out in served:
            rest = [c for c in served if c != out]
            others = [c for c in order if c not in served]
            added = feas.extend(rest, others)
            if len(added) >= 2:
                served = rest + added
                break
            if time.perf_counter() >= deadline:
                return served
        else:
            return served
    return served


def _cheaper(
    problem: Problem, feas: Feasibility, plan: Plan, order: list[int], estimate: np.ndarray, deadline: float
) -> Plan:
    """First-improvement swap search (one out, one in), most promising swaps first."""
    cost = plan_cost(problem, plan)
    while time.perf_counter() < deadline:
        actual = {c: float(sum(problem.cost[r, k] for k, r in zip(problem.slots(c), rs))) for c, rs in plan.items()}
        unserved = [c for c in order if c not in plan]
        # Promise = how much cheaper the incoming task looks than what the outgoing one costs now.
        swaps = sorted((estimate[u] - actual[s], s, u) for s in plan for u in unserved)
        for _, out, into in swaps:
            if time.perf_counter() >= deadline:
                return plan
            trial = [c for c in plan if c != out] + [into]
            if not feas.fits(trial):
                continue
            candidate = assign(problem, trial)
            if candidate is not None and plan_cost(problem, candidate) < cost - 1e-9 * max(cost, 1.0):
                plan, cost = candidate, plan_cost(problem, candidate)
                break
        else:
            return plan
    return plan
