"""Every method, on 1000 random instances each, returns an allocation that obeys the rules.

The rules are checked by ``check_allocation`` (no partly served team, no robot
twice, capabilities and availability respected, bookkeeping consistent); the
second half of this file shows the checker does catch each kind of violation,
so a pass here is not vacuous.
"""

from __future__ import annotations

import dataclasses

import pytest

from runtime.allocation import Allocation, Assignment, CompositeTask, Robot, SubTask, allocate, check_allocation

N_INSTANCES = 1000


@pytest.mark.parametrize("method", ["thesis", "default", "optimal"])
def test_every_method_is_valid_on_1000_random_instances(method, small_instance):
    failures = {}
    served = 0
    for seed in range(N_INSTANCES):
        robots, tasks = small_instance(seed)
        result = allocate(robots, tasks, method=method)
        problems = check_allocation(robots, tasks, result)
        if problems:
            failures[seed] = problems
        served += result.served
    assert not failures, dict(list(failures.items())[:5])
    assert served > N_INSTANCES  # the instances do exercise real assignments, not only empty ones


def _fleet() -> tuple[tuple[Robot, ...], tuple[CompositeTask, ...]]:
    robots = (
        Robot("a", 48.0, 11.0, frozenset({"move", "grip"})),
        Robot("b", 48.001, 11.0, frozenset({"move"})),
        Robot("c", 48.002, 11.0, frozenset({"grip"})),
        Robot("busy", 48.0, 11.0, frozenset({"move", "grip"}), available=False),
    )
    tasks = (
        CompositeTask(
            "t1", "fetch", 48.0, 11.001, (SubTask("carry", frozenset({"move"})), SubTask("hold", frozenset({"grip"})))
        ),
        CompositeTask("t2", "look", 48.0, 11.002, (SubTask("see", frozenset({"camera"})),)),
    )
    return robots, tasks


def _valid() -> tuple[tuple[Robot, ...], tuple[CompositeTask, ...], Allocation]:
    robots, tasks = _fleet()
    result = allocate(robots, tasks)
    assert check_allocation(robots, tasks, result) == []
    assert result.served == 1
    return robots, tasks, result


def _with(result: Allocation, assignments: list[Assignment]) -> Allocation:
    total = sum(a.cost for a in assignments)
    return dataclasses.replace(result, assignments=tuple(assignments), total_cost=total)


def test_checker_catches_a_robot_used_twice():
    robots, tasks, result = _valid()
    first, second = result.assignments
    broken = _with(result, [first, dataclasses.replace(second, robot=first.robot, cost=first.cost)])
    assert any("assigned 2 sub-tasks" in p for p in check_allocation(robots, tasks, broken))


def test_checker_catches_a_partly_served_team():
    robots, tasks, result = _valid()
    broken = _with(result, [result.assignments[0]])
    assert any("partly served" in p for p in check_allocation(robots, tasks, broken))


def test_checker_catches_a_missing_capability():
    robots, tasks, result = _valid()
    hold = next(a for a in result.assignments if a.task == "hold")
    others = [a for a in result.assignments if a.task != "hold" and a.robot != "b"]
    broken = _with(result, others + [dataclasses.replace(hold, robot="b")])
    assert any("lacks ['grip']" in p for p in check_allocation(robots, tasks, broken))


def test_checker_catches_a_busy_robot():
    robots, tasks, result = _valid()
    broken = _with(
        result, [dataclasses.replace(a, robot="busy") if a.task == "carry" else a for a in result.assignments]
    )
    assert any("busy robot" in p for p in check_allocation(robots, tasks, broken))


def test_checker_catches_bookkeeping_errors():
    robots, tasks, result = _valid()
    assert any("total_cost" in p for p in check_allocation(robots, tasks, dataclasses.replace(result, total_cost=1.0)))
    assert any("served =" in p for p in check_allocation(robots, tasks, dataclasses.replace(result, served=2)))
    assert any(
        "neither served" in p for p in check_allocation(robots, tasks, dataclasses.replace(result, unassigned=()))
    )
    wrong_cost = [dataclasses.replace(a, cost=a.cost + 5) for a in result.assignments]
    assert any("cost model says" in p for p in check_allocation(robots, tasks, _with(result, wrong_cost)))
    low = dataclasses.replace(result, lower_bound=result.total_cost * 2)
    assert any("lower_bound" in p for p in check_allocation(robots, tasks, low))
