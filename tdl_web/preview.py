"""The allocation preview: which robot would take which sub-task of the placed composite tasks, at
what cost, and why a task cannot be served — before anything is sent. Pure.

It runs the same allocation library the auctioneer runs (runtime.allocation, default method), on
the robots as their heartbeats describe them (position, actions, idle or not) and the placed tasks'
definitions from the mission bundle (mission/tasks.json). The auction can still differ: robots
move, and their own bids decide.
"""

from __future__ import annotations

from runtime.allocation import CompositeTask, Robot, SubTask, allocate


def palette(tasks_json: dict) -> list[dict]:
    """The composite tasks the app offers: name, parameters, sub-tasks with actions and capable robots."""
    out = []
    for c in tasks_json.get("composite_tasks", ()):
        out.append({"name": c["name"], "parameters": list(c.get("parameters", ())),
                    "tasks": [{"name": t["name"], "actions": [a["name"] for a in t["actions"]],
                               "capable_robots": list(t.get("capable_robots", ()))} for t in c["tasks"]]})
    return out


def preview(placed: list[dict], definitions: dict[str, dict], robots: list[dict]) -> dict:
    """placed: [{"id", "name", "lat", "lng"}]; definitions: name -> tasks.json entry; robots: views
    ({"name", "state", "position", "actions"}). Returns {"assignments", "unassigned", "robots_considered"}."""
    unknown = [p for p in placed if p["name"] not in definitions]
    comps = []
    for i, p in enumerate(placed):
        d = definitions.get(p["name"])
        if d is None:
            continue
        comps.append(CompositeTask(id=p.get("id") or f"{p['name']}-{i + 1}", name=p["name"], lat=p["lat"], lng=p["lng"],
                                   tasks=tuple(SubTask(t["name"], frozenset(a["name"] for a in t["actions"]))
                                               for t in d["tasks"])))
    team = []
    for r in robots:
        pos = r.get("position")
        if pos is None:
            continue
        team.append(Robot(name=r["name"], lat=pos["lat"], lng=pos["lng"], actions=frozenset(r.get("actions") or ()),
                          available=r.get("state") == "idle"))
    result = {"assignments": [], "unassigned": [
        {"composite_task": p.get("id") or p["name"], "reason": "unknown_task",
         "detail": f"no composite task {p['name']!r} in the mission bundle"} for p in unknown],
        "robots_considered": [r.name for r in team]}
    if not comps:
        return result
    if not team:
        result["unassigned"] += [{"composite_task": c.id, "reason": "no_robot",
                                  "detail": "no robot with a known position is online"} for c in comps]
        return result
    alloc = allocate(team, comps, time_limit=0.5).to_json()
    result["assignments"] = alloc["assignments"]
    result["unassigned"] += alloc["unassigned"]
    result["total_cost"] = alloc["total_cost"]
    return result
