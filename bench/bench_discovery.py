"""How long a ROS 2 participant that joins waits for its first message from robots already running,
with Fast DDS's default participant announcements (every 3 s) and with TDL's profile
(runtime/fastdds.xml, every second), interleaved in one run.

    .venv/bin/python bench/bench_discovery.py [--talkers 3] [--rounds 10]

For each profile, `--talkers` processes publish on /tdl/robots at the heartbeat rate (QoS of the
runtime); then, `--rounds` times, a fresh process (as `tdl mission status` or the web server is)
subscribes and reports when each talker's first message arrived. Prints p50, p95 and max of the
slowest talker per round, and the ratio default / TDL. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
a random ROS_DOMAIN_ID per profile.
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from runtime.dds import PROFILE, PROFILE_VARS  # noqa: E402

TALKER = """
import json, sys
import rclpy
from std_msgs.msg import String
from runtime.node import TOPICS, _qos
from runtime import protocol as P
rclpy.init()
node = rclpy.create_node("talker_" + sys.argv[1])
latched, depth, _ = TOPICS[P.ROBOTS]
pub = node.create_publisher(String, P.ROBOTS, _qos(latched, depth))
node.create_timer(0.25, lambda: pub.publish(String(data=json.dumps({"robot": sys.argv[1]}))))
try:
    rclpy.spin(node)
except BaseException:
    pass
"""

PROBE = """
import json, sys, time
import rclpy
from std_msgs.msg import String
from runtime.node import TOPICS, _qos
from runtime import protocol as P
want = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node("probe")
t0 = time.monotonic()
first = {}
latched, _, depth = TOPICS[P.ROBOTS]
node.create_subscription(String, P.ROBOTS, lambda m: first.setdefault(json.loads(m.data)["robot"], time.monotonic() - t0),
                         _qos(latched, depth))
while time.monotonic() - t0 < 10 and len(first) < want:
    rclpy.spin_once(node, timeout_sec=0.02)
print(max(first.values()) if len(first) == want else "timeout")
"""


def env_for(profile: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARS}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(random.randint(1, 101)),
               PYTHONPATH=str(REPO))
    if profile:
        for v in PROFILE_VARS:
            env[v] = profile
    return env


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--talkers", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=10)
    args = ap.parse_args()
    configs = {"Fast DDS default (3 s)": None, "TDL profile (1 s)": str(PROFILE)}
    envs = {name: env_for(p) for name, p in configs.items()}
    talkers = []
    try:
        for name, env in envs.items():
            talkers += [subprocess.Popen([sys.executable, "-c", TALKER, f"t{i}"], env=env) for i in range(args.talkers)]
        time.sleep(4.0)  # every talker up and announced
        waits: dict[str, list[float]] = {name: [] for name in configs}
        for _ in range(args.rounds):  # interleaved: the machine's load falls on both alike
            for name, env in envs.items():
                out = subprocess.run([sys.executable, "-c", PROBE, str(args.talkers)], env=env, capture_output=True,
                                     text=True, timeout=60).stdout.strip()
                waits[name].append(float(out) if out and out != "timeout" else float("inf"))
    finally:
        for p in talkers:
            p.terminate()
        for p in talkers:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    print(f"first message from all {args.talkers} running talkers to a joining subscriber, {args.rounds} rounds")
    print(f"{'profile':<24} {'p50 s':>7} {'p95 s':>7} {'max s':>7}")
    p50 = {}
    for name, w in waits.items():
        w = sorted(w)
        p50[name] = statistics.median(w)
        p95 = w[min(len(w) - 1, round(0.95 * (len(w) - 1)))]
        print(f"{name:<24} {p50[name]:7.2f} {p95:7.2f} {w[-1]:7.2f}")
    a, b = p50.values()
    print(f"ratio of medians default / TDL: {a / b:.1f}" if b > 0 else "ratio: TDL median 0")
    return 0


if __name__ == "__main__":
    sys.exit(main())
