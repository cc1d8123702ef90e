"""The task allocation module on ROS 2: a thin rclpy layer around `agent.Agent`.

It owns what the pure agent must not: topics and QoS, the node clock's timers, decoding (a
malformed or unknown message is logged once per sender and reason, then dropped), the action
runner's worker threads and their timeouts. Every time it hands the agent comes from the node's
clock, so the module runs unchanged on simulated time (`use_sim_time:=true`).
"""

from __future__ import annotations

import math
import threading
import uuid

from . import protocol as P
from .agent import Agent, CancelAction, Log, Publish, StartAction, Timings
from .support import (ActionRunner, Context, Loaded, _shutdown, _spin, clock_off_executor, init_ros, lighten,
                      make_executor, quiet,
                      report)


TAKE_AT_ONCE = 50  # messages taken from one subscription per delivery, at most


def _qos(latched: bool, depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


# (topic, latched, publisher depth, subscription depth)
TOPICS = {
    P.ROBOTS: (True, 1, 500),
    P.STATE: (True, 1, 10),
    P.AUCTION: (False, 200, 200),
    P.REPORTS: (False, 500, 500),
    P.MISSIONS: (True, 100, 100),
}


class Dropper:
    """Logs a rejected message once per (sender, reason) and counts the rest."""

    def __init__(self, logger) -> None:
        self.logger = logger
        self.seen: dict[tuple[str, str], int] = {}

    def __call__(self, topic: str, text: str, error: Exception) -> None:
        key = (P.sender_of(text) if isinstance(text, str) else "?", str(error)[:200])
        n = self.seen.get(key, 0)
        self.seen[key] = n + 1
        if n == 0:
            self.logger.warning(f"dropped a message on {topic} from {key[0]}: {key[1]}")


def odometry_to_geo(x: float, y: float, lat0: float, lng0: float) -> tuple[float, float]:
    """An odometry position (metres east x, north y of `geo_origin`) as (lat, lng), on a sphere
    (111 320 m per degree of latitude), as the examples' gps nodes compute it."""
    import math

    m_per_deg = 111_320.0
    return lat0 + y / m_per_deg, lng0 + x / (m_per_deg * math.cos(math.radians(lat0)))


def _preload_allocation(done: threading.Event) -> None:
    try:
        from . import allocation  # noqa: F401
    except Exception:  # reported when an auction needs it
        pass
    finally:
        done.set()


class TaskAllocationNode:
    def __init__(self, module, node) -> None:
        from std_msgs.msg import String

        self.String = String
        self.module = module
        self.node = node
        self.lock = threading.RLock()
        self.context: Context = module.tdl
        self.runner = ActionRunner(module)
        from rcl_interfaces.msg import ParameterDescriptor

        def p(name: str, default):
            # dynamic typing: `lost_timeout: 2` (an integer) is as good as 2.0
            return node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))

        d = Timings()  # the defaults
        t = Timings(
            heartbeat=float(p("heartbeat_period", d.heartbeat).value),
            lost=float(p("lost_timeout", d.lost).value),
            election=float(p("election_delay", d.election).value),
            bid_window=float(p("bid_window", d.bid_window).value),
            ack=float(p("ack_timeout", d.ack).value),
            action=float(p("action_timeout", d.action).value),
            max_attempts=int(p("max_attempts", d.max_attempts).value),
        )
        method = str(p("allocation_method", "default").value)
        self.static_position = list(p("position", [0.0, 0.0]).value)[:2]  # [lat, lng]; 0, 0 = unset
        self.geo_origin = list(p("geo_origin", [0.0, 0.0]).value)[:2]  # odometry (0, 0) is here
        self._library = threading.Event()  # the allocation library loaded (see _tick)
        self.agent = Agent(module.ROBOT_NAME, {n: tuple(ps) for n, (_, ps) in module.ACTIONS.items()},
                           timings=t, method=method, package=module.PACKAGE,
                           node_name=node.get_fully_qualified_name(), incarnation=uuid.uuid4().hex[:12],
                           library_ready=self._library.is_set, library_preload=self._preload_state)
        self.drop = Dropper(node.get_logger())
        self.pubs = {}
        for topic, (latched, depth, sub_depth) in TOPICS.items():
            self.pubs[topic] = node.create_publisher(String, topic, _qos(latched, depth), event_callbacks=quiet("pub"))
            subs: list = []
            subs.append(node.create_subscription(
                String, topic, lambda m, topic=topic, subs=subs: self.on_messages(topic, m.data, subs[0]),
                _qos(latched, sub_depth), event_callbacks=quiet("sub")))
        self.action_token = 0
        self.action_deadline = None
        self._timed_out_token = None
        # the agent's clock tick (timeouts, heartbeats, bid windows); messages are handled on arrival
        tick = float(p("tick_period", 0.05).value)
        self.timer = node.create_timer(tick if tick > 0 else 0.05, self.on_tick)
        # the auctioneer's allocation (numpy, scipy: ~0.9 s of CPU to import) is loaded off the
        # executor by the leader and the robot that would lead next, so that neither the first
        # auction nor a failover waits for it; the other robots never import it
        self._preload_check = -math.inf

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _preload_state(self) -> str | None:
        if self._preload_check is not None:  # not started (see _tick)
            return None
        return "ready" if self._library.is_set() else "loading"

    # ---------------------------------------------------------------- inputs
    def on_messages(self, topic: str, text: str, sub) -> None:
        """One message the executor delivered, then whatever else is waiting on its subscription,
        taken directly (rclpy's executor rebuilds its wait set for each message it delivers: with a
        team's heartbeats in one process, the queue grew faster than it was served)."""
        self.on_message(topic, text)
        for _ in range(TAKE_AT_ONCE):
            try:
                with sub.handle:
                    info = sub.handle.take_message(sub.msg_type, sub.raw)
            except Exception:  # no direct take in this rclpy, or a message it cannot take: next time
                return
            if info is None:
                return
            self.on_message(topic, info[0].data)

    def on_message(self, topic: str, text: str) -> None:
        try:
            msg = P.decode(text, topic)
        except P.ProtocolError as e:
            self.agent.stats["dropped"] += 1
            self.drop(topic, text, e)
            return
        with self.lock:
            try:
                self.apply(self.agent.handle(topic, msg, self.now()))
            except Exception as e:  # a bug must not take the robot down: say so, keep going
                self._bug(e, f"handling {msg['schema']}")

    def _bug(self, e: Exception, what: str) -> None:
        import traceback

        self._log("error", f"internal error {what}: {type(e).__name__}: {e}\n{traceback.format_exc()}")

    def on_tick(self) -> None:
        try:
            self._tick()
        except Exception as e:
            self._bug(e, "in the timer")

    def _tick(self) -> None:
        with self.lock:
            now = self.now()
            self._sense()
            if self.action_deadline is not None and now > self.action_deadline:
                self.action_deadline = None
                self.context.cancel()
                self.apply(self.agent.action_done(now, None, None, timed_out=True))
                self.agent.action_running = True  # until the worker thread really returns
                self._timed_out_token = self.action_token
            self.apply(self.agent.tick(now))
            if self._preload_check is not None and now - self._preload_check >= 0.5:
                self._preload_check = now
                if self.agent.may_lead(now):
                    self._preload_check = None  # started once
                    threading.Thread(target=_preload_allocation, args=(self._library,), name="tdl-preload",
                                     daemon=True).start()

    def _sense(self) -> None:
        """The robot's position for bidding: PublishedData lat/lng, else a `position` parameter."""
        ctx = self.context
        lat, lng = ctx.data("lat"), ctx.data("lng")
        pos = None
        try:
            if lat is not None and lng is not None:
                pos = (float(lat), float(lng))
        except ValueError:
            pos = None
        pose = ctx.pose()
        if pos is None and pose is not None and len(self.geo_origin) == 2 and any(self.geo_origin):
            pos = odometry_to_geo(pose.x, pose.y, float(self.geo_origin[0]), float(self.geo_origin[1]))
        if pos is None and len(self.static_position) == 2 and any(self.static_position):
            pos = (float(self.static_position[0]), float(self.static_position[1]))
        if pos is not None and not (-90 <= pos[0] <= 90 and -180 <= pos[1] <= 180):
            pos = None
        self.agent.position = pos
        self.agent.pose = None if pose is None else {"x": pose.x, "y": pose.y, "yaw": pose.yaw}
        self.agent.published = {name: {"topic": ctx.resolved(topic), "value": ctx.data(name)}
                                for name, topic in ctx.published_data.items()}

    # ---------------------------------------------------------------- effects
    def apply(self, effects: list) -> None:
        for e in effects:
            if isinstance(e, Publish):
                self.pubs[e.topic].publish(self.String(data=e.text))
            elif isinstance(e, StartAction):
                self._start(e)
            elif isinstance(e, CancelAction):
                self.context.cancel()
            elif isinstance(e, Log):
                self._log(e.level, e.text)

    def _log(self, level: str, text: str) -> None:
        log = self.node.get_logger()  # rclpy: one severity per call site, so one call per level
        if level == "error":
            log.error(text)
        elif level == "warn":
            log.warning(text)
        else:
            log.info(text)

    def _start(self, e: StartAction) -> None:
        self.action_token += 1
        token = self.action_token
        self.action_deadline = None if e.timeout is None or e.timeout <= 0 else self.now() + e.timeout
        self.node.get_logger().info(f"action {e.name}{tuple(e.args)!r} started")

        def done(result, error) -> None:
            with self.lock:
                if token == self._timed_out_token:
                    self.agent.action_running = False  # the timed-out action finally returned
                    return
                if token != self.action_token:
                    return
                self.action_deadline = None
                text = None if error is None else f"{type(error).__name__}: {error}"
                self.node.get_logger().info(
                    f"action {e.name} {'failed: ' + text if text else 'returned ' + repr(result)}")
                self.apply(self.agent.action_done(self.now(), result, text))

        try:
            self.runner.start(e.name, tuple(str(a) if not isinstance(a, str) else a for a in e.args), done=done)
        except Exception as ex:  # cannot even start: report as a failure
            done(None, ex)

    def stop(self) -> None:
        with self.lock:
            self.apply(self.agent.stop(self.now()))


