"""``thesis`` is Algorithm 1 of the thesis, faithfully — including its flaws.

A plain loop transcription of Algorithm 1 (below) is the reference; the
vectorised, cached library version must sell exactly the same teams to exactly
the same robots, ties included.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.allocation import CompositeTask, Robot, SubTask, allocate
from runtime.allocation.costs import geodesic_cost
from runtime.allocation.random_instances import random_instance


def algorithm_1(robots, tasks, cost_model=None) -> dict[str, dict[str, str]]:
    """Algorithm 1 as written: bids are -cost, sequential pick, strict "beats", first robot on ties."""
    raw = np.asarray((cost_model or geodesic_cost)(robots, tasks), dtype=float)
    offsets = np.concatenate([[0], np.cumsum([len(t.tasks) for t in tasks])]).astype(int)

    def bid(r: int, c: int, j: int) -> float | None:
        robot, sub = robots[r], tasks[c].tasks[j]
        cost = raw[r, c] if raw.shape[1] == len(tasks) else raw[r, offsets[c] + j]
        if not sub.actions <= robot.actions or not math.isfinite(cost):
            return None  # a robot that lacks an action does not bid
        return -float(cost)

    available = [r.available for r in robots]
    unsold = list(range(len(tasks)))
    sold: dict[str, dict[str, str]] = {}
    while True:
        best_total, best = -math.inf, None
        for c in unsold:
            taken: list[int] = []
            total = 0.0
            for j in range(len(tasks[c].tasks)):
                pick, pick_bid = None, -math.inf
                for r in range(len(robots)):
                    b = bid(r, c, j)
                    if available[r] and r not in taken and b is not None and b > pick_bid:
                        pick, pick_bid = r, b
                if pick is None:
                    break
                taken.append(pick)
                total += pick_bid
            else:
                if total > best_total:
                    best_total, best = total, (c, taken)
        if best is None:
            return sold
        c, taken = best
        sold[tasks[c].id] = {tasks[c].tasks[j].name: robots[r].name for j, r in enumerate(taken)}
        unsold.remove(c)
        for r in taken:
            available[r] = False


def as_teams(result) -> dict[str, dict[str, str]]:
    teams: dict[str, dict[str, str]] = {}
    for a in result.assignments:
        teams.setdefault(a.composite_task, {})[a.task] = a.robot
    return teams


def test_sequential_trap_of_the_issue():
    """Sub-task 1 in {A:1, B:5}, sub-task 2 in {A:1, C:10}: the thesis pays 11, the optimum 6."""
    robots = (
        Robot("A", 0, 0, frozenset({"x", "y"})),
        Robot("B", 0, 0, frozenset({"x"})),
        Robot("C", 0, 0, frozenset({"y"})),
    )
    tasks = (CompositeTask("t", "trap", 0, 0, (SubTask("one", frozenset({"x"})), SubTask("two", frozenset({"y"})))),)
    costs = np.array([[1.0, 1.0], [5.0, math.inf], [math.inf, 10.0]])  # (robot, sub-task)

    def model(rs, ts):
        return costs

    thesis = allocate(robots, tasks, method="thesis", cost_model=model)
    assert as_teams(thesis) == {"t": {"one": "A", "two": "C"}}
    assert thesis.total_cost == pytest.approx(11.0)
    best = allocate(robots, tasks, cost_model=model)
    assert as_teams(best) == {"t": {"one": "B", "two": "A"}}
    assert best.total_cost == pytest.approx(6.0)
    assert best.lower_bound == pytest.approx(6.0)


def test_thesis_misses_a_coalition_that_exists():
    """The greedy first pick can make a team impossible that an optimal pick would staff."""
    robots = (Robot("A", 0, 0, frozenset({"x", "y"})), Robot("B", 0, 0.01, frozenset({"x"})))
    tasks = (CompositeTask("t", "t", 0, 0, (SubTask("one", frozenset({"x"})), SubTask("two", frozenset({"y"})))),)
    assert allocate(robots, tasks, method="thesis").served == 0
    assert allocate(robots, tasks).served == 1


@pytest.mark.parametrize("seed", range(60))
def test_library_thesis_equals_the_loop_transcription(seed):
    rng = np.random.default_rng(seed)
    robots, tasks = random_instance(
        seed,
        n_robots=int(rng.integers(0, 25)),
        n_tasks=int(rng.integers(0, 10)),
        subtasks=3,
        min_subtasks=1,
        n_types=int(rng.integers(1, 5)),
        n_actions=5,
        busy_fraction=0.2,
    )
    assert as_teams(allocate(robots, tasks, method="thesis")) == algorithm_1(robots, tasks)


@pytest.mark.parametrize("seed", range(40))
def test_ties_are_broken_like_the_loop(seed):
    """Integer costs make many equal bids and equal totals; the tie rules must match too."""
    rng = np.random.default_rng(seed)
    robots, tasks = random_instance(
        seed, n_robots=int(rng.integers(2, 12)), n_tasks=int(rng.integers(1, 6)), n_types=2, n_actions=3
    )
    n_slots = sum(len(t.tasks) for t in tasks)
    costs = rng.integers(0, 3, size=(len(robots), n_slots)).astype(float)
    costs[rng.random(costs.shape) < 0.1] = math.inf

    def model(rs, ts):
        return costs

    assert as_teams(allocate(robots, tasks, method="thesis", cost_model=model)) == algorithm_1(robots, tasks, model)
