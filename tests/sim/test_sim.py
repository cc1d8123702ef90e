"""The thesis's football scenario in the PyBullet simulation, end to end, headless, on sim time:
`tdl sim examples/football --mission examples/football/mission.json --record DIR` as a user runs it.
The drive models are tested without the engine; the world without ROS."""

from __future__ import annotations

import csv
import json
import math
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sim import drive
from sim.kinds import KINDS

REPO = Path(__file__).resolve().parents[2]
FOOTBALL = REPO / "examples" / "football"
TDL = [sys.executable, "-m", "tdl_cli.main"]


def rclpy_problem() -> str | None:
    r = subprocess.run([sys.executable, "-c", "import rclpy, pybullet, rosgraph_msgs.msg"], capture_output=True,
                       text=True, timeout=60)
    return None if r.returncode == 0 else (r.stderr.strip().splitlines() or ["?"])[-1]


def run_sim(tmp_path: Path, project: Path = FOOTBALL, *extra: str, mission: Path = FOOTBALL / "mission.json",
            timeout: float = 400) -> tuple[int, str, Path]:
    problem = rclpy_problem()
    if problem:
        pytest.skip(f"the simulation needs rclpy and pybullet: {problem}")
    record = tmp_path / "record"
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(1, 101)))
    if "--timeout" not in extra:
        extra = (*extra, "--timeout", "240")
    r = subprocess.run([*TDL, "sim", str(project), "--mission", str(mission), "--build",
                        str(tmp_path / "build"), "--record", str(record), *extra],
                       capture_output=True, text=True, env=env, timeout=timeout)
    return r.returncode, r.stdout + r.stderr, record


def events(record: Path) -> list[dict]:
    return [json.loads(line) for line in (record / "timeline.jsonl").read_text().splitlines()]


def assignments(record: Path) -> dict[str, str]:
    out = {}
    for e in events(record):
        if e["event"].startswith("assigned "):
            _, key, _, robot, *_ = e["event"].split()
            out[key.split("/", 1)[1]] = robot
    return out


def last(record: Path, name: str) -> tuple[float, float]:
    with open(record / f"trajectory_{name}.csv") as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]["x"]), float(rows[-1]["y"])


