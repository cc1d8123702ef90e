"""Shared helpers for the allocation tests: small random instances and a brute-force optimum.

The brute force knows nothing of the library's solvers: it enumerates every way
to staff every subset of composite tasks, with its own capability and
availability rules and the cost model called directly, so agreeing with it
means something.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from runtime.allocation.costs import geodesic_cost
from runtime.allocation.model import CompositeTask, Robot
from runtime.allocation.random_instances import random_instance


def small_random_instance(
    seed: int, max_robots: int = 9, max_tasks: int = 5
) -> tuple[tuple[Robot, ...], tuple[CompositeTask, ...]]:
    """A varied small instance: sizes, types, actions and busy robots all drawn from ``seed``."""
    rng = np.random.default_rng(10_000 + seed)
    n_actions = int(rng.integers(2, 6))
    return random_instance(
        seed,
        n_robots=int(rng.integers(0, max_robots + 1)),
        n_tasks=int(rng.integers(0, max_tasks + 1)),
        subtasks=int(rng.integers(1, 4)),
        min_subtasks=1,
        n_types=int(rng.integers(1, 5)),
        n_actions=n_actions,
        busy_fraction=float(rng.choice([0.0, 0.0, 0.3])),
        extent_deg=float(rng.choice([0.001, 0.1])),
    )


def brute_force(robots, tasks, cost_model: Callable | None = None) -> tuple[int, float]:
    """(most composite tasks servable, least total cost at that count), by exhaustive search."""
    raw = np.asarray((cost_model or geodesic_cost)(robots, tasks), dtype=float)
    per_task = raw.shape[1] == len(tasks)
    offsets = np.concatenate([[0], np.cumsum([len(t.tasks) for t in tasks])]).astype(int)

    def cost(r: int, c: int, j: int) -> float:
        return float(raw[r, c] if per_task else raw[r, offsets[c] + j])

    def can(r: int, c: int, j: int) -> bool:
        robot, sub = robots[r], tasks[c].tasks[j]
        return robot.available and sub.actions <= robot.actions and math.isfinite(cost(r, c, j))

    best = (0, 0.0)

    def staff(c: int, j: int, used: frozenset[int], served: int, total: float) -> None:
        nonlocal best
        if j == len(tasks[c].tasks):
            serve(c + 1, used, served + 1, total)
            return
        for r in range(len(robots)):
            if r not in used and can(r, c, j):
                staff(c, j + 1, used | {r}, served, total + cost(r, c, j))

    def serve(c: int, used: frozenset[int], served: int, total: float) -> None:
        nonlocal best
        if c == len(tasks):
            if served > best[0] or (served == best[0] and total < best[1]):
                best = (served, total)
            return
        staff(c, 0, used, served, total)
        serve(c + 1, used, served, total)

    serve(0, frozenset(), 0, 0.0)
    return best


@pytest.fixture(scope="session")
def optimum() -> Callable:
    return brute_force


@pytest.fixture(scope="session")
def small_instance() -> Callable:
    return small_random_instance
