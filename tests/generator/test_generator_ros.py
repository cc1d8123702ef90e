"""colcon builds the generated packages, and the built executables run under real rclpy.

The ROS processes run on localhost only, in a random ROS_DOMAIN_ID (fixture ros_env); the test process
itself never imports rclpy (tests/generator/ros_probe.py does the listening, in a subprocess).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from generator_helpers import HERE, colcon_build, ros_process_env, sourced

pytestmark = pytest.mark.slow


def probe(mode: str, robot: str, cmd: list[str], env: dict, timeout: float = 30) -> dict:
    r = subprocess.run([sys.executable, str(HERE / "ros_probe.py"), mode, robot, str(timeout), "--", *cmd],
                       capture_output=True, text=True, env=env, timeout=timeout + 60)
    assert r.returncode == 0, f"ros_probe failed:\n{r.stdout}\n{r.stderr}"
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_colcon_builds_every_football_package(football_install):
    names = sorted(p.name for p in football_install.iterdir() if (p / "share").is_dir())
    assert names == ["pioneer3at_tdl", "turtlebot_tdl", "youbot_2_tdl", "youbot_tdl"]
    for name in names:
        pkg = football_install / name
        assert (pkg / "share/ament_index/resource_index/packages" / name).is_file()
        # colcon built it as ros.ament_python (a package.xml it cannot read makes it plain Python)
        assert (pkg / "share" / name / "hook" / "ament_prefix_path.dsv").is_file()
        assert {p.name for p in (pkg / "lib" / name).iterdir()} == {"task_allocation", "run_action", "gps"}
        robot = name[: -len("_tdl")]
        assert (pkg / "share" / name / "launch" / f"{robot}.launch.py").is_file()
        assert (pkg / "share" / name / "launch" / f"{robot}.launch.yaml").is_file()
        assert (pkg / "share" / name / "config" / "task_allocation.yaml").is_file()


def test_colcon_builds_the_thesis_packages(thesis_out):
    install = colcon_build(thesis_out / "ros2_ws")
    names = sorted(p.name for p in install.iterdir() if (p / "share").is_dir())
    assert names == ["pc_tdl", "pioneer3at_tdl", "rover_tdl", "turtlebot_tdl", "youbot_2_tdl", "youbot_tdl"]
    assert (install / "turtlebot_tdl/share/turtlebot_tdl/config/move_base_node.yaml").is_file()
    assert {p.name for p in (install / "turtlebot_tdl/lib/turtlebot_tdl").iterdir()} == \
        {"task_allocation", "run_action", "odometry_source", "base_controller"}


@pytest.mark.ros
def test_task_allocation_reports_its_action_table_and_exits_cleanly_on_sigint(football_install, ros_env):
    exe = football_install / "pioneer3at_tdl/lib/pioneer3at_tdl/task_allocation"
    result = probe("listen", "pioneer3at", sourced(football_install, [str(exe)]), ros_process_env(ros_env))
    status = result.get("status")
    assert status, f"no status on /tdl/robots:\n{result['output']}"
    assert (status["schema"], status["version"]) == ("tdl.robot", 2)
    assert status["state"] == "idle" and status["error"] is None
    assert status["node"] == "/pioneer3at/task_allocation" and status["package"] == "pioneer3at_tdl"
    assert [a["name"] for a in status["actions"]] == ["goTo", "moveForward", "moveBackwards", "turnLeft",
                                                      "turnRight", "moveToGoal", "moveToBall", "kickBall"]
    assert status["actions"][0]["parameters"] == ["lat", "lng"]
    assert status["published_data"]["lat"]["topic"] == "/pioneer3at/lat"
    assert result["returncode"] == 0, result["output"]
    assert "Traceback" not in result["output"] and not result.get("killed")


@pytest.mark.ros
def test_an_exception_in_an_action_reports_the_tdl_file_and_line(football_install, ros_env):
    from generator_helpers import FOOTBALL

    exe = football_install / "turtlebot_tdl/lib/turtlebot_tdl/run_action"
    env = ros_process_env(ros_env)
    r = subprocess.run(sourced(football_install, [str(exe), "goTo", "north", "5.35"]), capture_output=True,
                       text=True, env=env, timeout=60)
    assert r.returncode == 1, r.stdout + r.stderr
    tdl = (FOOTBALL / "turtlebot.tdl").resolve()
    lines = tdl.read_text().split("\n")
    at = {i + 1 for i, ln in enumerate(lines) if "return (float(lng) - FIELD_LNG)" in ln}
    goto = {i + 1 for i, ln in enumerate(lines) if "x, y = to_xy(lat, lng)" in ln}
    assert f'File "{tdl}", line {goto.pop()}, in goTo [simpleAction goTo, generated robot.py:' in r.stderr
    assert f'File "{tdl}", line {at.pop()}, in to_xy [setup, generated robot.py:' in r.stderr
    assert "ValueError: could not convert string to float: 'north'" in r.stderr


@pytest.mark.ros
def test_example_actions_drive_a_robot_over_cmd_vel_and_odom(football_install, ros_env):
    exe = football_install / "youbot_tdl/lib/youbot_tdl/run_action"
    result = probe("sim", "youbot", sourced(football_install, [str(exe), "turnLeft", "90"]),
                   ros_process_env(ros_env), timeout=30)
    assert result["returncode"] == 0, result["output"]
    assert abs(result["pose"]["yaw"] - math.pi / 2) < 0.1
    assert math.hypot(result["pose"]["x"], result["pose"]["y"]) < 0.05
