"""Reading an allocation instance from its JSON form (already decoded), strictly.

An instance that is wrong in any way is rejected with an ``InstanceError``
whose message names the exact place (``composite_tasks[2].tasks[0].actions``)
and what is wrong there: an allocator that silently ignored a misspelt key
("availabel": false) would dispatch a busy robot.  The format is documented in
docs/allocation.md.  No file access here: ``cli.py`` reads the file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .model import CompositeTask, Robot, SubTask


class InstanceError(ValueError):
    """The instance is malformed; the message says where and why."""


@dataclass(frozen=True)
class Instance:
    """A parsed, validated instance."""

    robots: tuple[Robot, ...]
    composite_tasks: tuple[CompositeTask, ...]


_TOP_KEYS = {"robots": True, "composite_tasks": True}
_ROBOT_KEYS = {"name": True, "lat": True, "lng": True, "actions": True, "available": False}
_COMPOSITE_KEYS = {"id": True, "name": True, "lat": True, "lng": True, "tasks": True}
_SUBTASK_KEYS = {"name": True, "actions": True}


MAX_DEPTH = 64
"""Arrays and objects nested deeper than this are refused before decoding (an instance needs 4)."""
MAX_INT_DIGITS = 400
"""Longer integer literals are kept as text (``_LongNumber``): no instance needs one, and Python's
``int()`` refuses more than 4300 digits, ``float()`` overflows above 309."""


class _Object(dict):
    """A decoded JSON object that remembers the keys it saw more than once (reported by ``_object``)."""

    duplicates: tuple[str, ...] = ()


class _LongNumber(str):
    """An integer literal too long to be a number here (reported where it is read)."""


def _pairs(pairs: list[tuple[str, Any]]) -> _Object:
    obj = _Object(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        obj.duplicates = tuple(dict.fromkeys(k for k, _ in pairs if k in seen or seen.add(k)))
    return obj


def _int(text: str) -> int | _LongNumber:
    return _LongNumber(text) if len(text) > MAX_INT_DIGITS else int(text)


def _nesting_problem(text: str) -> tuple[int, int] | None:
    """(line, column), 1-based, of the first bracket nested deeper than ``MAX_DEPTH``, or None.
    Checked before ``json.loads``, whose decoder recurses once per level (a RecursionError)."""
    depth = 0
    in_string = escaped = False
    line, col = 1, 0
    for ch in text:
        col += 1
        if ch == "\n":
            line, col = line + 1, 0
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                return line, col
        elif ch in "]}":
            depth -= 1
    return None


def loads(text: str) -> Any:
    """Decode instance JSON strictly: a key twice in one object is remembered and reported (never
    "the last one wins"), over-long integers stay text, deep nesting is a ``json.JSONDecodeError``.
    Raises ``json.JSONDecodeError`` (with its position) on anything that is not JSON."""
    if text.count("[") + text.count("{") > MAX_DEPTH:  # cheap pre-test: most files are shallow
        where = _nesting_problem(text)
        if where is not None:
            line, col = where
            lines = text.split("\n")
            pos = sum(len(ln) + 1 for ln in lines[: line - 1]) + col - 1
            raise json.JSONDecodeError(f"nested more than {MAX_DEPTH} levels deep", text, pos)
    try:
        return json.loads(text, object_pairs_hook=_pairs, parse_int=_int)
    except RecursionError:  # should not happen after the depth test; never a traceback
        raise json.JSONDecodeError("nested too deeply", text, 0) from None


def _type_name(value: Any) -> str:
    if isinstance(value, _LongNumber):
        return f"a number of {len(value.lstrip('-'))} digits"
    return {dict: "an object", _Object: "an object", list: "an array", str: "a string", bool: "a boolean",
            type(None): "null"}.get(
        type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__
    )


def _object(value: Any, where: str, keys: dict[str, bool]) -> Mapping[str, Any]:
    """Check ``value`` is an object with exactly the allowed keys (True = required)."""
    if not isinstance(value, Mapping):
        raise InstanceError(f"{where}: must be an object, got {_type_name(value)}")
    duplicates = getattr(value, "duplicates", ())
    if duplicates:
        raise InstanceError(f"{where}: key {duplicates[0]!r} appears more than once (which one is meant?)")
    for key in value:
        if key not in keys:
            allowed = ", ".join(sorted(keys))
            raise InstanceError(f"{where}: unknown key {key!r} (allowed: {allowed})")
    for key, required in keys.items():
        if required and key not in value:
            raise InstanceError(f"{where}: missing required key {key!r}")
    return value


def _array(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise InstanceError(f"{where}: must be an array, got {_type_name(value)}")
    return value


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or isinstance(value, _LongNumber):
        raise InstanceError(f"{where}: must be a string, got {_type_name(value)}")
    if not value.strip():
        raise InstanceError(f"{where}: must not be empty")
    return value


def _coordinate(value: Any, where: str, limit: float) -> float:
    # bool is an int in Python; "lat": true is a mistake, not 1 degree.
    if isinstance(value, _LongNumber):
        raise InstanceError(f"{where}: must be between {-limit:g} and {limit:g}, got {_type_name(value)}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InstanceError(f"{where}: must be a number, got {_type_name(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond the float range (1 followed by 309 zeros)
        raise InstanceError(f"{where}: must be between {-limit:g} and {limit:g}, got an integer of "
                            f"{len(str(abs(value)))} digits") from None
    if not math.isfinite(number):
        raise InstanceError(f"{where}: must be a finite number, got {value!r}")
    if not -limit <= number <= limit:
        raise InstanceError(f"{where}: must be between {-limit:g} and {limit:g}, got {value!r}")
    return number


def _actions(value: Any, where: str) -> frozenset[str]:
    items = _array(value, where)
    seen: set[str] = set()
    for i, item in enumerate(items):
        action = _name(item, f"{where}[{i}]")
        if action in seen:
            raise InstanceError(f"{where}[{i}]: duplicate action {action!r}")
        seen.add(action)
    return frozenset(seen)


def _unique(name: str, seen: dict[str, str], where: str, what: str) -> None:
    if name in seen:
        raise InstanceError(f"{where}: duplicate {what} {name!r} (first at {seen[name]})")
    seen[name] = where


def parse_robot(value: Any, where: str = "robot") -> Robot:
    """One robot object → ``Robot``."""
    obj = _object(value, where, _ROBOT_KEYS)
    available = obj.get("available", True)
    if not isinstance(available, bool):
        raise InstanceError(f"{where}.available: must be true or false, got {_type_name(available)}")
    return Robot(
        name=_name(obj["name"], f"{where}.name"),
        lat=_coordinate(obj["lat"], f"{where}.lat", 90),
        lng=_coordinate(obj["lng"], f"{where}.lng", 180),
        actions=_actions(obj["actions"], f"{where}.actions"),
        available=available,
    )


def parse_composite_task(value: Any, where: str = "composite_task") -> CompositeTask:
    """One composite task object → ``CompositeTask`` (sub-task names unique within it)."""
    obj = _object(value, where, _COMPOSITE_KEYS)
    subs = _array(obj["tasks"], f"{where}.tasks")
    if not subs:
        raise InstanceError(f"{where}.tasks: must list at least one sub-task")
    parsed: list[SubTask] = []
    names: dict[str, str] = {}
    for i, sub in enumerate(subs):
        sub_where = f"{where}.tasks[{i}]"
        sub_obj = _object(sub, sub_where, _SUBTASK_KEYS)
        name = _name(sub_obj["name"], f"{sub_where}.name")
        _unique(name, names, f"{sub_where}.name", "sub-task name")
        actions = _actions(sub_obj["actions"], f"{sub_where}.actions")
        if not actions:
            raise InstanceError(f"{sub_where}.actions: must list at least one action")
        parsed.append(SubTask(name=name, actions=actions))
    return CompositeTask(
        id=_name(obj["id"], f"{where}.id"),
        name=_name(obj["name"], f"{where}.name"),
        lat=_coordinate(obj["lat"], f"{where}.lat", 90),
        lng=_coordinate(obj["lng"], f"{where}.lng", 180),
        tasks=tuple(parsed),
    )


def parse_instance(data: Any) -> Instance:
    """A decoded JSON document → ``Instance``, or ``InstanceError`` naming the first problem found."""
    obj = _object(data, "instance", _TOP_KEYS)
    robots: list[Robot] = []
    robot_names: dict[str, str] = {}
    for i, item in enumerate(_array(obj["robots"], "robots")):
        robot = parse_robot(item, f"robots[{i}]")
        _unique(robot.name, robot_names, f"robots[{i}].name", "robot name")
        robots.append(robot)
    tasks: list[CompositeTask] = []
    task_ids: dict[str, str] = {}
    for i, item in enumerate(_array(obj["composite_tasks"], "composite_tasks")):
        task = parse_composite_task(item, f"composite_tasks[{i}]")
        _unique(task.id, task_ids, f"composite_tasks[{i}].id", "composite task id")
        tasks.append(task)
    return Instance(robots=tuple(robots), composite_tasks=tuple(tasks))


def instance_to_json(instance: Instance) -> dict:
    """The inverse of ``parse_instance`` (handy for generators and tests)."""
    return {
        "robots": [
            {"name": r.name, "lat": r.lat, "lng": r.lng, "actions": sorted(r.actions), "available": r.available}
            for r in instance.robots
        ],
        "composite_tasks": [
            {
                "id": t.id,
                "name": t.name,
                "lat": t.lat,
                "lng": t.lng,
                "tasks": [{"name": s.name, "actions": sorted(s.actions)} for s in t.tasks],
            }
            for t in instance.composite_tasks
        ],
    }
