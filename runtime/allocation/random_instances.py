"""Seeded random instances of the kind the issue benchmarks (shared by tests and bench).

Robots come in ``n_types`` types, each implementing a random subset of
``n_actions`` actions; every sub-task asks for one or two actions of some type,
so it is always implementable by at least that type (and often by others).
Positions are uniform in a box of about ``extent_deg`` degrees.
"""

from __future__ import annotations

import numpy as np

from .model import CompositeTask, Robot, SubTask


def random_instance(
    seed: int,
    n_robots: int,
    n_tasks: int,
    subtasks: int = 3,
    n_types: int = 5,
    n_actions: int = 8,
    busy_fraction: float = 0.0,
    extent_deg: float = 0.1,
    min_subtasks: int | None = None,
) -> tuple[tuple[Robot, ...], tuple[CompositeTask, ...]]:
    """Build ``(robots, composite_tasks)`` deterministically from ``seed``.

    ``min_subtasks`` (default ``subtasks``) lets the number of sub-tasks of each
    composite task vary in ``[min_subtasks, subtasks]``.
    """
    rng = np.random.default_rng(seed)
    actions = [f"a{i}" for i in range(n_actions)]
    types: list[list[str]] = []
    for _ in range(n_types):
        size = int(rng.integers(min(3, n_actions), min(5, n_actions) + 1))
        types.append(sorted(rng.choice(actions, size=size, replace=False).tolist()))
    lat0, lng0 = 48.0, 11.0
    robots = []
    for i in range(n_robots):
        kind = int(rng.integers(n_types))
        robots.append(
            Robot(
                name=f"r{i}",
                lat=lat0 + float(rng.uniform(0, extent_deg)),
                lng=lng0 + float(rng.uniform(0, extent_deg)),
                actions=frozenset(types[kind]),
                available=bool(rng.random() >= busy_fraction),
            )
        )
    low = subtasks if min_subtasks is None else min_subtasks
    tasks = []
    for c in range(n_tasks):
        subs = []
        for s in range(int(rng.integers(low, subtasks + 1))):
            kind = types[int(rng.integers(n_types))]
            size = int(rng.integers(1, min(2, len(kind)) + 1))
            subs.append(SubTask(name=f"s{s}", actions=frozenset(rng.choice(kind, size=size, replace=False).tolist())))
        tasks.append(
            CompositeTask(
                id=f"c{c}",
                name=f"task{c}",
                lat=lat0 + float(rng.uniform(0, extent_deg)),
                lng=lng0 + float(rng.uniform(0, extent_deg)),
                tasks=tuple(subs),
            )
        )
    return tuple(robots), tuple(tasks)
