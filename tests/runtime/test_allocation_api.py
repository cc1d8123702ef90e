"""The library surface: reasons for unserved tasks, the default cost, pluggable costs, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.allocation import CompositeTask, Reason, Robot, SubTask, allocate, geodesic_cost
from runtime.allocation.costs import haversine_m

MOVE, GRIP = frozenset({"move"}), frozenset({"grip"})


def team(task_id: str, *needs: frozenset[str], lat: float = 0.0) -> CompositeTask:
    return CompositeTask(task_id, task_id, lat, 0.0, tuple(SubTask(f"s{j}", a) for j, a in enumerate(needs)))


def reasons(robots, tasks, **kwargs) -> dict[str, Reason]:
    return {u.composite_task: u.reason for u in allocate(robots, tasks, **kwargs).unassigned}


@pytest.mark.parametrize("method", ["default", "thesis", "optimal"])
def test_each_reason(method):
    robots = (
        Robot("mover", 0, 0, MOVE),
        Robot("gripper", 0, 0, GRIP, available=False),
        Robot("mover2", 0, 0.001, MOVE),
    )
    tasks = (
        team("weld", frozenset({"weld"})),  # nobody can weld
        team("grab", GRIP),  # the only gripper is busy
        team("three", MOVE, MOVE, MOVE),  # three movers needed, two exist
        team("pair", MOVE, MOVE),  # could be served alone, but serving both singles serves more tasks
        team("single", MOVE),
        team("single2", MOVE),
    )
    assert reasons(robots, tasks, method=method) == {
        "weld": Reason.NO_CAPABLE_ROBOT,
        "grab": Reason.NO_CAPABLE_ROBOT_AVAILABLE,
        "three": Reason.TOO_FEW_ROBOTS,
        "pair": Reason.ROBOTS_ASSIGNED_ELSEWHERE,
    }


def test_reason_details_name_the_sub_task():
    robots = (Robot("m", 0, 0, MOVE),)
    result = allocate(robots, (team("t", MOVE, frozenset({"weld", "cut"})), team("u", MOVE, MOVE)))
    details = {u.composite_task: u.detail for u in result.unassigned}
    assert details["t"] == "no robot implements every action of sub-task 's1' (cut, weld)"
    assert "need 2 distinct free robots, but at most 1" in details["u"]


def test_geodesic_cost_is_great_circle_distance():
    robots = [Robot("a", 0.0, 0.0, MOVE), Robot("b", 48.137, 11.575, MOVE)]
    tasks = [team("equator", MOVE), CompositeTask("berlin", "b", 52.52, 13.405, (SubTask("s", MOVE),))]
    cost = geodesic_cost(robots, tasks)
    assert cost[0, 0] == 0.0
    assert cost[1, 1] == pytest.approx(504_000, rel=0.01)  # Munich-Berlin is about 504 km
    expected = haversine_m(
        np.array([[0.0], [48.137]]), np.array([[0.0], [11.575]]), np.array([[0.0, 52.52]]), np.array([[0.0, 13.405]])
    )
    np.testing.assert_allclose(cost, expected, rtol=1e-9, atol=1e-6)
    one_degree = geodesic_cost([Robot("x", 0, 0, MOVE)], [CompositeTask("y", "y", 1, 0, (SubTask("s", MOVE),))])[0, 0]
    assert one_degree == pytest.approx(111_195, rel=1e-4)


def test_infinite_cost_means_cannot():
    robots = (Robot("near", 0, 0, MOVE), Robot("far", 0, 0, MOVE))

    def geofence(rs, ts):
        return np.array([[math.inf], [7.0]])  # "near" may not enter the task's zone

    result = allocate(robots, (team("t", MOVE),), cost_model=geofence)
    assert [(a.robot, a.cost) for a in result.assignments] == [("far", 7.0)]


def test_per_sub_task_costs():
    robots = (Robot("x", 0, 0, MOVE), Robot("y", 0, 0, MOVE))

    def per_slot(rs, ts):
        return np.array([[1.0, 10.0], [2.0, 3.0]])  # (robot, sub-task)

    result = allocate(robots, (team("t", MOVE, MOVE),), cost_model=per_slot)
    assert {a.task: a.robot for a in result.assignments} == {"s0": "x", "s1": "y"}
    assert result.total_cost == 4.0


@pytest.mark.parametrize(
    ("matrix", "message"),
    [(np.zeros((3, 3)), "shape"), (np.array([[math.nan]]), "NaN"), (np.array([[-1.0]]), "negative")],
)
def test_bad_cost_models_are_rejected(matrix, message):
    with pytest.raises(ValueError, match=message):
        allocate((Robot("x", 0, 0, MOVE),), (team("t", MOVE),), cost_model=lambda rs, ts: matrix)


def test_bad_arguments_are_rejected():
    robots, tasks = (Robot("x", 0, 0, MOVE),), (team("t", MOVE),)
    with pytest.raises(ValueError, match="unknown method"):
        allocate(robots, tasks, method="fast")
    with pytest.raises(ValueError, match="time limit"):
        allocate(robots, tasks, time_limit=0)
    with pytest.raises(ValueError, match="robot names"):
        allocate(robots * 2, tasks)
    with pytest.raises(ValueError, match="no sub-task"):
        allocate(robots, (CompositeTask("e", "e", 0, 0, ()),))


def test_empty_instances():
    for method in ("default", "thesis", "optimal"):
        result = allocate((), (), method=method)
        assert (result.served, result.total_cost, result.assignments, result.unassigned) == (0, 0.0, (), ())
    assert allocate((), (team("t", MOVE),)).unassigned[0].reason is Reason.NO_CAPABLE_ROBOT