@pytest.mark.slow
def test_the_thesis_scenario_runs_end_to_end(tmp_path):
    code, out, record = run_sim(tmp_path)
    assert code == 0, out[-5000:]
    got = assignments(record)
    # the nearer capable team takes the penalty; the turtlebot, which cannot kick, keeps goal
    assert got["penalty/defend_goal"] == "turtlebot" and got["penalty/shoot_ball"] == "pioneer3at", got
    assert {got["show/spin_left"], got["show/spin_right"]} == {"youbot", "youbot_2"}
    ev = events(record)
    keeper = next(e["t"] for e in ev if "completed" in e["event"] and "defend_goal step 2 moveToGoal" in e["event"])
    kick = next(e["t"] for e in ev if "started" in e["event"] and "kickBall" in e["event"])
    assert kick >= keeper  # after("keeper_ready")
    bx, by = last(record, "ball")
    assert math.hypot(bx - 7.0, by) > 0.05, "the kick did not move the ball"
    tx, ty = last(record, "turtlebot")
    assert math.hypot(tx - 9.5, ty) < 0.5  # the keeper on its goal line
    done = next(e["t"] for e in ev if "mission" in e["event"] and "completed in" in e["event"])
    assert done < 120  # sim seconds
    assert (record / "field.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Traceback" not in out


@pytest.mark.slow
def test_a_team_that_cannot_be_staffed_is_reported_with_its_reason(tmp_path):
    # without the robots that can kick, the build itself says why (TDL102, at the task's line) ...
    project = tmp_path / "keeper_only"
    shutil.copytree(FOOTBALL, project)
    for name in ("pioneer3at", "youbot", "youbot_2"):
        (project / f"{name}.tdl").unlink()
    code, out, _ = run_sim(tmp_path, project)
    assert code == 1 and "tasks.tdl:14:3: error: no robot implements simple action 'kickBall' [TDL102]" in out, out
    # ... and with them built but not running, the runtime does, naming what is missing
    code, out, record = run_sim(tmp_path, FOOTBALL, "--robots", "turtlebot", "--timeout", "30")
    assert code == 1, out[-4000:]
    assert "penalty Play_Ball: unallocatable (no_capable_robot: no live robot implements every action of " \
           "sub-task 'shoot_ball' (goTo/2, moveToBall/0, kickBall/0))" in out, out[-4000:]
    assert "show Entertain_Humans: queued (too_few_robots" in out, out[-4000:]  # two spinners, one robot


def test_drive_models_honour_their_kind():
    dd, holo, skid = KINDS["turtlebot"], KINDS["youbot"], KINDS["pioneer3at"]
    assert drive.target(dd, 1.0, 0.5, 9.0) == (dd.max_speed, 0.0, dd.max_turn)  # no sideways, limits
    vx, vy, _ = drive.target(holo, 1.0, 1.0, 0.0)
    assert math.hypot(vx, vy) == pytest.approx(holo.max_speed) and vy > 0
    assert drive.target(skid, 0.0, 0.0, 1.0)[2] == pytest.approx(skid.turn_slip)  # skid steering slips
    v = (0.0, 0.0, 0.0)
    for _ in range(10):  # 0.1 s at the turtlebot's 1 m/s² reaches 0.1 m/s, not the command
        v = drive.step(dd, v, (0.26, 0.0, 0.0), 0.01)
    assert v[0] == pytest.approx(0.1)
    assert drive.to_body(*drive.to_world(0.3, 0.1, 1.0), 1.0) == pytest.approx((0.3, 0.1))


def test_the_world_pushes_the_ball_and_is_deterministic():
    pytest.importorskip("pybullet")
    from sim.bridge import make_client
    from sim.world import World

    def run():
        w = World(make_client(False), {"pioneer3at": {"kind": "pioneer3at", "start": [5.5, 0.0, 0.0]}})
        for _ in range(150):
            w.command("pioneer3at", 0.7, 0.0, 0.0)
            w.step(0.02)
        return w.ball_state()[:2], w.pose("pioneer3at")

    (bx, by), pose = run()
    assert bx > 7.5, "the robot drove into the ball and the ball moved"
    assert run() == ((bx, by), pose)


@pytest.mark.slow
def test_a_robot_killed_mid_run_is_replaced_and_the_mission_completes(tmp_path):
    import re
    import signal
    import threading

    if rclpy_problem():
        pytest.skip("the simulation needs rclpy and pybullet")
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(1, 101)))
    proc = subprocess.Popen([*TDL, "sim", str(FOOTBALL), "--mission", str(FOOTBALL / "mission.json"), "--build",
                             str(tmp_path / "build"), "--timeout", "240"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    lines, pids, killed = [], {}, threading.Event()
    timer = threading.Timer(400, proc.terminate)  # tdl sim stops what it started on SIGTERM
    timer.start()
    try:
        for line in proc.stdout:
            lines.append(line)
            m = re.search(r"started (\w+)/task_allocation \(pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if not killed.is_set() and "shoot_ball step 2 moveToBall on pioneer3at" in line and "started" in line:
                os.kill(pids["pioneer3at"], signal.SIGKILL)  # the shooter dies on its way to the ball
                killed.set()
        code = proc.wait()
    finally:
        timer.cancel()
    out = "".join(lines)
    assert killed.is_set(), out[-4000:]
    assert code == 0, out[-4000:]
    assert re.search(r"re-allocating \S+/penalty/shoot_ball: lost on pioneer3at", out), out[-4000:]
    assert re.search(r"assigned  \S+/penalty/shoot_ball -> youbot", out), out[-4000:]
    assert re.search(r"completed \S+/penalty Play_Ball", out)


@pytest.mark.slow
def test_the_same_seed_gives_the_same_assignments(tmp_path):
    runs = []
    for k in range(2):
        code, out, record = run_sim(tmp_path / str(k), FOOTBALL, "--seed", "7")
        assert code == 0, out[-4000:]
        runs.append((assignments(record), last(record, "turtlebot")))
    assert runs[0][0] == runs[1][0]
    assert math.dist(runs[0][1], runs[1][1]) < 0.3  # the keeper's final pose, within 0.3 m


@pytest.mark.slow
def test_the_thesis_scenario_with_every_robot_in_one_container(tmp_path):
    # tdl launch --container: the same nodes (each with its own name, namespace, parameters and
    # remaps) in one process, one executor; the allocation and the outcome are the same
    code, out, record = run_sim(tmp_path, FOOTBALL, "--container", "--no-web")  # the web server is not what it tests
    assert code == 0, out[-5000:]
    assert "[tdl launch] started container1 (pid" in out, out[-3000:]
    log = (tmp_path / "build" / "sim" / "robots.log").read_text()
    for robot in ("pioneer3at", "turtlebot", "youbot", "youbot_2"):
        assert f"loaded {robot}/task_allocation ({robot}_tdl.task_allocation)" in log
        assert f"loaded {robot}/gps ({robot}_tdl.nodes.gps)" in log
        assert f"started {robot}/task_allocation (pid" not in log  # no process of its own
    got = assignments(record)
    assert got["penalty/defend_goal"] == "turtlebot" and got["penalty/shoot_ball"] == "pioneer3at", got
    assert {got["show/spin_left"], got["show/spin_right"]} == {"youbot", "youbot_2"}
    bx, by = last(record, "ball")
    assert math.hypot(bx - 7.0, by) > 0.05, "the kick did not move the ball"
    assert "Traceback" not in out


def test_gui_without_a_display_fails_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(REPO)
    r = subprocess.run([*TDL, "sim", str(FOOTBALL), "--gui", "--build", str(tmp_path / "build")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.strip() == ("tdl sim: --gui needs a display (DISPLAY is not set); run without --gui for the "
                                "headless simulation")
    assert not (tmp_path / "build").exists()  # refused before building anything
    (tmp_path / "world.json").write_text('{"robots": {}}')
    r = subprocess.run([sys.executable, "-m", "sim.bridge", "--world", str(tmp_path / "world.json"), "--gui"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1] == "[sim] --gui needs a display (DISPLAY is not set)"
    assert "Traceback" not in r.stderr


def test_packed_messages_deserialise_to_the_message_they_stand_for():
    """sim/packed.py patches serialised Odometry and Clock in place: what a subscriber decodes must
    be the message built field by field, for any values (and frame names of any length)."""
    pytest.importorskip("rclpy")
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    from sim import packed

    rng = random.Random(7)
    for name in ("a", "pioneer3at", "r" * 37):
        odom = packed.odometry(Odometry, "field", f"{name}/base_link")
        for _ in range(20):
            values = [rng.randrange(0, 2**31), rng.randrange(0, 10**9)] + [rng.uniform(-50, 50) for _ in range(7)]
            m = deserialize_message(odom.pack(*values), Odometry)
            assert (m.header.frame_id, m.child_frame_id) == ("field", f"{name}/base_link")
            got = [m.header.stamp.sec, m.header.stamp.nanosec, m.pose.pose.position.x, m.pose.pose.position.y,
                   m.pose.pose.orientation.z, m.pose.pose.orientation.w, m.twist.twist.linear.x,
                   m.twist.twist.linear.y, m.twist.twist.angular.z]
            assert got == values
            assert (m.pose.pose.position.z, m.pose.pose.orientation.x, m.twist.twist.linear.z) == (0.0, 0.0, 0.0)
            assert list(m.pose.covariance) == [0.0] * 36
    clock = packed.Packed(Clock, packed.CLOCK_FIELDS)
    m = deserialize_message(clock.pack(12, 345_000_000), Clock)
    assert (m.clock.sec, m.clock.nanosec) == (12, 345_000_000)


def test_the_bridge_rates_are_whole_physics_steps():
    from sim.bridge import Rates
    from sim.world import PHYSICS_DT

    for hz, odom_hz in ((50, 25), (20, 20), (40, 20), (200, 25)):
        r = Rates(hz)
        assert r.steps * PHYSICS_DT == pytest.approx(1 / hz)
        assert 1 / (r.dt * r.odom_every) == pytest.approx(odom_hz)
        assert r.dt * r.fix_every == pytest.approx(0.2)


def test_the_world_waits_for_heartbeats_only_once_they_are_overdue():
    """The bridge waits while a robot's last heartbeat stamp is more than --max-lag behind the
    world; a stamp is up to one heartbeat period old by construction, so a bound at or under the
    period would stop the world until the robot was declared dead."""
    from sim.cli import heartbeat_period, max_lag

    for speed in (0, 0.5, 1, 2, 5, 8, 10, 20, 50, 100):
        beat = heartbeat_period(speed)
        assert max_lag(beat) >= beat + 0.5, speed
    assert max_lag(heartbeat_period(0)) <= 2.0  # unpaced: tight enough that awards start promptly