def load_task_allocation(module, node) -> Loaded:
    """The task allocation module of a robot on `node` (created by the host, in the robot's
    namespace, with its parameters and remappings): bind the contract, start membership, bidding
    and execution, and run setup: in a worker thread. `stop()` tells the team (offline)."""
    context: Context = module.tdl
    context.attach(node, module)
    tan = TaskAllocationNode(module, node)
    context._ensure_odometry()
    context._subscribe_data()

    def setup() -> None:
        try:
            module.setup()
        except BaseException as e:
            with tan.lock:
                tan.agent.ready(False, f"setup: {type(e).__name__}: {e}")
            report(context, e, f"setup of robot {module.ROBOT_NAME}")
        else:
            with tan.lock:
                tan.agent.ready(True)
            node.get_logger().info(f"robot {module.ROBOT_NAME}: {len(module.ACTIONS)} simple action(s) "
                                   f"ready: " + ", ".join(module.ACTIONS))

    threading.Thread(target=setup, name=f"tdl-setup-{module.ROBOT_NAME}", daemon=True).start()
    loaded = Loaded(node, context, stop=tan.stop)
    loaded.allocation = tan
    return loaded


def run_task_allocation(module, args=None) -> int:
    """The task allocation module of a robot in its own process: setup:, then membership, bidding,
    execution and, when elected, the auctioneer. Exits 0 on SIGINT/SIGTERM, after telling the others."""
    import signal

    import rclpy

    init_ros(rclpy, args)
    node = rclpy.create_node("task_allocation", namespace=module.ROBOT_NAME)
    lighten(node)
    clock_off_executor(node)
    executor = make_executor()
    executor.add_node(node)
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    loaded = None
    try:
        loaded = load_task_allocation(module, node)
        try:
            _spin(executor, rclpy, stopping)
        except KeyboardInterrupt:
            pass
    finally:
        if loaded is not None and rclpy.ok():
            try:
                loaded.allocation.stop()
                executor.spin_once(timeout_sec=0.05)
            except Exception:
                pass
        module.tdl.stop()
        _shutdown(executor, node, rclpy)
    return 0
