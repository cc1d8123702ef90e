"""`tdl new robot NAME` / `tdl new project DIR`: scaffold commented files that check clean.

What `ros2 pkg create` is to ROS packages: a robot file with PublishedData for lat/lng, a `setup:`
with a `cmd_vel` publisher and one simple action; a project with the project file (tdl.toml), a robot
file, a task file and a mission file (for `tdl mission submit`). Nothing is ever overwritten.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

ROBOT = '''\
# Robot {name}: what it can do (its simple actions, in Python) and which ROS nodes it runs.
# The language: docs/language.md. The action contract (`tdl`, `node`, `logger`, `robot_name`,
# seen by setup: and every action): docs/generator.md. Check with `tdl check`, build with `tdl build`.
robot {name}:
    # Topics the robot publishes its position on (std_msgs/String, in its namespace /{name}).
    PublishedData:
        lat: "lat"
        lng: "lng"

    # Runs once when the robot starts; every name bound here is seen by the simple actions.
    setup:
        from geometry_msgs.msg import Twist

        cmd_vel = node.create_publisher(Twist, "cmd_vel", 10)  # /{name}/cmd_vel

        def drive(forward, turn=0.0):
            msg = Twist()
            msg.linear.x = float(forward)
            msg.angular.z = float(turn)
            cmd_vel.publish(msg)

    # A simple action: a Python function body. Its parameters are given by the task that uses it
    # (`moveForward(args=("2.0")):` passes "2.0"). Return False to report a failure.
    simpleAction moveForward(seconds):
        logger.info(f"{{robot_name}}: forward for {{seconds}} s")
        drive(0.2)
        finished = tdl.sleep(float(seconds))  # returns early (False) if the action is cancelled
        drive(0.0)
        return finished
'''

TASKS = '''\
# Team tasks: what the robots do together, independent of which robot does what. Each task of a
# composite task is done by one robot that implements all its simple actions; `tdl allocate` and the
# runtime choose the robots. The language: docs/language.md.
compositeTask Patrol(lat, lng):
    task forward():
        moveForward(args=("2.0")):
'''

PROJECT = '''\
# The TDL project file: which .tdl files form the workspace, for tdl check, tdl build and the editor.
# sources: folders searched for .tdl files (default: the whole project); exclude: paths left out
# (hidden folders, build, install, log and node_modules always are).
sources = ["."]
exclude = []
'''

MISSION = '''\
# A mission for `tdl mission submit mission.yaml` (after `tdl build` and `tdl launch`): the composite
# tasks to perform, each with its parameters (here the position to patrol from).
composite_tasks:
  - name: Patrol
    lat: 60.36915
    lng: 5.35078
'''

README = '''\
# {title}

A TDL project: `robots/` holds the robots (one file each), `tasks.tdl` the team's tasks, `tdl.toml`
says which files form the workspace, and `mission.yaml` is a mission to run.

```sh
tdl check .                  # parse and check everything
tdl build . -o build         # one ROS 2 package per robot, and the mission bundle
tdl new robot rover -o robots  # another robot
```
'''


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="what", metavar="WHAT")
    sub.required = True
    r = sub.add_parser("robot", help="a commented robot file NAME.tdl", description="write a commented robot file")
    r.add_argument("name", metavar="NAME", help="the robot's name (letters, digits and '_'; a ROS 2 namespace)")
    r.add_argument("-o", "--out", default=".", metavar="DIR", help="the folder to write NAME.tdl in (default: .)")
    pr = sub.add_parser("project", help="a project folder: tdl.toml, a robot, a task file, a mission",
                        description="write a new project folder")
    pr.add_argument("dir", metavar="DIR", help="the project folder to create (it must not exist or be empty)")
    pr.add_argument("--robot", default="rover", metavar="NAME", help="the name of its first robot (default: rover)")


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "x", encoding="utf-8") as f:  # never overwrite
        f.write(text)
    print(f"created {path}")


def _bad_name(name: str) -> str | None:
    if not NAME_RE.match(name):
        return f"{name!r} is not a valid robot name (letters, digits and '_', not starting with a digit)"
    if name in ("robot", "compositeTask", "task", "simpleAction", "rosNode", "setup", "PublishedData",
                "Parameters", "id", "sync", "after", "args"):
        return f"{name!r} is a TDL keyword"
    return None


def run(args: argparse.Namespace) -> int:
    if args.what == "robot":
        problem = _bad_name(args.name)
        if problem:
            print(f"tdl new: {problem}", file=sys.stderr)
            return 2
        path = Path(args.out) / f"{args.name}.tdl"
        if path.exists():
            print(f"tdl new: {path} exists: not overwritten", file=sys.stderr)
            return 2
        _write(path, ROBOT.format(name=args.name))
        return 0
    root = Path(args.dir)
    problem = _bad_name(args.robot)
    if problem:
        print(f"tdl new: {problem}", file=sys.stderr)
        return 2
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        print(f"tdl new: {root} exists and is not an empty folder: nothing written", file=sys.stderr)
        return 2
    _write(root / "tdl.toml", PROJECT)
    _write(root / "robots" / f"{args.robot}.tdl", ROBOT.format(name=args.robot))
    _write(root / "tasks.tdl", TASKS)
    _write(root / "mission.yaml", MISSION)
    _write(root / "README.md", README.format(title=root.resolve().name))
    print(f"next: tdl check {root}")
    return 0
