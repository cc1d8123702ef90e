"""A helper process of the ROS tests (run as a script, never imported by pytest):

    ros_probe.py listen ROBOT TIMEOUT -- CMD...   start CMD, print the first /tdl/robots status of ROBOT
                                                  whose state is not "starting", as JSON, then SIGINT
                                                  CMD and print its exit code and output
    ros_probe.py sim ROBOT TIMEOUT -- CMD...      a kinematic robot on /ROBOT/cmd_vel -> /ROBOT/odom
                                                  while CMD runs; print CMD's exit code and the pose

Output: one JSON object on the last line of stdout.
"""

import json
import math
import signal
import subprocess
import sys
import time


def main() -> int:
    mode, robot, timeout = sys.argv[1], sys.argv[2], float(sys.argv[3])
    cmd = sys.argv[sys.argv.index("--") + 1:]
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node("ros_probe")
    result = {"mode": mode}
    statuses = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, "/tdl/robots", lambda m: statuses.append(json.loads(m.data)), qos)
    state = {"x": 0.0, "y": 0.0, "yaw": 0.0, "v": (0.0, 0.0, 0.0)}
    if mode == "sim":
        def on_cmd(m):
            state["v"] = (m.linear.x, m.linear.y, m.angular.z)

        node.create_subscription(Twist, f"/{robot}/cmd_vel", on_cmd, 10)
        odom = node.create_publisher(Odometry, f"/{robot}/odom", 10)
        dt = 0.02

        def step():
            vx, vy, w = state["v"]
            c, s = math.cos(state["yaw"]), math.sin(state["yaw"])
            state["x"] += (c * vx - s * vy) * dt
            state["y"] += (s * vx + c * vy) * dt
            state["yaw"] += w * dt
            o = Odometry()
            o.header.frame_id = "odom"
            o.child_frame_id = "base_link"
            o.pose.pose.position.x = state["x"]
            o.pose.pose.position.y = state["y"]
            o.pose.pose.orientation.z = math.sin(state["yaw"] / 2)
            o.pose.pose.orientation.w = math.cos(state["yaw"] / 2)
            odom.publish(o)

        node.create_timer(dt, step)
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = t0 + timeout
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if mode == "listen":
                mine = [s for s in statuses if s.get("robot") == robot and s.get("state") != "starting"]
                if mine:
                    result["status"] = mine[0]
                    result["seconds_to_status"] = round(time.monotonic() - t0, 2)
                    break
                if proc.poll() is not None:
                    break
            elif proc.poll() is not None:
                break
        if proc.poll() is None and mode == "listen":
            proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            result["killed"] = True
        result["returncode"] = proc.returncode
        result["output"] = out
        result["pose"] = {k: state[k] for k in ("x", "y", "yaw")}
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
