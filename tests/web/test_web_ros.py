"""`tdl serve` bridged to a real team: desk robots started by `tdl launch` over real ROS 2, the
server a subprocess, clients real websockets. A server killed and restarted mid-mission loses
nothing: what happened while it was down comes back from the robots' replicated ledger, and the
journal holds every event of the mission once."""

from __future__ import annotations

import random
import sys
import time

import pytest
from webtools import REPO, TDL, Client, Serve

sys.path.insert(0, str(REPO / "tests" / "runtime"))
from desk import write_project  # noqa: E402
from ros_team import Team, clean_shm, rclpy_problem, shm_files  # noqa: E402

from tdl_web.journal import connect  # noqa: E402
from tdl_web.live import mission_events  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ALL = ["say", "work", "mark", "goTo", "flaky"]
ROBOTS = {"alpha": (60.000, 5.0, ALL), "bravo": (60.001, 5.0, ALL),
          "welder": (60.0, 5.0, ["weld", "say"])}  # built, never launched


@pytest.fixture
def team(tmp_path):
    problem = rclpy_problem()
    if problem:
        pytest.skip(f"ROS 2 test skipped: {problem}")
    project = write_project(tmp_path / "project", ROBOTS)
    build = tmp_path / "build"
    before = shm_files()
    t = Team(build, tmp_path, random.randint(1, 101))
    for cmd in (["build", str(project), "-o", str(build)], ["launch", str(build), "--dry-run"]):
        r = t.tdl(*cmd, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
    yield t
    t.stop()
    clean_shm(before)


def test_a_server_killed_mid_mission_and_restarted_loses_no_event(team):
    team.launch("alpha", "bravo")
    team.wait_ready("alpha", "bravo")
    serve = Serve(team.build, team.env, log=team.folder / "serve-1.log")
    try:
        c = Client(serve.ws_url, token=serve.token)
        c.wait_for(lambda m: m["type"] in ("robots", "snapshot") and len({r["name"] for r in m.get("robots", ())}) == 2
                   or len(c.snapshot["robots"]) == 2, timeout=20)
        placed = [{"id": "long", "name": "Medium", "lat": 60.000, "lng": 5.0},
                  {"id": "relay", "name": "Relay", "lat": 60.001, "lng": 5.0}]
        pv = c.request(type="preview", composite_tasks=placed[:1])["preview"]
        assert [(a["task"], a["robot"]) for a in pv["assignments"]] == [("job", "alpha")]  # the nearer robot
        r = c.request(type="submit", composite_tasks=placed, mission="web1")
        assert r["ok"] and r["mission"] == "web1" and [e["id"] for e in r["composite_tasks"]] == ["long", "relay"]
        again = c.request(type="submit", composite_tasks=placed, mission="web1")
        assert again["code"] == "duplicate"
        team.wait_note("start work", timeout=30)
        serve.kill()  # mid-mission: the 3 s work is running
        killed_at = time.time()
        team.wait_note("end work", timeout=30)  # it ends while no server watches
        time.sleep(0.5)
    finally:
        if serve.alive():
            serve.kill()
    serve = Serve(team.build, team.env, log=team.folder / "serve-2.log")
    try:
        c = Client(serve.ws_url, token=serve.token)

        def done(m) -> bool:
            ms = m.get("missions") or []
            return any(x["id"] == "web1" and x["status"] == "completed" for x in ms)
        if not done(c.snapshot):
            c.wait_for(done, timeout=40)
        final = None
        end = time.monotonic() + 30
        while final is None and time.monotonic() < end:  # a loaded machine may need more than one listen
            final = next((m for m in team.status()["missions"] if m["id"] == "web1"), None)
        assert final is not None, "tdl mission status never saw the ledger"
        assert final["status"] == "completed"
        h = c.request(type="history")["history"]
        assert [(x["id"], x["status"], x["source"]) for x in h] == [("web1", "completed", "web")]
        # cancel from the web reaches the running action
        r = c.request(type="submit", composite_tasks=[{"id": "slow", "name": "Long", "lat": 60.0, "lng": 5.0}],
                      mission="web2")
        assert r["ok"]
        end = time.monotonic() + 30
        while sum(1 for n in team.notes() if n[2] == "start work") < 2 and time.monotonic() < end:
            time.sleep(0.05)
        assert c.request(type="cancel", mission="web2", composite="nope")["code"] == "unknown_mission"
        assert c.request(type="cancel", mission="nothere")["code"] == "unknown_mission"
        assert c.request(type="cancel", mission="web2")["ok"]
        c.wait_for(lambda m: any(x["id"] == "web2" and x["status"] == "cancelled" for x in m.get("missions") or ()),
                   timeout=30)
        team.wait_note("work cancelled", timeout=10)
    finally:
        assert serve.stop() == 0, serve.output()
    db = connect(team.build / "journal.sqlite")
    assert db.execute("SELECT status FROM missions WHERE id = 'web2'").fetchone()[0] == "cancelled"
    rows = db.execute("SELECT tag, at, kind, text FROM events WHERE mission = 'web1' AND tag IS NOT NULL").fetchall()
    tags = [r["tag"] for r in rows]
    expected = {e["tag"] for e in mission_events(final, set())}
    assert expected <= set(tags), sorted(expected - set(tags))  # nothing lost
    assert len(tags) == len(set(tags))  # nothing twice
    late = [r for r in rows if r["at"] > killed_at and r["kind"] == "ended" and "work" in r["text"]]
    assert late, "the end of the work that finished while the server was down was recovered"
    attempts = db.execute("SELECT task, robot, outcome FROM attempts WHERE mission = 'web1' ORDER BY task").fetchall()
    assert {(a["task"], a["outcome"]) for a in attempts} == {("job", "completed"), ("first", "completed"),
                                                              ("second", "completed")}
