"""The instance format is read strictly: every mistake is rejected with its exact place."""

from __future__ import annotations

import copy
import math

import pytest

from runtime.allocation import Instance, InstanceError, instance_to_json, parse_instance
from runtime.allocation.random_instances import random_instance

GOOD = {
    "robots": [
        {"name": "r1", "lat": 48.1, "lng": 11.5, "actions": ["move", "grip"], "available": True},
        {"name": "r2", "lat": 48.2, "lng": 11.6, "actions": ["move"]},
    ],
    "composite_tasks": [
        {
            "id": "c1",
            "name": "fetch",
            "lat": 48.15,
            "lng": 11.55,
            "tasks": [{"name": "carry", "actions": ["move"]}, {"name": "hold", "actions": ["grip"]}],
        }
    ],
}


def broken(path: list, value=None, delete: bool = False) -> dict:
    data = copy.deepcopy(GOOD)
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_a_good_instance_parses():
    instance = parse_instance(GOOD)
    assert [r.name for r in instance.robots] == ["r1", "r2"]
    assert instance.robots[1].available is True  # "available" defaults to true
    assert instance.robots[0].actions == frozenset({"move", "grip"})
    assert instance.composite_tasks[0].tasks[1].actions == frozenset({"grip"})


def test_round_trip_through_json():
    robots, tasks = random_instance(4, 12, 5, busy_fraction=0.3)
    instance = Instance(robots, tasks)
    assert parse_instance(instance_to_json(instance)) == instance


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ([], "instance: must be an object, got an array"),
        ({"robots": []}, "instance: missing required key 'composite_tasks'"),
        (broken(["extra"], 1), "instance: unknown key 'extra'"),
        (broken(["robots"], {}), "robots: must be an array, got an object"),
        (broken(["robots", 0, "lat"], delete=True), "robots[0]: missing required key 'lat'"),
        (broken(["robots", 1, "availabel"], False), "robots[1]: unknown key 'availabel'"),
        (broken(["robots", 0, "lat"], math.nan), "robots[0].lat: must be a finite number, got nan"),
        (broken(["robots", 0, "lng"], math.inf), "robots[0].lng: must be a finite number, got inf"),
        (broken(["robots", 0, "lat"], "48"), "robots[0].lat: must be a number, got a string"),
        (broken(["robots", 0, "lat"], True), "robots[0].lat: must be a number, got a boolean"),
        (broken(["robots", 0, "lat"], 91), "robots[0].lat: must be between -90 and 90, got 91"),
        (broken(["robots", 0, "lng"], -180.5), "robots[0].lng: must be between -180 and 180, got -180.5"),
        (broken(["robots", 1, "name"], "r1"), "robots[1].name: duplicate robot name 'r1' (first at robots[0].name)"),
        (broken(["robots", 1, "name"], ""), "robots[1].name: must not be empty"),
        (broken(["robots", 1, "name"], 7), "robots[1].name: must be a string, got a number"),
        (broken(["robots", 0, "available"], "yes"), "robots[0].available: must be true or false, got a string"),
        (broken(["robots", 0, "actions"], "move"), "robots[0].actions: must be an array, got a string"),
        (broken(["robots", 0, "actions"], ["move", "move"]), "robots[0].actions[1]: duplicate action 'move'"),
        (broken(["robots", 0, "actions"], ["move", None]), "robots[0].actions[1]: must be a string, got null"),
        (broken(["composite_tasks", 0, "id"], delete=True), "composite_tasks[0]: missing required key 'id'"),
        (broken(["composite_tasks", 0, "tasks"], []), "composite_tasks[0].tasks: must list at least one sub-task"),
        (
            broken(["composite_tasks", 0, "tasks", 1, "name"], "carry"),
            "composite_tasks[0].tasks[1].name: duplicate sub-task name 'carry'",
        ),
        (
            broken(["composite_tasks", 0, "tasks", 0, "actions"], []),
            "composite_tasks[0].tasks[0].actions: must list at least one action",
        ),
        (
            broken(["composite_tasks", 0, "tasks", 0, "robot"], "r1"),
            "composite_tasks[0].tasks[0]: unknown key 'robot'",
        ),
        (broken(["composite_tasks", 0, "lat"], math.nan), "composite_tasks[0].lat: must be a finite number"),
    ],
)
def test_bad_instances_are_rejected_precisely(data, message):
    with pytest.raises(InstanceError) as error:
        parse_instance(data)
    assert str(error.value).startswith(message)


def test_duplicate_composite_task_ids_are_rejected():
    data = copy.deepcopy(GOOD)
    data["composite_tasks"].append(copy.deepcopy(data["composite_tasks"][0]))
    with pytest.raises(InstanceError, match=r"composite_tasks\[1\]\.id: duplicate composite task id 'c1'"):
        parse_instance(data)


def test_duplicate_composite_task_names_are_allowed():
    """Two 'fetch' jobs are normal; only the id identifies a composite task."""
    data = copy.deepcopy(GOOD)
    data["composite_tasks"].append(dict(copy.deepcopy(data["composite_tasks"][0]), id="c2"))
    assert [t.name for t in parse_instance(data).composite_tasks] == ["fetch", "fetch"]
