"""The server's rclpy node: the runtime's /tdl/robots and /tdl/mission_state in, /tdl/missions out.

It spins in its own thread (rclpy's executor must not run on the event loop) and hands every
received text to a callback with its receive time; the server's callback moves it onto the event
loop. Messages are decoded and validated by runtime.protocol there: a malformed one is dropped and
logged once per (sender, reason).
"""

from __future__ import annotations

import json
import os
import threading
import uuid


class RosBridge:
    def __init__(self, on_message, on_ball=None) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from runtime import protocol as P
        from runtime.node import TOPICS, _qos

        self.rclpy, self.String = rclpy, String
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"tdl_serve_{os.getpid()}_{uuid.uuid4().hex[:4]}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        latched, depth, _ = TOPICS[P.MISSIONS]
        self.pub = self.node.create_publisher(String, P.MISSIONS, _qos(latched, depth))
        for topic in (P.STATE, P.ROBOTS):
            latched, _, sub_depth = TOPICS[topic]
            self.node.create_subscription(String, topic, lambda m, t=topic: on_message(t, m.data),
                                          _qos(latched, sub_depth))
        if on_ball is not None:  # the simulated ball (tdl sim), in the field frame
            from nav_msgs.msg import Odometry

            self.node.create_subscription(Odometry, "/sim/ball", lambda m: on_ball(m.pose.pose.position.x,
                                                                                   m.pose.pose.position.y), 10)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._spin, name="tdl-serve-ros", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stopping.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception:  # shutdown racing a take; the loop ends on the next check
                if self.stopping.is_set():
                    return

    def publish(self, msg: dict) -> None:
        self.pub.publish(self.String(data=json.dumps(msg)))

    def close(self) -> None:
        self.stopping.set()
        self.thread.join(2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown(context=self.context)
