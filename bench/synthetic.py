"""A large synthetic TDL workspace for benchmarks (and for tests that want volume).

    make_workspace(dest_dir, robots=50, actions=40, composites=300, seed=0) -> list[Path]

writes `robot_NN.tdl` files (a setup block, PublishedData, `actions` simple actions with realistic
Python bodies of 3-8 lines, two custom ROS nodes and a provided node with a YAML Parameters block:
about 400 lines each) and one `tasks.tdl` with `composites` composite tasks of 1-4 tasks each, and
returns the paths written (robot files first, tasks.tdl last). The default is about 20,000 lines.

The workspace is valid: no errors and no warnings (at most TDL301 hints, for simple actions that no
task happens to use). Every task is built from one robot's actions (so some robot can do it),
the tasks of a composite task come from distinct robots (so a team can be found), `after` only names
ids of earlier tasks and `sync` only joins first actions (so there is no cycle). Robot files alternate
between tab and four-space indentation. The same arguments always give the same files.

Run it to write a workspace: `python bench/synthetic.py DEST [--robots N] [--actions N] [--composites N]`.
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

VERBS = ["goTo", "moveTo", "pick", "place", "scan", "dock", "undock", "charge", "inspect", "grip", "release",
         "turnLeft", "turnRight", "moveForward", "moveBackward", "lift", "lower", "photograph", "measure",
         "follow", "patrol", "wait", "signal", "report", "calibrate", "align", "push", "pull", "open", "close",
         "map", "localize", "sample", "spray", "weld", "drill", "sort", "count", "carry", "deliver"]
OBJECTS = ["", "Box", "Shelf", "Door", "Ball", "Goal", "Tool", "Part", "Area", "Target", "Station", "Arm",
           "Camera", "Light", "Sensor", "Valve"]
PARAMS = ["target", "distance", "speed", "angle", "duration", "label", "height", "count", "zone", "mode"]
TOPICS = ["lat", "lng", "battery", "status", "pose", "odom", "scan", "temperature"]


def _catalogue(size: int, rng: random.Random) -> list[tuple[str, tuple[str, ...]]]:
    """`size` distinct action names, each with a fixed parameter list (the same in every robot)."""
    names: list[str] = []
    seen: set[str] = set()
    while len(names) < size:
        name = rng.choice(VERBS) + rng.choice(OBJECTS)
        if name in seen:
            name = f"{name}{len(names)}"
        seen.add(name)
        names.append(name)
    result = []
    for name in names:
        if name.startswith("goTo"):
            params: tuple[str, ...] = ("lat", "lng")
        else:
            params = tuple(rng.sample(PARAMS, rng.choice([0, 1, 1, 1, 2, 2, 3])))
        result.append((name, params))
    return result


def _body(name: str, params: tuple[str, ...], rng: random.Random) -> list[str]:
    """A realistic simple-action body (Python, 0-based relative indentation as 4-space units)."""
    p = list(params) or ["None"]
    first = p[0]
    kind = rng.randrange(6)
    if kind == 0:
        lines = [
            f"rospy.loginfo('{name}: start %s', {first})",
            "twist = Twist()",
            f"twist.linear.x = float({first}) * SPEED_SCALE" if params else f"twist.linear.x = 0.{rng.randint(1, 9)}",
            f"for _ in range({rng.randint(5, 60)}):",
            "    cmd_pub.publish(twist)",
            f"    time.sleep({rng.choice([0.05, 0.1, 0.2, 0.25])})",
            "cmd_pub.publish(Twist())",
        ]
    elif kind == 1:
        lines = [
            "client = actionlib.SimpleActionClient('move_base', MoveBaseAction)",
            "goal = MoveBaseGoal()",
            f"goal.target_pose.pose.position.x = float({p[-1]})" if params else "goal.target_pose.pose.position.x = 0.0",
            f"goal.target_pose.pose.position.y = float({first})" if params else "goal.target_pose.pose.position.y = 0.0",
            "client.send_goal(goal)",
            f"if not client.wait_for_result(rospy.Duration({rng.randint(10, 120)}.0)):",
            "    raise RuntimeError('goal not reached: %s' % client.get_state())",
        ]
    elif kind == 2:
        lines = [
            "readings = []",
            f"while len(readings) < {rng.randint(3, 12)}:",
            "    msg = rospy.wait_for_message('scan', LaserScan, timeout=TIMEOUT)",
            "    valid = [r for r in msg.ranges if msg.range_min < r < msg.range_max]",
            "    if valid:",
            "        readings.append(min(valid))",
            f"status_pub.publish(String(data='{name} %s' % (sum(readings) / len(readings))))",
        ]
    elif kind == 3:
        lines = [
            "try:",
            f"    servo.set_angle(int({first}))" if params else f"    servo.set_angle({rng.randint(0, 180)})",
            "except (IOError, ValueError) as exc:",
            f"    rospy.logwarn('{name} failed: %s', exc)",
            "    return False",
            "return True",
        ]
    elif kind == 4:
        lines = [
            f"values = {{'action': '{name}', 'args': [{', '.join(params)}]}}",
            "state.setdefault('history', []).append(values)",
            "print(json.dumps(values))",
        ]
    else:
        lines = [
            "angle = math.radians(float(%s))" % (first if params else rng.randint(10, 350)),
            "twist = Twist()",
            f"twist.angular.z = 0.{rng.randint(1, 9)} if angle > 0 else -0.{rng.randint(1, 9)}",
            f"for step in range(int(abs(angle) / 0.0{rng.randint(1, 9)})):",
            "    cmd_pub.publish(twist)",
        ]
    if rng.random() < 0.15:
        lines.insert(0, f"# {name}: generated for the benchmark")
    return lines


SETUP = [
    "import json",
    "import math",
    "import time",
    "import rospy",
    "import actionlib",
    "from std_msgs.msg import String",
    "from geometry_msgs.msg import Twist",
    "from sensor_msgs.msg import LaserScan",
    "from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal",
    "",
    "rospy.init_node('{robot}', anonymous=True)",
    "cmd_pub = rospy.Publisher('cmd_vel', Twist, queue_size=10)",
    "status_pub = rospy.Publisher('status', String, queue_size=10)",
    "SPEED_SCALE = {scale}",
    "TIMEOUT = 10.0",
    "state = {{}}",
    "servo = None",
]

NODE = [
    "import rospy",
    "from std_msgs.msg import String",
    "",
    "rospy.init_node('{node}', anonymous=True)",
    "pub = rospy.Publisher('{topic}', String, queue_size=50)",
    "rate = rospy.Rate({hz})",
    "count = 0",
    "while not rospy.is_shutdown():",
    "    count += 1",
    "    pub.publish(String(data=str(count)))",
    "    rate.sleep()",
]

PARAMETERS = [
    "controller_frequency: {hz}.0",
    "recovery_behavior_enabled: true",
    "local_costmap:",
    "  global_frame: map",
    "  robot_base_frame: base_link",
    "  update_frequency: 5.0",
    "  width: {width}.0",
    "  height: {width}.0",
]


def _robot_file(index: int, actions: list[tuple[str, tuple[str, ...]]], rng: random.Random) -> str:
    name = f"robot_{index:02d}"
    tab = "\t" if index % 2 == 0 else "    "
    out = [f"robot {name}:", "", f"{tab}PublishedData:"]
    for topic in rng.sample(TOPICS, 3):
        out.append(f"{tab}{tab}{topic}: \"{name}/{topic}\"")
    out += ["", f"{tab}setup:"]
    out += [f"{tab}{tab}{line.format(robot=name, scale=rng.choice([0.5, 1.0, 1.5]))}" if line else ""
            for line in SETUP]
    out.append("")
    for action, params in actions:
        out.append(f"{tab}simpleAction {action}({', '.join(params)}):")
        for line in _body(action, params, rng):
            depth = (len(line) - len(line.lstrip(" "))) // 4
            out.append(tab * (2 + depth) + line.lstrip(" "))
        out.append("")
    for n in range(2):
        node = f"{name}_node_{n}"
        out.append(f"{tab}rosNode {node}():")
        for line in NODE:
            depth = (len(line) - len(line.lstrip(" "))) // 4
            text = line.lstrip(" ").format(node=node, topic=rng.choice(TOPICS), hz=rng.choice([5, 10, 20]))
            out.append(tab * (2 + depth) + text if text else "")
        out.append("")
    out.append(f"{tab}rosNode move_base(\"move_base\", \"move_base_node\"):")
    out.append(f"{tab}{tab}Parameters:")
    for line in PARAMETERS:
        out.append(f"{tab}{tab}{tab}{line.format(hz=rng.choice([5, 10]), width=rng.choice([20, 40]))}")
    return "\n".join(out) + "\n"


def _tasks_file(composites: int, robot_actions: list[list[tuple[str, tuple[str, ...]]]], rng: random.Random) -> str:
    out = ["# Composite tasks of the synthetic benchmark workspace.", ""]
    values = ["\"A\"", "\"B\"", "\"shelf_3\"", "\"90\"", "\"1.5\"", "\"north\""]
    for c in range(composites):
        out.append(f"compositeTask mission_{c:03d}(lat, lng):")
        team = rng.sample(range(len(robot_actions)), min(len(robot_actions), rng.choice([1, 2, 2, 3, 3, 4])))
        ids: list[str] = []
        sync_first = len(team) >= 2 and rng.random() < 0.25
        for t, robot in enumerate(team):
            out.append(f"    task step_{t}():")
            chosen = rng.sample(robot_actions[robot], rng.randint(2, 4))
            new_ids = []
            for k, (action, params) in enumerate(chosen):
                opts = []
                if params == ("lat", "lng") and rng.random() < 0.7:
                    opts.append("lat, lng")
                elif params:
                    opts.append("args=(" + ", ".join(rng.choice(values) for _ in params) + ")")
                if k == 0 and sync_first and t < 2:
                    opts.append("sync(1)")
                if k > 0 and ids and rng.random() < 0.3:
                    opts.append(f"after(\"{rng.choice(ids)}\")")
                if rng.random() < 0.3:
                    ident = f"c{c}_t{t}_a{k}"
                    opts.append(f"id=\"{ident}\"")
                    new_ids.append(ident)
                out.append(f"        {action}({', '.join(opts)}):")
            ids.extend(new_ids)  # later tasks may wait for this one's ids, never the other way round
        out.append("")
    return "\n".join(out)


def make_workspace(dest_dir, robots: int = 50, actions: int = 40, composites: int = 300,
                   seed: int = 0) -> list[Path]:
    """Write the synthetic workspace into `dest_dir` (created if missing); return the files written."""
    rng = random.Random(seed)
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    catalogue = _catalogue(max(2 * actions, actions + 20), rng)
    robot_actions = []
    paths = []
    for i in range(robots):
        mine = rng.sample(catalogue, actions)
        robot_actions.append(mine)
        path = dest / f"robot_{i:02d}.tdl"
        path.write_text(_robot_file(i, mine, rng), encoding="utf-8")
        paths.append(path)
    tasks = dest / "tasks.tdl"
    tasks.write_text(_tasks_file(composites, robot_actions, rng), encoding="utf-8")
    paths.append(tasks)
    return paths


def make_small_workspace(dest_dir, files: int = 1000, seed: int = 0) -> list[Path]:
    """Many small files, as a team that keeps one robot or one mission per file would write them:
    about 69% robot files (PublishedData and four simple actions, ~36 lines) and 31% task files
    (four composite tasks, ~38 lines), 37k lines for 1000 files. Valid like `make_workspace` (no
    errors or warnings; TDL301 hints at most). Returns the paths written, robot files first."""
    rng = random.Random(seed)
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    catalogue = _catalogue(120, rng)
    n_tasks = max(1, round(files * 0.31))
    n_robots = max(2, files - n_tasks)
    robot_actions, paths = [], []
    for i in range(n_robots):
        name = f"bot_{i:04d}"
        tab = "\t" if i % 2 == 0 else "    "
        mine = rng.sample(catalogue, 4)
        robot_actions.append(mine)
        out = [f"robot {name}:", f"{tab}PublishedData:"]
        for topic in rng.sample(TOPICS, 2):
            out.append(f"{tab}{tab}{topic}: \"{name}/{topic}\"")
        out.append("")
        for action, params in mine:
            out.append(f"{tab}simpleAction {action}({', '.join(params)}):")
            for line in _body(action, params, rng):
                depth = (len(line) - len(line.lstrip(" "))) // 4
                out.append(tab * (2 + depth) + line.lstrip(" "))
            out.append("")
        path = dest / f"{name}.tdl"
        path.write_text("\n".join(out), encoding="utf-8")
        paths.append(path)
    values = ["\"A\"", "\"B\"", "\"shelf_3\"", "\"90\"", "\"1.5\"", "\"north\""]
    for m in range(n_tasks):
        out = [f"# missions {m}", ""]
        for c in range(4):
            out.append(f"compositeTask m{m:04d}_{c}(lat, lng):")
            team = rng.sample(range(len(robot_actions)), rng.choice([1, 2, 2, 3]))
            ids: list[str] = []
            for t, robot in enumerate(team):
                out.append(f"    task step_{t}():")
                for k, (action, params) in enumerate(rng.sample(robot_actions[robot], rng.randint(2, 3))):
                    opts = []
                    if params == ("lat", "lng"):
                        opts.append("lat, lng")
                    elif params:
                        opts.append("args=(" + ", ".join(rng.choice(values) for _ in params) + ")")
                    if k > 0 and ids and rng.random() < 0.3:
                        opts.append(f"after(\"{rng.choice(ids)}\")")
                    if rng.random() < 0.3:
                        ident = f"m{m}_{c}_{t}_{k}"
                        opts.append(f"id=\"{ident}\"")
                        ids.append(ident)
                    out.append(f"        {action}({', '.join(opts)}):")
            out.append("")
        path = dest / f"missions_{m:04d}.tdl"
        path.write_text("\n".join(out), encoding="utf-8")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="write a synthetic TDL workspace")
    ap.add_argument("dest")
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--actions", type=int, default=40)
    ap.add_argument("--composites", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    paths = make_workspace(args.dest, args.robots, args.actions, args.composites, args.seed)
    lines = sum(p.read_text(encoding="utf-8").count("\n") for p in paths)
    print(f"wrote {len(paths)} files, {lines} lines, to {args.dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
