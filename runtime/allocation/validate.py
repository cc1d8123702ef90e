"""An independent check that an allocation respects the rules, whoever produced it.

Written against the public dataclasses only (not the solvers' arrays), so it
can vouch for any method, and the runtime can run it before dispatching.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

from .costs import CostModel, geodesic_cost
from .model import Allocation, CompositeTask, Robot


def check_allocation(
    robots: Sequence[Robot],
    composite_tasks: Sequence[CompositeTask],
    allocation: Allocation,
    cost_model: CostModel | None = None,
    rel_tol: float = 1e-9,
) -> list[str]:
    """Every rule ``allocation`` breaks, as sentences; an empty list means it is valid.

    Rules: a robot gets at most one sub-task, only if it is available and
    implements every action of it; a composite task is served whole or not at
    all; every unserved task is listed once in ``unassigned``; the reported
    costs, ``served`` and ``total_cost`` match; the bounds bracket the result.
    """
    problems: list[str] = []
    robot_by_name = {r.name: (i, r) for i, r in enumerate(robots)}
    task_by_id = {t.id: (i, t) for i, t in enumerate(composite_tasks)}
    raw = (cost_model or geodesic_cost)(robots, composite_tasks)
    slot_offset: dict[str, int] = {}
    offset = 0
    for t in composite_tasks:
        slot_offset[t.id] = offset
        offset += len(t.tasks)

    for robot, times in Counter(a.robot for a in allocation.assignments).items():
        if times > 1:
            problems.append(f"robot {robot!r} is assigned {times} sub-tasks")
    staffed: dict[str, Counter[str]] = {}
    for a in allocation.assignments:
        if a.composite_task not in task_by_id:
            problems.append(f"assignment to unknown composite task {a.composite_task!r}")
            continue
        if a.robot not in robot_by_name:
            problems.append(f"assignment of unknown robot {a.robot!r}")
            continue
        c, task = task_by_id[a.composite_task]
        subs = {s.name: j for j, s in enumerate(task.tasks)}
        if a.task not in subs:
            problems.append(f"{a.composite_task!r} has no sub-task {a.task!r}")
            continue
        r, robot = robot_by_name[a.robot]
        sub = task.tasks[subs[a.task]]
        staffed.setdefault(a.composite_task, Counter())[a.task] += 1
        if not robot.available:
            problems.append(f"busy robot {a.robot!r} was assigned {a.composite_task}/{a.task}")
        missing = sub.actions - robot.actions
        if missing:
            problems.append(f"robot {a.robot!r} lacks {sorted(missing)} for {a.composite_task}/{a.task}")
        expected = (
            raw[r, c] if raw.shape[1] == len(composite_tasks) else raw[r, slot_offset[a.composite_task] + subs[a.task]]
        )
        if not math.isfinite(a.cost) or not math.isclose(a.cost, float(expected), rel_tol=rel_tol, abs_tol=1e-9):
            problems.append(
                f"{a.composite_task}/{a.task} by {a.robot!r}: cost {a.cost} but the cost model says {expected}"
            )

    for task_id, counts in staffed.items():
        task = task_by_id[task_id][1]
        names = [s.name for s in task.tasks]
        if set(counts) != set(names):
            problems.append(f"composite task {task_id!r} is partly served: {sorted(counts)} of {names}")
        for name, times in counts.items():
            if times > 1:
                problems.append(f"sub-task {task_id}/{name} has {times} robots")

    listed = Counter(u.composite_task for u in allocation.unassigned)
    for task_id, times in listed.items():
        if times > 1:
            problems.append(f"composite task {task_id!r} is listed {times} times as unassigned")
        if task_id in staffed:
            problems.append(f"composite task {task_id!r} is both served and unassigned")
        if task_id not in task_by_id:
            problems.append(f"unknown composite task {task_id!r} listed as unassigned")
    for t in composite_tasks:
        if t.id not in staffed and t.id not in listed:
            problems.append(f"composite task {t.id!r} is neither served nor listed as unassigned")

    if allocation.served != len(staffed):
        problems.append(f"served = {allocation.served} but {len(staffed)} composite tasks have robots")
    total = math.fsum(a.cost for a in allocation.assignments)
    if not math.isclose(allocation.total_cost, total, rel_tol=1e-9, abs_tol=1e-6):
        problems.append(f"total_cost = {allocation.total_cost} but the assignments add up to {total}")
    if allocation.lower_bound is not None and allocation.lower_bound > allocation.total_cost * (1 + 1e-9) + 1e-6:
        problems.append(f"lower_bound {allocation.lower_bound} exceeds total_cost {allocation.total_cost}")
    if allocation.served_upper_bound is not None and allocation.served_upper_bound < allocation.served:
        problems.append(f"served_upper_bound {allocation.served_upper_bound} < served {allocation.served}")
    return problems
