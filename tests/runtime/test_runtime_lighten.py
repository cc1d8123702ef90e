"""runtime.support.lighten: rclpy's own entities lose their QoS-event handlers (each one more entity
of every executor wait), the robot's own publishers keep theirs, and the node still tears down.
Run in a subprocess (the test process never imports rclpy)."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
from ros_team import rclpy_problem

pytestmark = [pytest.mark.ros]
REPO = Path(__file__).resolve().parents[2]

def run_probe(script: str, timeout: float) -> dict:
    """Run `script` in a fresh interpreter on its own ROS domain; its last line of output, as JSON."""
    problem = rclpy_problem()
    if problem:
        pytest.skip(f"ROS 2 test skipped: {problem}")
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(1, 101)))
    r = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


SCRIPT = r"""
import json
import rclpy
from rclpy.parameter import Parameter
from geometry_msgs.msg import Twist
from runtime.support import lighten

rclpy.init()
node = rclpy.create_node("lighten_probe", parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
mine = node.create_publisher(Twist, "cmd_vel", 10)  # the robot's own: default QoS-event handlers
before = len(list(node.waitables))
dropped = lighten(node)
after = len(list(node.waitables))
kept = {p.topic_name: len(p.event_handlers) for p in node.publishers}
kept.update({s.topic_name: len(s.event_handlers) for s in node.subscriptions})
node.destroy_publisher(mine)
node.destroy_node()
rclpy.shutdown()
print(json.dumps({"before": before, "dropped": dropped, "after": after, "kept": kept}))
"""


def test_rclpys_own_entities_lose_their_event_handlers_and_the_robots_keep_theirs():
    out = run_probe(SCRIPT, timeout=60)
    assert out["dropped"] >= 2 and out["after"] == out["before"] - out["dropped"]
    assert out["kept"]["/parameter_events"] == 0 and out["kept"]["/clock"] == 0
    assert out["kept"]["/cmd_vel"] >= 1  # a robot's own publisher keeps its incompatible-QoS warnings


CLOCK_SCRIPT = r"""
import json, time
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from runtime.support import _stop_clock_threads, clock_off_executor, lighten, make_executor, newest, on_demand_group
from nav_msgs.msg import Odometry

rclpy.init()
node = rclpy.create_node("clock_probe", parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
lighten(node)
moved = clock_off_executor(node)
source = rclpy.create_node("clock_source")
clock = source.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
odom = source.create_publisher(Odometry, "/probe/odom", 10)
seen = node.create_subscription(Odometry, "/probe/odom", lambda m: delivered.append(m), 1,
                                callback_group=on_demand_group())
delivered, fired, spins = [], [], 0
node.create_timer(0.1, lambda: fired.append(node.get_clock().now().nanoseconds))  # 10 Hz of sim time
executor = make_executor()
executor.add_node(node)
time.sleep(1.0)  # discovery
for i in range(1, 101):  # 2 s of sim time in steps of 20 ms
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(i * 20_000_000, 1_000_000_000)
    clock.publish(msg)
    o = Odometry(); o.pose.pose.position.x = float(i); odom.publish(o)
    end = time.monotonic() + 0.01
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.002)
        spins += 1
for _ in range(50):
    executor.spin_once(timeout_sec=0.01)
last = newest(seen)
now = node.get_clock().now().nanoseconds
_stop_clock_threads()
executor.shutdown()
node.destroy_node(); source.destroy_node(); rclpy.shutdown()
print(json.dumps({"moved": moved, "now": now, "fired": len(fired), "delivered": len(delivered),
                  "newest_x": last.pose.pose.position.x if last is not None else None}))
"""


def test_the_clock_is_delivered_off_the_executor_and_on_demand_subscriptions_are_taken_when_read():
    """clock_off_executor: sim time still follows /clock and timers on it still fire, but the
    executor never runs the /clock subscription; a subscription of on_demand_group() is never
    delivered by the executor and `newest` takes its latest message."""
    out = run_probe(CLOCK_SCRIPT, timeout=90)
    assert out["moved"] == 1
    assert out["now"] == 2_000_000_000  # the last /clock message: 2 s of sim time
    assert 15 <= out["fired"] <= 20  # a 10 Hz timer on sim time over 2 s (the first ticks may precede discovery)
    assert out["delivered"] == 0 and out["newest_x"] == 100.0


FRESH_SCRIPT = r"""
import json, threading, time
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from runtime.support import Context, _stop_clock_threads, clock_off_executor, make_executor

rclpy.init()
node = rclpy.create_node("fresh_probe", parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
clock_off_executor(node)
source = rclpy.create_node("clock_source")
pub = source.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
ctx = Context("probe")
ctx.attach(node)
executor = make_executor()
executor.add_node(node)
spinning = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.01) for _ in range(400)], daemon=True)
spinning.start()

def tick(seconds):
    m = Clock()
    m.clock.sec = seconds
    pub.publish(m)

for _ in range(100):  # discovery, then the clock at 1 s
    tick(1)
    time.sleep(0.02)
    if ctx.now() == 1.0:
        break
seen = {}
def late():  # the world moves on to 5 s while the robot's clock still says 1 s
    time.sleep(0.05)
    tick(5)
threading.Thread(target=late, daemon=True).start()
t = time.monotonic()
ctx._fresh_clock(wall_timeout=10.0)
seen["after"] = ctx.now()
seen["waited"] = time.monotonic() - t
t = time.monotonic()
ctx._fresh_clock(wall_timeout=0.1)  # no update comes: gives up after its timeout
seen["gave_up_after"] = time.monotonic() - t
spinning.join()
_stop_clock_threads()
executor.shutdown()
node.destroy_node(); source.destroy_node(); rclpy.shutdown()
print(json.dumps(seen))
"""


def test_an_action_starts_on_the_worlds_time_after_a_fresh_clock_update():
    """Context._fresh_clock (run before every action on sim time) returns after the next /clock
    update, so an action that measures a duration from tdl.now() starts on the world's time, not on
    a clock its process had not updated yet; without an update it gives up after its timeout."""
    out = run_probe(FRESH_SCRIPT, timeout=60)
    assert out["after"] == 5.0 and out["waited"] < 9.0  # woken by the update, not by its timeout
    assert out["gave_up_after"] >= 0.09
