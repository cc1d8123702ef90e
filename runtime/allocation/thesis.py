"""``thesis``: Algorithm 1 of the thesis, kept faithful as the baseline.

Every robot bids ``-cost`` on each sub-task it can perform (a robot lacking an
action, or busy, does not bid).  Each round, for every unsold composite task,
its sub-tasks are visited *in order* and each takes the highest free bidder not
already taken by an earlier sub-task of the same composite task; if every
sub-task found a robot and the summed bid beats the best so far, that composite
task becomes the round's best.  The best is sold, its robots become
unavailable, and rounds go on until no composite task is doable.

Ties are broken the way a plain loop over robots and tasks would break them:
the first robot (lowest index) among equal bids, the first composite task among
equal totals (the comparison is a strict "beats").

The only liberty taken is speed, not behaviour: a composite task's evaluation
is remembered while all the robots it picked are still free, because then the
sequential pick would pick exactly the same robots again (each pick was the
best of a larger set of candidates and is still among them).
"""

from __future__ import annotations

import numpy as np

from .problem import Problem


def _evaluate(problem: Problem, tasks: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sequential pick for each composite task in ``tasks`` against the ``free`` robots.

    Returns ``(doable, total_cost, picks)`` where ``picks[i, j]`` is the robot
    picked for sub-task ``j`` of ``tasks[i]`` (-1 when none / no such sub-task).
    """
    n = len(tasks)
    sizes = problem.task_size[tasks]
    width = int(sizes.max()) if n else 0
    picks = np.full((n, width), -1, dtype=np.intp)
    total = np.zeros(n)
    doable = np.ones(n, dtype=bool)
    cols = np.arange(n)
    for j in range(width):
        active = np.flatnonzero(doable & (sizes > j))
        if not len(active):
            break
        slots = problem.task_start[tasks[active]] + j
        cand = problem.cost[:, slots].copy()  # (R, active)
        cand[~free] = np.inf
        for jj in range(j):  # robots taken by earlier sub-tasks of the same composite task
            cand[picks[active, jj], cols[: len(active)]] = np.inf
        best = np.argmin(cand, axis=0)  # argmin of cost == argmax of bid; first index on ties
        best_cost = cand[best, cols[: len(active)]]
        ok = np.isfinite(best_cost)
        doable[active[~ok]] = False
        picks[active[ok], j] = best[ok]
        total[active[ok]] += best_cost[ok]
    return doable, total, picks


def allocate_thesis(problem: Problem) -> dict[int, tuple[int, ...]]:
    """Run Algorithm 1; returns ``{composite task index: [robot index per sub-task]}``."""
    free = problem.available.copy()
    unsold = np.ones(problem.n_tasks, dtype=bool)
    # Remembered evaluations (see the module docstring for why this is exact).
    known = np.zeros(problem.n_tasks, dtype=bool)
    doable = np.zeros(problem.n_tasks, dtype=bool)
    total = np.full(problem.n_tasks, np.inf)
    width = int(problem.task_size.max()) if problem.n_tasks else 0
    picks = np.full((problem.n_tasks, width), -1, dtype=np.intp)
    sold: dict[int, tuple[int, ...]] = {}
    if not problem.n_robots:
        return sold
    while True:
        stale = np.flatnonzero(unsold & ~known)
        if len(stale):
            d, t, p = _evaluate(problem, stale, free)
            doable[stale], total[stale] = d, t
            picks[stale, : p.shape[1]] = p
            known[stale] = d  # a task found undoable is looked at again next round
        bids = np.where(unsold & doable, -total, -np.inf)
        if not np.isfinite(bids).any():
            return sold
        best = int(np.argmax(bids))  # first composite task among equal totals
        robots = [int(r) for r in picks[best, : problem.task_size[best]]]
        sold[best] = tuple(robots)
        unsold[best] = False
        free[robots] = False
        # Forget every evaluation that relied on a robot just sold.
        uses_sold = np.isin(picks, robots).any(axis=1)
        known &= ~uses_sold
