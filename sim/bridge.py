"""The bridge: one rclpy node that owns the world and its clock.

    python -m sim.bridge --world WORLD.json [--speed X] [--seed N] [--gui] [--record DIR]

One single-threaded loop: read the cmd_vel that arrived, step the physics one control period
(1/--clock-hz of sim time), publish every robot's `odom` (nav_msgs/Odometry, field frame) and, less
often, its `fix` (sensor_msgs/NavSatFix) and the ball, then /clock. Physics is never stepped from a
ROS timer: the loop runs as fast as the machine allows, or paced to `--speed` × real time.
Per robot, in its namespace: subscribes `cmd_vel` (geometry_msgs/Twist), publishes `odom`, `fix`.
World-wide: `/clock` (rosgraph_msgs/Clock, reliable, depth 1), `/sim/ball` (nav_msgs/Odometry),
`/sim/goals` (geometry_msgs/PoseArray, latched). SIGINT/SIGTERM end it cleanly; it prints its
real-time factor.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path

from . import packed
from .world import field_to_geo

# Loops per sim second, one /clock each (--clock-hz). Every process on sim time wakes at each /clock
# message (~0.45 ms of CPU here, however little it does), so the rate is the cost of the whole team:
# 20 Hz puts a tick on every 50 ms, the period of the examples' 20 Hz control loops (a timer fires at
# the first tick at or after its time); a team with faster loops sets --clock-hz 40, 100, ...
CLOCK_HZ = 20.0
ODOM_PERIOD = 0.04  # sim seconds between odometries, at most (25 Hz: the examples' loops run at 20 Hz)
FIX_PERIOD = 0.2  # NavSatFix and the ball at 5 Hz
RECORD_PERIOD = 0.2  # trails every 0.2 s


class Rates:
    """The loop's period (a whole number of physics steps) and how many loops apart the slower
    messages go, from the /clock rate."""

    def __init__(self, clock_hz: float = CLOCK_HZ) -> None:
        from .world import PHYSICS_DT

        self.steps = max(1, round(1.0 / (clock_hz * PHYSICS_DT)))
        self.dt = self.steps * PHYSICS_DT
        self.odom_every = max(1, round(ODOM_PERIOD / self.dt))
        self.fix_every = max(1, round(FIX_PERIOD / self.dt))
        self.record_every = max(1, round(RECORD_PERIOD / self.dt))
DEAD_AFTER = 3.0  # wall seconds without a heartbeat: the robot is gone, the world stops waiting for it


@contextmanager
def quiet_fds():
    """PyBullet prints from C on connect: silence the file descriptors, not sys.stdout."""
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def display_available(env=None) -> bool:
    """Whether PyBullet's window can open: an X or Wayland display on Linux (without one, its C
    code ends the process), always elsewhere."""
    env = os.environ if env is None else env
    return not sys.platform.startswith("linux") or bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def make_client(gui: bool):
    import pybullet as pb
    from pybullet_utils.bullet_client import BulletClient

    with quiet_fds():
        return BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)


class Bridge:
    def __init__(self, world, node, rates: Rates | None = None) -> None:
        from geometry_msgs.msg import Pose, PoseArray, Twist
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import NavSatFix

        self.world, self.node = world, node
        self.rates = rates or Rates()
        self._msgs: dict[str, object] = {}
        self.subs = []
        self.Odometry, self.NavSatFix, self.Clock = Odometry, NavSatFix, Clock
        reliable1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.clock = node.create_publisher(Clock, "/clock", reliable1)
        self.ball = node.create_publisher(Odometry, "/sim/ball", 10)
        goals = node.create_publisher(PoseArray, "/sim/goals", latched)
        self.odom, self.fix = {}, {}
        self.odom_raw = {name: packed.odometry(Odometry, "field", f"{name}/base_link") for name in world.bodies}
        self.ball_raw = packed.odometry(Odometry, "field", "ball")
        self.clock_raw = packed.Packed(Clock, packed.CLOCK_FIELDS)
        for name in world.bodies:
            self.odom[name] = node.create_publisher(Odometry, f"/{name}/odom", 10)
            self.fix[name] = node.create_publisher(NavSatFix, f"/{name}/fix", 10)
            self.subs.append(node.create_subscription(Twist, f"/{name}/cmd_vel", lambda m, n=name: self.on_cmd(n, m), 10))
        # how far behind the robots' clocks are: their heartbeats carry the node clock's stamp
        from std_msgs.msg import String

        self.robot_stamps: dict[str, float] = {}
        self._gap_waits: dict[tuple, float] = {}  # (robot, time of its last command) -> wall s waited
        self.subs.append(node.create_subscription(String, "/tdl/robots", self.on_heartbeat, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)))
        arr = PoseArray()
        arr.header.frame_id = "field"
        for g in world.goals:
            pose = Pose()
            pose.position.x, pose.position.y = g["x"], g["y"]
            arr.poses.append(pose)
        goals.publish(arr)

    received = 0

    def on_heartbeat(self, m) -> None:
        self.received += 1
        try:
            hb = json.loads(m.data)
            if hb.get("robot") in self.world.bodies:
                if hb.get("state") == "offline":
                    self.robot_stamps.pop(hb["robot"], None)
                else:
                    self.robot_stamps[hb["robot"]] = (float(hb["stamp"]), time.monotonic())
        except (ValueError, TypeError, KeyError, AttributeError):
            pass

    def drain(self) -> bool:
        """Take what arrived on the bridge's subscriptions, never waiting, straight from each one
        (rclpy's executor rebuilds its wait set for every message it delivers: with 20 robots'
        cmd_vel that cost more than the physics). False when rclpy offers no direct take."""
        for sub in self.subs:
            for _ in range(100):
                try:
                    with sub.handle:
                        info = sub.handle.take_message(sub.msg_type, sub.raw)
                except AttributeError:
                    return False
                except Exception:  # a message rclpy cannot take (a peer died mid-send): next time
                    break
                if info is None:
                    break
                sub.callback(info[0])
        return True

    def wait_for_message(self, timeout: float) -> None:
        """Block until a message arrives on one of the bridge's subscriptions, or `timeout` wall
        seconds pass: a wait set, not a poll (sleeping 0.5 ms between takes cost ~0.1 ms of CPU a
        round, so the world's waits for its robots cost more than the robots' work)."""
        try:
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

            with ExitStack() as held:  # the handles stay valid while the wait uses them
                held.enter_context(self.node.context.handle)
                for sub in self.subs:
                    held.enter_context(sub.handle)
                wait_set = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, self.node.context.handle)
                for sub in self.subs:
                    wait_set.add_subscription(sub.handle)
                wait_set.wait(int(timeout * 1e9))
        except Exception:  # an rclpy without wait sets, or shutting down: a short sleep
            time.sleep(min(timeout, 0.0005))

    def lag(self) -> float:
        """Sim seconds the slowest live robot's clock is behind the world (0 before any heartbeat).
        A robot silent for DEAD_AFTER wall seconds is dead, not slow: the world does not wait for it."""
        wall = time.monotonic()
        stamps = [stamp for stamp, seen in self.robot_stamps.values() if wall - seen < DEAD_AFTER]
        return self.world.time - min(stamps) if stamps else 0.0

    GAP_PATIENCE = 1.0  # wall seconds the world waits, in all, for one gap of one robot's commands

    def controllers_behind(self, gap: float, waited: float = 0.0) -> bool:
        """A robot that is driving (its last cmd_vel moves it, and is recent) has sent no new one for
        more than `gap` sim seconds: its control loop has fallen behind the world's clock. `waited`
        (wall s) is charged to each such robot's current gap; a robot that has been waited for
        GAP_PATIENCE on one gap is stalled or dead, not slow, and is not waited for again until it
        sends a command (its command then times out, as a base controller's would)."""
        from .world import CMD_TIMEOUT

        t = self.world.time
        behind = False
        for name, b in self.world.bodies.items():
            if gap < t - b.command_time <= CMD_TIMEOUT and any(b.command):
                key = (name, b.command_time)
                spent = self._gap_waits.get(key, 0.0) + waited
                self._gap_waits[key] = spent
                behind = behind or spent < self.GAP_PATIENCE
        if len(self._gap_waits) > 4 * len(self.world.bodies):  # forget the gaps that have closed
            current = {(n, b.command_time) for n, b in self.world.bodies.items()}
            self._gap_waits = {k: v for k, v in self._gap_waits.items() if k in current}
        return behind

    def on_cmd(self, name: str, m) -> None:
        self.received += 1
        self.world.command(name, m.linear.x, m.linear.y, m.angular.z)

    def stamp(self, msg) -> None:
        msg.sec, msg.nanosec = self.sec_nanosec()

    def sec_nanosec(self) -> tuple[int, int]:
        t = self.world.time
        return int(t), int(round((t - int(t)) * 1e9)) % 1_000_000_000

    def publish(self, loop: int) -> None:
        """Every robot's odometry, then /clock: a robot woken by the clock reaching t finds the
        poses of t already there. Odometry and /clock go out serialised once and patched
        (sim/packed.py); no NavSatFix goes to nobody."""
        w, rates = self.world, self.rates
        sec, nanosec = self.sec_nanosec()
        for name, body in w.bodies.items():
            if loop % rates.odom_every:
                continue
            x, y, yaw = w.pose(name)
            vx, vy, wz = body.velocity
            self.odom[name].publish(self.odom_raw[name].pack(
                sec, nanosec, x, y, math.sin(yaw / 2), math.cos(yaw / 2), vx, vy, wz))
            if loop % rates.fix_every == 0 and self.fix[name].get_subscription_count() > 0:
                f = self._msg(name + "/fix", self.NavSatFix)
                self.stamp(f.header.stamp)
                f.header.frame_id = f"{name}/base_link"
                f.latitude, f.longitude = field_to_geo(x, y)
                self.fix[name].publish(f)
        if loop % rates.fix_every == 0:
            bx, by, vx, vy = w.ball_state()
            self.ball.publish(self.ball_raw.pack(sec, nanosec, bx, by, 0.0, 1.0, vx, vy, 0.0))
        self.clock.publish(self.clock_raw.pack(sec, nanosec))

    def _msg(self, key: str, kind):
        m = self._msgs.get(key)
        if m is None:
            m = self._msgs[key] = kind()
        return m


def write_record(world, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, b in world.bodies.items():
        with open(folder / f"trajectory_{name}.csv", "w") as f:
            f.write("t,x,y,yaw\n")
            for t, x, y, yaw in b.trail:
                f.write(f"{t:.3f},{x:.4f},{y:.4f},{yaw:.4f}\n")
    with open(folder / "trajectory_ball.csv", "w") as f:
        f.write("t,x,y\n")
        for t, x, y in world.ball_trail:
            f.write(f"{t:.3f},{x:.4f},{y:.4f}\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.bridge", description=__doc__.split("\n")[0])
    ap.add_argument("--world", required=True, help="JSON: {\"robots\": {name: {\"kind\", \"start\": [x, y, yaw]}}}")
    ap.add_argument("--speed", type=float, default=0.0, help="pace to this many times real time (0: as fast as possible)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gui", action="store_true")
    ap.add_argument("--record", type=Path, default=None, help="write trajectories (CSV) here at the end")
    ap.add_argument("--clock-hz", type=float, default=CLOCK_HZ,
                    help=f"/clock messages per sim second: the loop's rate, odometry at most every "
                         f"{ODOM_PERIOD} s (default {CLOCK_HZ:g})")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many sim seconds (0: never)")
    ap.add_argument("--max-lag", type=float, default=3.0,
                    help="wait while a robot's heartbeats are more than this many sim seconds behind (0: never)")
    ap.add_argument("--max-cmd-gap", type=float, default=0.15,
                    help="wait while a driving robot has sent no cmd_vel for this many sim seconds, so its "
                         "control loop keeps its real-time rate; a robot waited for 1 s of wall time on one "
                         "gap is stalled, not slow, and is not waited for (0: never wait)")
    args = ap.parse_args(argv)
    config = json.loads(Path(args.world).read_text())

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from .world import World

    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    if args.gui and not display_available():
        print("[sim] --gui needs a display (DISPLAY is not set)", file=sys.stderr, flush=True)
        return 2
    try:
        client = make_client(args.gui)
    except Exception as e:  # pybullet.error: no display for the window, typically
        print(f"[sim] cannot open PyBullet{' (--gui)' if args.gui else ''}: {e}", file=sys.stderr, flush=True)
        return 2
    world = World(client, config.get("robots", {}), seed=args.seed)
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("tdl_sim")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rates = Rates(args.clock_hz)
    bridge = Bridge(world, node, rates)
    print(f"[sim] world of {len(world.bodies)} robot(s): {', '.join(world.bodies)}; "
          f"speed {'max' if args.speed <= 0 else args.speed}", flush=True)
    start, loop, direct, cmd_wait_wall, lag_wait_wall = time.monotonic(), 0, True, 0.0, 0.0
    try:
        while not stop["now"] and (args.duration <= 0 or world.time < args.duration):
            if not direct or loop % 25 == 0:  # services and the rest through the executor, now and then
                for _ in range(1 if direct else 2 * len(world.bodies) + 2):  # deliver what arrived, never wait
                    before = bridge.received
                    executor.spin_once(timeout_sec=0)
                    if bridge.received == before:
                        break
            direct = direct and bridge.drain()
            if args.max_lag > 0 and bridge.lag() > args.max_lag:  # a robot cannot follow: let it catch up
                waited_from = time.monotonic()
                bridge.wait_for_message(0.01)
                lag_wait_wall += time.monotonic() - waited_from
                continue
            if args.max_cmd_gap > 0 and bridge.controllers_behind(args.max_cmd_gap):
                waited_from = time.monotonic()
                while True:
                    bridge.wait_for_message(0.01)
                    if not (direct and bridge.drain()):
                        executor.spin_once(timeout_sec=0)
                    now = time.monotonic()
                    cmd_wait_wall += now - waited_from
                    if not bridge.controllers_behind(args.max_cmd_gap, now - waited_from):
                        break
                    waited_from = now
            world.step(rates.dt)
            loop += 1
            bridge.publish(loop)
            if args.record is not None and loop % rates.record_every == 0:
                world.record()
            if args.speed > 0:
                ahead = world.time / args.speed - (time.monotonic() - start)
                if ahead > 0:
                    time.sleep(ahead)
    finally:
        wall = time.monotonic() - start
        print(f"[sim] {world.time:.1f} s of sim time in {wall:.1f} s: real-time factor "
              f"{world.time / max(wall, 1e-9):.1f} (waited {lag_wait_wall:.1f} s for robots to catch up, "
              f"{cmd_wait_wall:.1f} s for control loops)", flush=True)
        if args.record is not None:
            write_record(world, args.record)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
