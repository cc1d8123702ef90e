"""A hostile participant for test_runtime_ros.py (run as a script): it sends garbage, unknown
schemas, forged progress, a stale-term award and a wrong-topic message to the runtime's topics."""

import json
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from runtime import protocol as P

rclpy.init()
node = rclpy.create_node("forger")
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
pubs = {t: node.create_publisher(String, t, qos) for t in (P.REPORTS, P.AUCTION, P.ROBOTS)}
end = time.monotonic() + 2.0
while time.monotonic() < end and min(p.get_subscription_count() for p in pubs.values()) < 2:
    rclpy.spin_once(node, timeout_sec=0.05)
msgs = [
    (P.REPORTS, "{not json"),
    (P.REPORTS, json.dumps({"schema": "tdl.evil", "version": 1, "robot": "forger"})),
    (P.REPORTS, P.encode("tdl.progress", robot="bravo", key="m1/c/job", epoch=999999999, step=0, event="failed",
                         time=0.0, reason="forged")),
    (P.REPORTS, P.encode("tdl.progress", robot="forger", key="m1/c/job", epoch=1000001, step=0, event="completed",
                         time=0.0)),
    (P.AUCTION, P.encode("tdl.award", term=1, auction=1, robot="alpha", key="m1/c/job", epoch=5, steps=[{"name": "work",
                                                                                            "args": ["9"]}])),
    (P.REPORTS, P.encode("tdl.award", term=99, auction=1, robot="alpha", key="m1/c/job", epoch=5, steps=[])),
    (P.ROBOTS, json.dumps({"schema": "tdl.robot", "version": 2, "robot": "forger", "state": "idle", "seq": "x",
                           "stamp": 0})),
]
time.sleep(0.5)  # both ends of every match discovered
rounds = 0
end = time.monotonic() + 1.5
while time.monotonic() < end:
    for topic, text in msgs:
        pubs[topic].publish(String(data=text))
    rounds += 1
    rclpy.spin_once(node, timeout_sec=0.1)
time.sleep(0.3)
node.destroy_node()
rclpy.shutdown()
print("sent", len(msgs) * rounds)
