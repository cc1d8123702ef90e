"""``default`` and ``optimal`` are exact where they claim to be, and their bounds are proven.

Two independent references: the brute force of conftest.py on tiny instances,
and a one-stage ILP written here (dense, big-M, not the library's two-stage
sparse one) on instances where every composite task can be served.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import Bounds, LinearConstraint, milp

import runtime.allocation.allocator as allocator
from runtime.allocation import allocate, check_allocation
from runtime.allocation.costs import geodesic_cost
from runtime.allocation.random_instances import random_instance


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-7, abs_tol=1e-6)


def reference_ilp(robots, tasks) -> tuple[int, float]:
    """Most tasks then least cost, as one ILP with a served-task weight above any total cost."""
    cost = geodesic_cost(robots, tasks)
    pairs = [
        (r, c, j)
        for c, t in enumerate(tasks)
        for j, sub in enumerate(t.tasks)
        for r, robot in enumerate(robots)
        if robot.available and sub.actions <= robot.actions
    ]
    n_x, n_c = len(pairs), len(tasks)
    weight = 1.0 + sum(cost[r, c] for r, c, _ in pairs)
    objective = np.array([cost[r, c] for r, c, _ in pairs] + [-weight] * n_c)
    rows, lows, highs = [], [], []
    for c, t in enumerate(tasks):
        for j in range(len(t.tasks)):
            row = np.zeros(n_x + n_c)
            row[[i for i, (_, pc, pj) in enumerate(pairs) if (pc, pj) == (c, j)]] = 1
            row[n_x + c] = -1
            rows.append(row), lows.append(0), highs.append(0)
    for r in range(len(robots)):
        row = np.zeros(n_x + n_c)
        row[[i for i, (pr, _, _) in enumerate(pairs) if pr == r]] = 1
        rows.append(row), lows.append(0), highs.append(1)
    res = milp(
        objective,
        constraints=[LinearConstraint(np.array(rows), lows, highs)] if rows else [],
        integrality=np.ones(n_x + n_c),
        bounds=Bounds(0, 1),
        options={"mip_rel_gap": 0},
    )
    assert res.status == 0
    served = int(round(res.x[n_x:].sum()))
    return served, float(sum(cost[r, c] for i, (r, c, _) in enumerate(pairs) if res.x[i] > 0.5))


@pytest.mark.parametrize("method", ["default", "optimal"])
def test_equal_to_brute_force_on_small_instances(method, small_instance, optimum):
    mismatches = []
    for seed in range(150):
        robots, tasks = small_instance(seed, max_robots=7, max_tasks=4)
        best = optimum(robots, tasks)
        result = allocate(robots, tasks, method=method)
        if result.served != best[0] or not close(result.total_cost, best[1]):
            mismatches.append((seed, best, result.served, result.total_cost))
        if result.lower_bound is not None:
            assert result.lower_bound <= best[1] * (1 + 1e-9) + 1e-6, seed
    assert not mismatches, mismatches[:5]


def test_equal_to_the_ilp_whenever_every_task_can_be_served():
    compared = 0
    for seed in range(400):
        rng = np.random.default_rng(seed)
        n_tasks = int(rng.integers(1, 7))
        robots, tasks = random_instance(
            seed,
            n_robots=int(rng.integers(n_tasks, 4 * n_tasks + 4)),
            n_tasks=n_tasks,
            min_subtasks=1,
            n_types=3,
            n_actions=5,
        )
        served, cost = reference_ilp(robots, tasks)
        if served < len(tasks):
            continue
        compared += 1
        result = allocate(robots, tasks)
        assert result.served == len(tasks), seed
        assert close(result.total_cost, cost), (seed, result.total_cost, cost)
        assert close(result.lower_bound, result.total_cost), seed  # exact, and certified as such
        assert result.served_upper_bound == len(tasks)
    assert compared >= 100  # the filter must leave enough instances to mean something


@pytest.fixture
def heuristic_only(monkeypatch):
    """Force the large-instance path (LP-guided heuristic, no ILP) on small instances."""
    monkeypatch.setattr(allocator, "ILP_MAX_PAIRS", -1)


def test_heuristic_path_is_valid_and_its_bounds_hold(heuristic_only, small_instance, optimum):
    equal_count = 0
    for seed in range(200):
        robots, tasks = small_instance(seed, max_robots=7, max_tasks=4)
        best_served, best_cost = optimum(robots, tasks)
        result = allocate(robots, tasks)
        assert check_allocation(robots, tasks, result) == [], seed
        assert result.served <= best_served
        assert result.served_upper_bound >= best_served, seed
        if result.served == best_served:
            equal_count += 1
            assert result.total_cost >= best_cost * (1 - 1e-9) - 1e-6
            assert result.lower_bound <= best_cost * (1 + 1e-9) + 1e-6, seed
    assert equal_count >= 190  # the heuristic reaches the optimal count almost always on these


def test_a_tiny_time_limit_still_gives_a_valid_answer(small_instance, optimum):
    for seed in range(60):
        robots, tasks = small_instance(seed, max_robots=7, max_tasks=4)
        for method in ("default", "optimal"):
            result = allocate(robots, tasks, method=method, time_limit=1e-6)
            assert check_allocation(robots, tasks, result) == [], seed
            assert result.served <= optimum(robots, tasks)[0]


def test_bounds_hold_on_a_larger_scarce_instance(heuristic_only):
    robots, tasks = random_instance(3, n_robots=60, n_tasks=30)
    result = allocate(robots, tasks, time_limit=0.3)
    assert check_allocation(robots, tasks, result) == []
    optimal = allocate(robots, tasks, method="optimal", time_limit=30)
    assert optimal.lower_bound == pytest.approx(optimal.total_cost, rel=1e-7)  # solved to optimality
    assert result.served_upper_bound >= optimal.served >= result.served
    if result.served == optimal.served:
        assert result.lower_bound <= optimal.total_cost * (1 + 1e-9)
        assert result.total_cost >= optimal.total_cost * (1 - 1e-9)
