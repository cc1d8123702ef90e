"""The exact integer program, solved by HiGHS through ``scipy.optimize.milp``.

Same variables and constraints as the LP in ``relaxation.py`` (binary
``x[r, k]`` per allowed pair, binary ``y[c]`` per task), solved in two stages
so that "most tasks first, cost second" is exact without a big-M weight that
would blur the cost under the solver's tolerances:

1. maximise ``sum y``  →  ``n*`` (skipped when a heuristic already reached a
   proven upper bound);
2. minimise total cost subject to ``sum y == n*``, with a zero relative gap.

Both stages share one deadline.  ``solve_ilp`` reports what it proved, so the
caller can fall back on the heuristic's answer when time ran out.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix

from .assignment import Plan
from .problem import Problem
from .relaxation import Edges, all_edges, constraint_matrices

_OPTIMAL, _TIME_LIMIT = 0, 1  # scipy.optimize.milp status codes


@dataclass(frozen=True)
class IlpResult:
    """Best plan found (None if none), and what is proven about the optimum."""

    plan: Plan | None
    served_upper_bound: int | None
    cost_lower_bound: float | None
    optimal: bool


def _plan_from(problem: Problem, edges: Edges, x: np.ndarray) -> Plan:
    n_x = len(edges.robot)
    picked = np.flatnonzero(x[:n_x] > 0.5)
    robot_of_slot = dict(zip(edges.slot[picked].tolist(), edges.robot[picked].tolist()))
    served = np.flatnonzero(x[n_x:] > 0.5)
    return {int(c): tuple(robot_of_slot[k] for k in problem.slots(int(c))) for c in served}


def solve_ilp(
    problem: Problem, deadline: float, known_count: int | None = None, count_bound: int | None = None
) -> IlpResult:
    """Solve the ILP on all allowed pairs within ``deadline`` (a ``time.perf_counter()`` value).

    ``known_count`` is a served count already achieved (by the heuristic) and
    ``count_bound`` a proven upper bound; when they are equal stage 1 is skipped.
    """
    edges = all_edges(problem)
    n_x, n_c = len(edges.robot), problem.n_tasks
    a_slot, a_robot = constraint_matrices(problem, edges)
    constraints = [LinearConstraint(a_slot, 0, 0), LinearConstraint(a_robot, 0, 1)]
    integrality = np.ones(n_x + n_c)
    bounds = Bounds(0, 1)
    count_row = csr_matrix(np.concatenate([np.zeros(n_x), np.ones(n_c)])[None, :])

    def left() -> float:
        return deadline - time.perf_counter()

    if known_count is not None and count_bound is not None and known_count >= count_bound:
        n_best, count_proven, upper = known_count, True, count_bound
    else:
        if left() <= 0:
            return IlpResult(None, count_bound, None, False)
        res = milp(
            np.concatenate([np.zeros(n_x), -np.ones(n_c)]),
            constraints=constraints,
            integrality=integrality,
            bounds=bounds,
            options={"time_limit": max(left(), 0.01)},
        )
        if res.x is None:
            return IlpResult(None, count_bound, None, False)
        n_best = int(round(-res.fun))
        count_proven = res.status == _OPTIMAL
        dual = float(getattr(res, "mip_dual_bound", math.nan))
        upper = n_best if count_proven else (int(math.floor(-dual + 1e-6)) if math.isfinite(dual) else n_c)
        if count_bound is not None:
            upper = min(upper, count_bound)
        count_proven = count_proven or n_best >= upper
        if not count_proven or left() <= 0:
            return IlpResult(_plan_from(problem, edges, res.x), upper, None, False)

    res = milp(
        np.concatenate([edges.cost, np.zeros(n_c)]),
        constraints=constraints + [LinearConstraint(count_row, n_best, n_best)],
        integrality=integrality,
        bounds=bounds,
        options={"time_limit": max(left(), 0.01), "mip_rel_gap": 0.0},
    )
    if res.x is None:
        return IlpResult(None, upper, None, False)
    optimal = res.status == _OPTIMAL
    lower = float(res.fun) if optimal else float(getattr(res, "mip_dual_bound", math.nan))
    lower_bound = max(lower, 0.0) if math.isfinite(lower) else None
    return IlpResult(_plan_from(problem, edges, res.x), upper, lower_bound, optimal)
