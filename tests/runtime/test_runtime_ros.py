"""The runtime over real ROS 2: desk robots (the thesis's "pc" robots) started by `tdl launch`, one
process tree per robot, missions sent by `tdl mission`; isolated with ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST and a ROS_DOMAIN_ID of each test's own. Timestamps come from the actions' log lines.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
from desk import write_project
from ros_team import TDL, Hosts, Team, clean_shm, rclpy_problem, shm_files

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ALL = ["say", "work", "mark", "goTo", "flaky"]
ROBOTS = {  # 111 m apart, north of each other
    "alpha": (60.000, 5.0, ALL),
    "bravo": (60.001, 5.0, ALL),
    "charlie": (60.002, 5.0, ALL),
    "delta": (60.003, 5.0, ALL),
    "welder": (60.000, 5.0, ["weld", "say"]),  # built, never launched: nobody welds
}
_domains = iter(random.Random().sample(range(1, 102), 101))


@pytest.fixture(scope="module")
def desk_build(tmp_path_factory):
    problem = rclpy_problem()
    if problem:
        pytest.skip(f"ROS 2 test skipped: {problem}")
    root = tmp_path_factory.mktemp("desk")
    project = write_project(root / "project", ROBOTS)
    build = root / "build"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    for cmd in (["build", str(project), "-o", str(build)], ["launch", str(build), "--dry-run"]):  # dry run: colcon
        r = subprocess.run([*TDL, *cmd], capture_output=True, text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
    return build


@pytest.fixture
def team(desk_build, tmp_path):
    before = shm_files()
    t = Team(desk_build, tmp_path, next(_domains))
    yield t
    codes = t.stop()
    left = t.leftovers()
    clean_shm(before)
    assert not left, f"tdl launch left processes behind: {left}"
    bad = {r: (c, t.output(r)[-3000:]) for r, c in codes.items() if c != 0 and r not in t.killed}
    assert not bad, bad  # every robot not killed on purpose stopped cleanly


def at(robot: str, **extra) -> dict:
    lat, lng, _ = ROBOTS[robot]
    return {"lat": lat, "lng": lng, **extra}


def test_a_mission_runs_on_the_nearest_capable_robots_with_after_and_sync(team):
    team.start("alpha", "bravo", "charlie")  # alpha leads
    mission = {"composite_tasks": [
        {"id": "relay", "name": "Relay", **at("charlie")},  # charlie and bravo are nearest
        {"id": "weld", "name": "Weld", **at("alpha")},  # nobody welds: reported, the rest goes on
    ]}
    r = team.submit(mission, "--wait", "--format", "json", "--timeout", "40")
    out = json.loads(r.stdout)
    assert r.returncode == 1, r.stdout + r.stderr  # one composite task could not be served
    comps = {c["id"]: c for c in out["composites"]}
    assert comps["weld"]["status"] == "unallocatable" and comps["weld"]["reason"] == "no_capable_robot"
    assert "weld/1" in comps["weld"]["detail"]
    relay = comps["relay"]
    assert relay["status"] == "completed"
    assert {t["robot"] for t in relay["tasks"]} == {"bravo", "charlie"}
    notes = team.notes()
    first = next(t for t, _, text in notes if text == "mark first")
    second = next(t for t, _, text in notes if text == "mark second")
    assert second > first  # after("first_done")
    assert [text for _, _, text in notes].count("goTo 60.00200 5.00000") == 2  # the composite's position


def test_sync_members_start_together(team):
    team.launch("alpha", "bravo")
    team.wait_ready("alpha", "bravo")
    r = team.submit({"composite_tasks": [{"id": "lift", "name": "Lift", **at("alpha")}]}, "--wait", "--timeout", "30")
    assert r.returncode == 0, r.stdout + r.stderr
    marks = {text: t for t, _, text in team.notes() if text.startswith("mark ")}
    skew = abs(marks["mark left"] - marks["mark right"])
    print(f"sync start skew: {skew * 1000:.1f} ms")
    assert skew < 0.25


def test_a_robot_killed_mid_action_is_replaced_and_the_mission_completes(team):
    team.start("alpha", "bravo", "charlie")  # alpha leads
    proc = team.start_submit({"composite_tasks": [{"id": "c", "name": "Medium", **at("charlie")}]}, "m1", timeout=40)
    _, robot, _ = team.wait_note("start work")
    assert robot == "charlie"
    team.kill("charlie")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, out + err
    task = json.loads(out)["composites"][0]["tasks"][0]
    assert [a["outcome"] for a in task["attempts"]] == ["lost", "completed"]
    assert task["attempts"][1]["robot"] == "bravo"  # the next nearest


def test_the_auctioneer_killed_fails_over_and_nothing_runs_twice(team):
    team.start("alpha", "bravo", "charlie")  # alpha leads
    proc = team.start_submit({"composite_tasks": [{"id": "c", "name": "Medium", **at("charlie")}]}, "m1", timeout=40)
    team.wait_note("start work")
    team.kill("alpha")
    status = team.wait_ready("bravo", leader="bravo", timeout=20)  # how fast: bench/bench_runtime.py
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, out + err
    assert [n for n in team.notes() if n[2] == "start work"].__len__() == 1  # charlie's run, once
    assert status["term"] >= 2


def test_raising_false_and_timeouts_re_allocate_until_one_robot_succeeds(team):
    team.launch("alpha", "bravo", "charlie", "delta", params=("max_attempts:=4",))
    team.wait_ready("alpha", "bravo", "charlie", "delta")
    mission = {"composite_tasks": [{"id": "c", "name": "Flaky", **at("alpha")}], "action_timeout": 1.5}
    r = team.submit(mission, "--wait", "--format", "json", "--timeout", "45")
    assert r.returncode == 0, r.stdout + r.stderr
    attempts = json.loads(r.stdout)["composites"][0]["tasks"][0]["attempts"]
    assert [(a["robot"], a["outcome"]) for a in attempts] == \
        [("alpha", "failed"), ("bravo", "failed"), ("charlie", "failed"), ("delta", "completed")]
    reasons = [a["reason"] for a in attempts[:3]]
    assert "flaky fails on alpha" in reasons[0] and "returned False" in reasons[1] and "timed out" in reasons[2]
    assert any(text == "flaky cancelled" for _, robot, text in team.notes() if robot == "charlie")


def test_a_late_joining_robot_gets_queued_work(team):
    team.launch("alpha")
    team.wait_ready("alpha")
    r = team.submit({"composite_tasks": [{"id": "a", "name": "Long", **at("alpha")},  # alpha: busy for 30 s
                                         {"id": "b", "name": "Medium", **at("alpha")}]})
    assert r.returncode == 0, r.stderr
    team.wait_note("start work")
    team.launch("bravo")  # joins while b waits in the queue
    end = time.monotonic() + 60
    b = None
    while time.monotonic() < end:
        missions = {m["id"]: m for m in team.status()["missions"]}
        comps = {c["id"]: c for c in missions.get("m1", {}).get("composites", ())}
        b = comps.get("b")
        if b is not None and b["status"] == "completed":
            break
        time.sleep(0.5)
    assert b is not None and b["status"] == "completed", b
    assert b["tasks"][0]["robot"] == "bravo" and comps["a"]["tasks"][0]["robot"] == "alpha"
    assert team.tdl("mission", "cancel", "m1").returncode == 0


def test_cancel_reaches_the_running_action(team):
    team.launch("alpha", "bravo")
    team.wait_ready("alpha", "bravo")
    r = team.submit({"composite_tasks": [{"id": "c", "name": "Long", **at("alpha")}]})
    assert r.returncode == 0, r.stderr
    team.wait_note("start work")
    r = team.tdl("mission", "cancel", "m1")
    assert r.returncode == 0 and "m1/c: cancelled" in r.stdout, r.stdout + r.stderr
    team.wait_note("work cancelled", timeout=5)


def test_malformed_and_forged_messages_change_nothing(team):
    team.launch("alpha", "bravo")
    team.wait_ready("alpha", "bravo")
    proc = team.start_submit({"composite_tasks": [{"id": "c", "name": "Medium", **at("bravo")}]}, "m1", timeout=40)
    team.wait_note("start work")
    forge = Path(__file__).with_name("ros_forge.py")
    r = subprocess.run([sys.executable, str(forge)], env=team.env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, out + err
    task = json.loads(out)["composites"][0]["tasks"][0]
    assert [(a["robot"], a["outcome"]) for a in task["attempts"]] == [("bravo", "completed")]
    assert [n[2] for n in team.notes()].count("start work") == 1
    for robot in ("alpha", "bravo"):
        log = team.output(robot)
        assert log.count("dropped a message on /tdl/reports from forger: message: not JSON") <= 1
        assert "dropped a message" in log


def test_robots_on_two_network_hosts_run_one_mission(team):
    """alpha and bravo on separate hosts (network namespaces and a veth pair), DDS over UDP only."""
    try:
        hosts = Hosts(str(os.getpid() % 10000))
    except OSError as e:
        pytest.skip(f"robots on separate network hosts need `ip netns` (root): {e}")
    try:
        team.env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        team.launch("alpha", host=hosts.prefix(0))
        team.launch("bravo", host=hosts.prefix(1))
        mission = {"composite_tasks": [{"id": "relay", "name": "Relay", **at("bravo")}]}
        r = team.submit(mission, "--wait", "--format", "json", "--timeout", "40", host=hosts.prefix(0))
        assert r.returncode == 0, r.stdout + r.stderr + team.output("alpha")[-2000:] + team.output("bravo")[-2000:]
        relay = json.loads(r.stdout)["composites"][0]
        assert {t["robot"] for t in relay["tasks"]} == {"alpha", "bravo"}  # the work crossed the link
    finally:
        team.stop()
        hosts.close()
