"""``allocate``: the one entry point, choosing the method and explaining the result.

Methods:

``thesis``
    Algorithm 1 of the thesis, faithfully (``thesis.py``): the baseline.
``default``
    Maximises the number of served composite tasks, then minimises total cost:

    * if all tasks that can be served at all can be served *together*, one
      rectangular assignment over all their sub-tasks is the exact optimum;
    * otherwise the LP-guided heuristic (``heuristic.py``) gives an answer
      fast, and on instances of up to ``ILP_MAX_PAIRS`` allowed (robot,
      sub-task) pairs the exact ILP (``exact.py``) then runs in the time left;
    * every answer comes with proven bounds (``relaxation.py``).
``optimal``
    Like ``default`` but the ILP is tried whatever the size (with a longer
    default time limit): the optimum when it finishes, the best found plus
    bounds when it does not.

The time limit bounds the solver phases (LP, local search, ILP); building the
cost matrix and the final assignment are fast polynomial steps outside it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from .assignment import Plan, assign, better, plan_cost
from .costs import CostModel
from .exact import solve_ilp
from .feasibility import Feasibility
from .heuristic import heuristic
from .model import Allocation, Assignment, CompositeTask, Reason, Robot, Unassigned
from .problem import Problem, build_problem
from .relaxation import candidate_edges, cost_lower_bound, served_upper_bound
from .thesis import allocate_thesis

METHODS = ("default", "thesis", "optimal")
DEFAULT_TIME_LIMIT = {"default": 1.0, "optimal": 30.0, "thesis": math.inf}
"""Seconds; ``thesis`` is a polynomial greedy and needs no limit."""
ILP_MAX_PAIRS = 4000
"""``default`` runs the exact ILP only up to this many allowed (robot, sub-task) pairs."""
HEURISTIC_SHARE = 0.3
"""Share of the budget the heuristic may use when the ILP runs after it."""
PAIRS_PER_SECOND = 5_000_000
"""(robot, sub-task) pairs the dense arrays and the assignment handle per second of budget, measured
conservatively (3000 robots x 1800 sub-tasks: 0.5 s; 10000 x 6000: 6.9 s and 1.3 GB). A larger
instance is refused up front (``TooLarge``) instead of overrunning its time limit."""


ALWAYS_PAIRS = 1_000_000
"""Up to this many pairs (about 0.1 s of work) an instance is never refused, however small the limit:
the solvers stop at the deadline and the answer is still valid."""


class TooLarge(ValueError):
    """The instance cannot be allocated within the time limit; the message says what limit would do."""


def allocate(
    robots: Sequence[Robot],
    composite_tasks: Sequence[CompositeTask],
    method: str = "default",
    time_limit: float | None = None,
    cost_model: CostModel | None = None,
) -> Allocation:
    """Allocate robots to composite tasks (pure: no I/O, no ROS).

    ``cost_model`` defaults to great-circle distance (see ``costs.py``);
    ``time_limit`` (seconds) defaults to ``DEFAULT_TIME_LIMIT[method]``.
    Raises ``ValueError`` on an unknown method, a bad time limit, duplicate
    names or a bad cost matrix.
    """
    started = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    if time_limit is not None and not (time_limit > 0 and math.isfinite(time_limit)):
        raise ValueError(f"time limit must be a positive number of seconds, got {time_limit!r}")
    budget = DEFAULT_TIME_LIMIT[method] if time_limit is None else time_limit
    if math.isfinite(budget):
        slots = sum(len(t.tasks) for t in composite_tasks)
        pairs = len(robots) * slots
        if pairs > max(ALWAYS_PAIRS, budget * PAIRS_PER_SECOND):
            need = math.ceil(pairs / PAIRS_PER_SECOND)
            raise TooLarge(
                f"{len(robots)} robots x {slots} sub-tasks = {pairs:,} (robot, sub-task) pairs cannot be "
                f"allocated within {budget:g} s (about {PAIRS_PER_SECOND:,} pairs per second); give a time "
                f"limit of at least {need} s, or use --method thesis"
            )
    problem = build_problem(robots, composite_tasks, cost_model)
    feas = Feasibility(problem)
    if method == "thesis":
        plan, lower, upper = allocate_thesis(problem), None, None
    else:
        plan, lower, upper = _solve(problem, feas, method, started, budget)
    return _report(problem, feas, plan, lower, upper, method, time.perf_counter() - started)


def _solve(
    problem: Problem, feas: Feasibility, method: str, started: float, budget: float
) -> tuple[Plan, float | None, int | None]:
    """``default`` / ``optimal``: returns ``(plan, cost lower bound, served upper bound)``."""
    deadline = started + budget
    candidates = feas.servable_alone()
    if feas.fits(candidates):
        plan = assign(problem, candidates)
        assert plan is not None, "the Hall test said this set fits"
        return plan, plan_cost(problem, plan), len(candidates)

    upper = min(len(candidates), served_upper_bound(problem, feas.type_of_robot, feas.type_allowed))
    use_ilp = method == "optimal" or int(problem.allowed.sum()) <= ILP_MAX_PAIRS
    edges = candidate_edges(problem)
    plan, lp = heuristic(
        problem, feas, candidates, edges, upper, started + budget * (HEURISTIC_SHARE if use_ilp else 1.0)
    )
    lower = cost_lower_bound(problem, len(plan), lp)
    if use_ilp:
        result = solve_ilp(problem, deadline, known_count=len(plan), count_bound=upper)
        if result.served_upper_bound is not None:
            upper = min(upper, result.served_upper_bound)
        if result.optimal and result.plan is not None:
            return result.plan, plan_cost(problem, result.plan), upper
        if result.plan is not None:
            # An unfinished ILP's robots may be far from the best for its set of tasks; re-assign them.
            improved = assign(problem, result.plan) or result.plan
            if better(problem, improved, plan):
                plan = improved
                lower = cost_lower_bound(problem, len(plan), lp)
        if result.cost_lower_bound is not None and len(plan) >= upper:
            lower = max(lower, result.cost_lower_bound)  # the ILP's bound is for serving `upper` tasks
    return plan, min(lower, plan_cost(problem, plan)), upper  # min: never above what we achieved (LP round-off)


def _reason(problem: Problem, feas: Feasibility, c: int) -> tuple[Reason, str]:
    """The most basic reason that composite task ``c`` is unserved (see ``Reason``)."""
    task = problem.tasks[c]
    for sub, k in zip(task.tasks, problem.slots(c)):
        if not problem.capable[:, k].any():
            return Reason.NO_CAPABLE_ROBOT, (
                f"no robot implements every action of sub-task {sub.name!r} ({', '.join(sorted(sub.actions))})"
            )
    for sub, k in zip(task.tasks, problem.slots(c)):
        if not problem.allowed[:, k].any():
            return Reason.NO_CAPABLE_ROBOT_AVAILABLE, (f"every robot able to do sub-task {sub.name!r} is busy")
    if not feas.fits([c]):
        staffed = feas.matched_slots([c])
        return Reason.TOO_FEW_ROBOTS, (
            f"its {len(task.tasks)} sub-tasks need {len(task.tasks)} distinct free robots, "
            f"but at most {staffed} of them can be staffed at once"
        )
    return (
        Reason.ROBOTS_ASSIGNED_ELSEWHERE,
        "it could be served alone, but its possible robots were given to other composite tasks",
    )


def _thesis_reason(problem: Problem, plan: Plan, c: int) -> tuple[Reason, str] | None:
    """Why the thesis's sequential pick left composite task ``c`` unserved although it could be
    served alone: ``None`` if its robots really went to other composite tasks, else the sub-task the
    pick could not staff and the robot an earlier sub-task took from it."""
    used = {r for robots in plan.values() for r in robots}
    free = [r for r in range(problem.n_robots) if r not in used]
    taken: dict[int, str] = {}  # robot -> the sub-task the pick gave it
    task = problem.tasks[c]
    for sub, k in zip(task.tasks, problem.slots(c)):
        candidates = [r for r in free if r not in taken and math.isfinite(problem.cost[r, k])]
        if candidates:
            best = min(candidates, key=lambda r: (problem.cost[r, k], r))  # the thesis's pick
            taken[best] = sub.name
            continue
        blockers = [r for r in taken if math.isfinite(problem.cost[r, k])]
        if not blockers:
            return None  # no free robot at all: they went elsewhere
        names = ", ".join(f"{problem.robots[r].name!r} (given to sub-task {taken[r]!r})" for r in blockers)
        return Reason.SEQUENTIAL_PICK, (
            f"the thesis's sequential pick (no backtracking) left sub-task {sub.name!r} without a robot: "
            f"its only free candidates, {names}, went to earlier sub-tasks; --method default serves it")
    return None


def _report(
    problem: Problem,
    feas: Feasibility,
    plan: Plan,
    lower: float | None,
    upper: int | None,
    method: str,
    seconds: float,
) -> Allocation:
    assignments = []
    unassigned = []
    for c, task in enumerate(problem.tasks):
        if c in plan:
            for sub, k, r in zip(task.tasks, problem.slots(c), plan[c]):
                assignments.append(Assignment(task.id, sub.name, problem.robots[r].name, float(problem.cost[r, k])))
        else:
            reason, detail = _reason(problem, feas, c)
            if method == "thesis" and reason is Reason.ROBOTS_ASSIGNED_ELSEWHERE:
                reason, detail = _thesis_reason(problem, plan, c) or (reason, detail)
            unassigned.append(Unassigned(task.id, reason, detail))
    return Allocation(
        assignments=tuple(assignments),
        unassigned=tuple(unassigned),
        served=len(plan),
        total_cost=plan_cost(problem, plan),
        lower_bound=lower,
        served_upper_bound=upper,
        method=method,
        seconds=seconds,
    )
