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
    problem = rclpy_problem()
    if problem:
        pytest.skip(f"ROS 2 test skipped: {problem}")
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(1, 101)))
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["dropped"] >= 2 and out["after"] == out["before"] - out["dropped"]
    assert out["kept"]["/parameter_events"] == 0 and out["kept"]["/clock"] == 0
    assert out["kept"]["/cmd_vel"] >= 1  # a robot's own publisher keeps its incompatible-QoS warnings
