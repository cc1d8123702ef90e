"""Benchmark of the robot runtime over real ROS 2 (rclpy from the ros-jazzy wheels).

    .venv/bin/python bench/bench_runtime.py [--robots 4 20] [--rounds 3]

For each team size it builds a project of desk robots (tests/runtime/desk.py: actions that only
write a log line), starts every robot with `tdl launch` (one process per robot), and measures from
this process, which joins the graph as a mission client:

- submit -> assigned: a mission with one sub-task per robot, from the submit message to the first
  ledger in which every sub-task is awarded;
- submit -> completed: the same mission of no-op actions, to the ledger saying completed;
- messages per mission: every /tdl/* message seen from the submit to the completion, split into
  heartbeats and the rest;
- robot death -> re-assignment: SIGKILL of the robot running a long action, to the ledger that
  gives its sub-task to another robot;
- auctioneer death -> new auctioneer: SIGKILL of the leader, to the first heartbeat of another
  robot leading a higher term.

Targets (issue 8): <= 0.3 s submit->assigned with 4 robots, <= 0.5 s with 20; <= 3 s from a
robot's death to its re-assignment. Prints a table; medians over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests" / "runtime")]

from desk import robot_text  # noqa: E402

from runtime import protocol as P  # noqa: E402

TDL = [sys.executable, "-m", "tdl_cli.main"]


def write_project(folder: Path, n: int) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    names = [f"r{i:02d}" for i in range(n)]
    for i, name in enumerate(names):
        (folder / f"{name}.tdl").write_text(robot_text(name, 60.0 + 0.0005 * i, 5.0, ["mark", "work"]))
    tasks = ["compositeTask Team(lat, lng):"]
    for i in range(n):
        tasks += [f"    task t{i}():", f'        mark(args=("t{i}")):']
    tasks += ["", "compositeTask Long(lat, lng):", "    task job():", '        work(args=("60")):', ""]
    (folder / "tasks.tdl").write_text("\n".join(tasks) + "\n")
    return names


class Observer:
    def __init__(self) -> None:
        import rclpy
        from std_msgs.msg import String

        from runtime.node import TOPICS, _qos

        self.rclpy = rclpy
        from runtime.dds import use_tdl_discovery

        use_tdl_discovery()  # as every tdl process does
        rclpy.init()
        self.node = rclpy.create_node(f"bench_{random.randrange(1 << 30)}")
        self.String = String
        self.ledger = None
        self.ledger_at = 0.0
        self.heartbeats: dict[str, dict] = {}
        self.counts = {"heartbeats": 0, "other": 0}
        self.leader_change: tuple[float, str, int] | None = None
        latched, depth, _ = TOPICS[P.MISSIONS]
        self.pub = self.node.create_publisher(String, P.MISSIONS, _qos(latched, depth))
        for topic, (latched, _, sub_depth) in TOPICS.items():
            self.node.create_subscription(String, topic, lambda m, t=topic: self.on(t, m.data), _qos(latched, sub_depth))

    def on(self, topic: str, text: str) -> None:
        now = time.time()
        try:
            msg = P.decode(text, topic)
        except P.ProtocolError:
            return
        self.counts["heartbeats" if topic == P.ROBOTS else "other"] += 1
        if topic == P.STATE:
            if self.ledger is None or (msg["term"], msg["seq"]) > (self.ledger["term"], self.ledger["seq"]):
                self.ledger, self.ledger_at = msg, now
        elif topic == P.ROBOTS:
            self.heartbeats[msg["robot"]] = msg
            if msg.get("role") == "leader" and self.leader_change is None and self.watch_term is not None \
                    and (msg.get("term") or 0) > self.watch_term:
                self.leader_change = (now, msg["robot"], msg["term"])

    watch_term: int | None = None

    def spin_until(self, cond, timeout: float) -> float | None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)
            got = cond()
            if got:
                return got
        return None

    def tasks(self, mid: str) -> list[dict]:
        m = None if self.ledger is None else self.ledger["missions"].get(mid)
        return [] if m is None else [t for c in m["composites"] for t in c["tasks"]]

    def submit(self, mid: str, name: str, tasks_json: dict, lat: float = 60.0) -> float:
        from tdl_cli.mission import make_submit

        msg = make_submit({"composite_tasks": [{"id": "c", "name": name, "lat": lat, "lng": 5.0}]},
                          tasks_json, "bench", mid)
        t = time.time()
        self.pub.publish(self.String(data=json.dumps(msg)))
        return t


def run_team(n: int, rounds: int, workdir: Path) -> dict:
    from tdl_cli.mission import load_tasks

    project, build = workdir / f"p{n}", workdir / f"b{n}"
    names = write_project(project, n)
    env = dict(os.environ, PYTHONPATH=str(REPO), TDL_DESK_LOG=str(workdir / f"desk{n}.log"))
    t0 = time.monotonic()
    for cmd in (["build", str(project), "-o", str(build)], ["launch", str(build), "--dry-run"]):
        r = subprocess.run([*TDL, *cmd], env=env, capture_output=True, text=True, timeout=1800)
        if r.returncode != 0:
            raise SystemExit(r.stdout + r.stderr)
    print(f"[{n} robots] built and colcon-installed in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    tasks_json = load_tasks(build)
    out = open(workdir / f"launch{n}.log", "w")
    launcher = subprocess.Popen([*TDL, "launch", str(build), "--no-build"], env=env, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
    obs = Observer()
    res = {"assigned": [], "completed": [], "heartbeats": [], "other": [], "reassign": [], "failover": []}
    try:
        ready = obs.spin_until(lambda: len([h for h in obs.heartbeats.values() if h["state"] == "idle"]) == n
                               and any(h.get("role") == "leader" for h in obs.heartbeats.values()), 120)
        if not ready:
            raise SystemExit(f"the {n} robots did not come up:\n{(workdir / f'launch{n}.log').read_text()[-3000:]}")
        obs.spin_until(lambda: False, 1.0)
        for k in range(-1, rounds):  # round -1 warms up (this client's own discovery), not counted
            mid = f"team-{k}"
            obs.counts = {"heartbeats": 0, "other": 0}
            t = obs.submit(mid, "Team", tasks_json)
            got = obs.spin_until(lambda: obs.tasks(mid) and all(x["status"] != "pending" for x in obs.tasks(mid))
                                 and obs.ledger_at, 30)
            done = obs.spin_until(lambda: obs.ledger["missions"][mid]["status"] == "completed" and obs.ledger_at, 60)
            if k >= 0:
                res["assigned"].append(got - t if got else float("nan"))
                res["completed"].append(done - t if done else float("nan"))
                res["heartbeats"].append(obs.counts["heartbeats"])
                res["other"].append(obs.counts["other"])
            obs.spin_until(lambda: False, 0.5)
        pids = {}
        for line in (workdir / f"launch{n}.log").read_text().splitlines():
            if line.startswith("[tdl launch] started ") and "/task_allocation (pid " in line:
                robot = line.split()[3].split("/")[0]
                pids[robot] = int(line.rsplit("pid ", 1)[1].rstrip(")"))
        alive = set(names)
        for k in range(rounds):
            # robot death -> re-assignment
            mid = f"long-{k}"
            obs.submit(mid, "Long", tasks_json, lat=60.0 + 0.0005 * (n - 1))
            got = obs.spin_until(lambda: obs.tasks(mid) and obs.tasks(mid)[0]["status"] == "running" and
                                 obs.tasks(mid)[0]["robot"], 30)
            victim = got
            leader_now = obs.ledger["leader"]
            if victim == leader_now or victim is None or len(alive) < 3:
                break
            os.kill(pids[victim], signal.SIGKILL)
            t_kill = time.time()
            alive.discard(victim)
            got = obs.spin_until(lambda: obs.tasks(mid)[0]["robot"] not in (None, victim) and
                                 obs.tasks(mid)[0]["status"] in ("awarded", "running") and obs.ledger_at, 30)
            res["reassign"].append(got - t_kill if got else float("nan"))
            # auctioneer death -> new auctioneer
            obs.watch_term, obs.leader_change = obs.ledger["term"], None
            os.kill(pids[leader_now], signal.SIGKILL)
            t_kill = time.time()
            alive.discard(leader_now)
            got = obs.spin_until(lambda: obs.leader_change, 30)
            res["failover"].append(got[0] - t_kill if got else float("nan"))
            obs.pub.publish(obs.String(data=json.dumps(P.message("tdl.cancel", mission=mid))))
            obs.spin_until(lambda: False, 1.0)
    finally:
        obs.node.destroy_node()
        obs.rclpy.try_shutdown()
        os.killpg(launcher.pid, signal.SIGTERM)
        try:
            launcher.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(launcher.pid, signal.SIGKILL)
        out.close()
    return res


def med(xs: list[float]) -> float:
    xs = [x for x in xs if x == x]
    return statistics.median(xs) if xs else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 20])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 101)))
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_runtime_") as tmp:
        for n in args.robots:
            r = run_team(n, args.rounds, Path(tmp))
            target = 0.3 if n <= 4 else 0.5
            rows += [
                (n, "submit -> every robot assigned (s)", med(r["assigned"]), f"<= {target}", r["assigned"]),
                (n, "submit -> completed, no-op actions (s)", med(r["completed"]), "", r["completed"]),
                (n, "messages per mission: heartbeats", med(r["heartbeats"]), "", r["heartbeats"]),
                (n, "messages per mission: protocol", med(r["other"]), "", r["other"]),
                (n, "robot death -> re-assignment (s)", med(r["reassign"]), "<= 3.0", r["reassign"]),
                (n, "auctioneer death -> new auctioneer (s)", med(r["failover"]), "<= 3.0", r["failover"]),
            ]
    print(f"\n{'robots':>6}  {'measure':<42} {'median':>8}  {'target':<7} rounds")
    for n, what, value, target, xs in rows:
        shown = ", ".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in xs)
        print(f"{n:>6}  {what:<42} {value:>8.3f}  {target:<7} {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
