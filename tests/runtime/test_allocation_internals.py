"""The two exact building blocks the heuristic trusts: the Hall test and the dual bounds."""

from __future__ import annotations

import numpy as np
import pytest

import runtime.allocation.feasibility as feasibility
from runtime.allocation.feasibility import Feasibility
from runtime.allocation.problem import build_problem
from runtime.allocation.relaxation import cost_lower_bound_from_prices, served_upper_bound


@pytest.mark.parametrize("seed", range(40))
def test_hall_test_agrees_with_a_maximum_matching(seed, small_instance):
    robots, tasks = small_instance(seed, max_robots=12, max_tasks=6)
    problem = build_problem(robots, tasks)
    feas = Feasibility(problem)
    assert feas.uses_hall
    rng = np.random.default_rng(seed)
    for _ in range(20):
        chosen = [c for c in range(problem.n_tasks) if rng.random() < 0.5]
        slots = sum(len(tasks[c].tasks) for c in chosen)
        assert feas.fits(chosen) == (feas.matched_slots(chosen) == slots)


@pytest.mark.parametrize("seed", range(10))
def test_the_matching_fallback_answers_like_the_hall_test(monkeypatch, seed, small_instance):
    robots, tasks = small_instance(seed, max_robots=12, max_tasks=6)
    problem = build_problem(robots, tasks)
    hall = Feasibility(problem)
    monkeypatch.setattr(feasibility, "MAX_TYPES_FOR_HALL", -1)
    matching = Feasibility(problem)
    assert hall.uses_hall and not matching.uses_hall
    order = list(np.random.default_rng(seed).permutation(problem.n_tasks))
    assert matching.extend([], order) == hall.extend([], order)
    assert matching.servable_alone() == hall.servable_alone()


@pytest.mark.parametrize("seed", range(60))
def test_any_prices_give_valid_bounds(seed, small_instance, optimum):
    """Weak duality: the bound formulas must hold for arbitrary slot prices, not just the LP's."""
    robots, tasks = small_instance(seed, max_robots=7, max_tasks=4)
    problem = build_problem(robots, tasks)
    served, cost = optimum(robots, tasks)
    feas = Feasibility(problem)
    assert served_upper_bound(problem, feas.type_of_robot, feas.type_allowed) >= served
    rng = np.random.default_rng(seed)
    scale = float(np.nanmax(np.where(problem.allowed, problem.cost, np.nan))) if problem.allowed.any() else 1.0
    for _ in range(30):
        prices = rng.uniform(-0.5, 2.0, problem.n_slots) * scale
        for n in range(1, served + 1):
            # Dropping tasks from the optimum (costs are >= 0) serves n tasks for at most `cost`,
            # so a valid bound on "serve at least n" can never exceed it.
            assert cost_lower_bound_from_prices(problem, prices, n) <= cost + 1e-6
