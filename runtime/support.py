"""Robot-side support of a TDL robot package: the action contract, the source map, the executables.

This is an ordinary module of the TDL runtime (`runtime/support.py`, tested as Python). `tdl build`
vendors the runtime into every package it writes (`<pkg>/tdl_runtime/`, byte for byte), so a robot
needs ROS 2 (rclpy, std_msgs, nav_msgs) and numpy/scipy (the auctioneer's allocation) and nothing of
the TDL toolchain. rclpy is imported only when an executable starts: the generated modules can be
imported, and their actions called, without ROS.

The action contract (docs/generator.md): the robot's `setup:` code, its simple actions and its
custom `rosNode`s see these module globals:

    tdl         the Context below: tdl.robot_name, tdl.node, tdl.logger, tdl.cancelled(), tdl.ok(),
                tdl.sleep(s), tdl.check(), tdl.pose(), tdl.wait_for_pose(t), tdl.odometry(),
                tdl.publish(name, value), tdl.data(name)
    node        the rclpy node, in the robot's namespace (relative topics such as "cmd_vel" resolve
                to /<robot>/cmd_vel)
    logger      node.get_logger()
    robot_name  the robot's name, as in the .tdl file

Simple actions run one at a time, in a worker thread (never on the executor thread), so they may
block: the executor keeps delivering callbacks (odometry, subscriptions made in setup) meanwhile.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import threading
import time
import traceback
from collections import namedtuple

Pose = namedtuple("Pose", "x y yaw stamp")
"""The latest pose from the robot's `odom` topic: metres and radians in the odometry frame, and the
message's time stamp in seconds."""


class Cancelled(Exception):
    """Raised by `tdl.check()` when the running action has been cancelled."""


def yaw_of(q) -> float:
    """The yaw (rotation about z) of a geometry_msgs/Quaternion, in radians."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quiet(kind: str):
    """Event callbacks for a publisher ("pub") or subscription ("sub") of the runtime's own topics,
    whose QoS it sets itself: none (rclpy's default adds two QoS-event handlers to every publisher
    and subscription, each one more entity that every executor wait rebuilds)."""
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks

    return (PublisherEventCallbacks if kind == "pub" else SubscriptionEventCallbacks)(use_default_callbacks=False)


_ON_DEMAND = None


def on_demand_group():
    """A new callback group that no executor runs: its subscriptions are read by taking from them
    when their data is needed (`Context.pose`), so their messages never wake the executor."""
    global _ON_DEMAND
    if _ON_DEMAND is None:
        from rclpy.callback_groups import CallbackGroup

        class OnDemand(CallbackGroup):
            def can_execute(self, entity) -> bool:
                return False

            def beginning_execution(self, entity) -> bool:
                return False

            def ending_execution(self, entity) -> None:
                pass

        _ON_DEMAND = OnDemand
    return _ON_DEMAND()


def newest(sub):
    """The newest message waiting on a subscription that no executor runs (`on_demand_group`),
    taken without waiting, or None. A subscription rclpy cannot take from gives None."""
    if sub is None:
        return None
    msg = None
    for _ in range(100):  # depth 1: one message at most, but never loop forever
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except Exception:  # the node is gone, or a message rclpy cannot take: next time
            break
        if taken is None:
            break
        msg = taken[0]
    return msg


_CLOCK_THREADS: list = []  # (thread, stop event) of clock_off_executor, joined by _shutdown


def clock_off_executor(node) -> int:
    """Deliver `node`'s /clock (sim time) on a thread of its own instead of the executor.

    rclpy's TimeSource subscribes to /clock and the executor delivers every message: at 50 Hz of
    sim time that is one wake of the executor, with its wait set rebuilt, per message (0.6-1 ms of
    CPU each, measured here), in every process of a simulated robot. This thread waits on the clock
    alone, takes the newest message and hands it to TimeSource's own callback (0.27 ms a message);
    the executor then wakes only when a timer is due or other work arrives (rcl wakes it when the
    new time makes a timer ready). Returns how many subscriptions it moved (0: not on sim time, or
    rclpy lacks what it needs, and the executor delivers /clock as before)."""
    try:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    except ImportError:
        return 0
    subs = [s for s in node.subscriptions if s.topic_name == "/clock"]
    if os.environ.get("TDL_CLOCK_THREAD") == "0":  # as rclpy does it (for comparisons: docs/sim.md)
        return 0
    if not subs or not hasattr(_rclpy, "WaitSet"):
        return 0
    context = node.context
    for sub in subs:
        group = on_demand_group()
        group.add_entity(sub)
        sub.callback_group = group
    stop = threading.Event()

    def run() -> None:
        from contextlib import ExitStack

        while context.ok() and not stop.is_set():
            try:
                with ExitStack() as held:  # the handles stay valid while the wait uses them
                    held.enter_context(context.handle)
                    for sub in subs:
                        held.enter_context(sub.handle)
                    wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
                    while context.ok() and not stop.is_set():
                        wait_set.clear_entities()
                        for sub in subs:
                            wait_set.add_subscription(sub.handle)
                        wait_set.wait(50_000_000)  # ns: now and then, to see a shutdown
                        for sub in subs:
                            msg = newest(sub)
                            if msg is not None:
                                sub.callback(msg)
            except Exception:  # shut down, or the node destroyed, meanwhile: give the clock back
                for sub in subs:
                    sub.callback_group = node.default_callback_group
                if node.executor is not None:
                    node.executor.wake()
                return

    thread = threading.Thread(target=run, name="tdl-clock", daemon=True)
    _CLOCK_THREADS.append((thread, stop))
    thread.start()
    return len(subs)


def _stop_clock_threads() -> None:
    while _CLOCK_THREADS:
        thread, stop = _CLOCK_THREADS.pop()
        stop.set()
        thread.join(0.5)


def lighten(node) -> int:
    """Drop the QoS-event handlers rclpy gives its own entities of `node`, the /parameter_events
    publisher and the /clock subscription of sim time: their QoS is rclpy's, so the only events
    they could report (incompatible QoS) cannot happen, and each handler is one more entity of
    every executor wait (measured here: 24 such handlers made a wait 1.7 times as costly). Those
    of the robot's own publishers and subscriptions are kept. Returns how many were dropped."""
    dropped = 0
    for entity in (*node.publishers, *node.subscriptions):
        if entity.topic_name in ("/parameter_events", "/clock") and entity.event_handlers:
            for handler in entity.event_handlers:
                node.remove_waitable(handler)
                handler.destroy()
                dropped += 1
            entity.event_handlers = []  # destroy_publisher/destroy_subscription must not remove them again
    return dropped


class Context:
    """What setup:, simple actions and custom nodes see as `tdl`."""

    def __init__(self, robot_name: str, published_data: dict | None = None) -> None:
        self.robot_name = robot_name
        self.published_data = dict(published_data or {})  # name -> topic, from PublishedData:
        self.node = None
        self.logger = None
        self._cancel = threading.Event()
        self._stopping = threading.Event()
        self._lock = threading.Lock()
        self._pose = None
        self._odom = None
        self._data: dict[str, str] = {}
        self._publishers: dict[str, object] = {}
        self._odom_sub = None
        self._data_subs: dict[str, object] = {}
        self._clock_changed = threading.Condition()  # sleepers on sim time wait here
        self._deadlines: dict[int, float] = {}  # sleeper -> its end on the node clock
        self._jump = None  # the node clock's jump callback that wakes them

    # ---------------------------------------------------------------- set up by the executables
    def attach(self, node, *modules) -> None:
        """Give the context its node, and bind `node` and `logger` in the generated modules."""
        self.node = node
        self.logger = node.get_logger()
        for m in modules:
            m.tdl = self
            m.node = node
            m.logger = self.logger

    def cancel(self) -> None:
        """Ask the running action to stop: `cancelled()` turns true, `sleep()` returns at once."""
        self._cancel.set()
        self._wake_sleepers()

    def stop(self) -> None:
        self._stopping.set()
        self._cancel.set()
        self._wake_sleepers()

    def _wake_sleepers(self) -> None:
        with self._clock_changed:
            self._clock_changed.notify_all()

    def _begin_action(self) -> None:
        if not self._stopping.is_set():
            self._cancel.clear()

    # ---------------------------------------------------------------- the contract
    def cancelled(self) -> bool:
        """True once the running action is cancelled (or the robot shuts down): stop soon."""
        return self._cancel.is_set()

    def ok(self) -> bool:
        """False once cancelled or shut down: `while tdl.ok(): ...` is the usual action loop."""
        if self._cancel.is_set():
            return False
        if self.node is not None:
            try:
                return self.node.context.ok()
            except Exception:  # the node is gone
                return False
        return True

    def now(self) -> float:
        """Seconds on the node's clock (simulated time under use_sim_time), else the wall clock."""
        if self.node is not None:
            try:
                return self.node.get_clock().now().nanoseconds * 1e-9
            except Exception:  # the node is gone
                pass
        return time.time()

    def _sim_time(self) -> bool:
        if self.node is None:
            return False
        try:
            return bool(self.node.get_parameter("use_sim_time").value)
        except Exception:
            return False

    def sleep(self, seconds: float) -> bool:
        """Sleep `seconds` of the node's clock (simulated time too), returning early (False) if
        cancelled. True if it slept the whole time."""
        seconds = max(0.0, float(seconds))
        if not self._sim_time():
            return not self._cancel.wait(seconds)
        # on sim time: woken by the node clock's jump callback when the clock passes the end (or
        # by cancel()), not by polling; the wall-clock timeout only guards a clock that stopped
        self._watch_clock()
        end = self.now() + seconds
        key = threading.get_ident()
        with self._clock_changed:
            self._deadlines[key] = end
            try:
                while True:
                    if self._cancel.is_set():
                        return False
                    if self.now() >= end:
                        return True
                    self._clock_changed.wait(0.25)
            finally:
                self._deadlines.pop(key, None)

    def _fresh_clock(self, wall_timeout: float = 0.2) -> None:
        """On sim time, wait for the next update of the node clock (at most `wall_timeout` s of wall
        time): a process that was descheduled while the world ran on may hold a clock that is behind,
        and an action measuring a duration from `tdl.now()` (drive for 1 s) would then end as soon as
        the clock caught up, before the world moved. The update is the newest /clock, so the action
        starts on the world's time. A no-op on wall time."""
        if not self._sim_time():
            return
        self._watch_clock()
        before = self.now()
        with self._clock_changed:
            key = threading.get_ident()
            self._deadlines[key] = before  # any update past `before` wakes this waiter
            try:
                end = time.monotonic() + wall_timeout
                while self.now() <= before and not self._cancel.is_set():
                    left = end - time.monotonic()
                    if left <= 0:
                        return
                    self._clock_changed.wait(left)
            finally:
                self._deadlines.pop(key, None)

    def _watch_clock(self) -> None:
        if self._jump is not None or self.node is None:
            return
        from rclpy.clock import JumpThreshold
        from rclpy.duration import Duration

        with self._lock:
            if self._jump is None:  # every update of the clock, forwards or back
                self._jump = self.node.get_clock().create_jump_callback(
                    JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=Duration(nanoseconds=-1),
                                  on_clock_change=True), post_callback=self._on_clock_jump)

    def _on_clock_jump(self, jump) -> None:
        if not self._deadlines:
            return
        with self._clock_changed:
            if self._deadlines and (jump.delta.nanoseconds < 0 or self.now() >= min(self._deadlines.values())):
                self._clock_changed.notify_all()

    def _deadline(self, timeout: float | None):
        return None if timeout is None else self.now() + timeout

    def check(self) -> None:
        """Raise `Cancelled` if the running action has been cancelled."""
        if self._cancel.is_set():
            raise Cancelled(f"action of robot {self.robot_name!r} cancelled")

    def pose(self):
        """The latest `Pose(x, y, yaw, stamp)` from the robot's `odom` topic, or None before the
        first nav_msgs/Odometry message."""
        self._ensure_odometry()
        with self._lock:
            self._take_odometry()
            return self._pose

    def odometry(self):
        """The latest nav_msgs/Odometry message itself (or None)."""
        self._ensure_odometry()
        with self._lock:
            self._take_odometry()
            return self._odom

    def wait_for_pose(self, timeout: float | None = None):
        """Wait until a pose is known (or `timeout` seconds, or cancellation); returns `pose()`."""
        self._ensure_odometry()
        deadline = self._deadline(timeout)
        while self.pose() is None and not self._cancel.is_set():
            left = 0.01 if deadline is None else min(0.01, deadline - self.now())
            if left <= 0:
                break
            self._cancel.wait(left)
        return self.pose()

    def publish(self, name: str, value) -> None:
        """Publish `value` as text (std_msgs/String) on the topic of PublishedData entry `name`."""
        if name not in self.published_data:
            raise KeyError(f"robot {self.robot_name!r} declares no PublishedData entry {name!r} "
                           f"(it has: {', '.join(sorted(self.published_data)) or 'none'})")
        if self.node is None:
            raise RuntimeError("tdl.publish() needs the robot's node: "
                               "call it from setup:, an action or a node")
        from std_msgs.msg import String

        with self._lock:
            pub = self._publishers.get(name)
            if pub is None:
                pub = self.node.create_publisher(String, self.published_data[name], 10, event_callbacks=quiet("pub"))
                self._publishers[name] = pub
        pub.publish(String(data=str(value)))

    def data(self, name: str):
        """The latest text seen on PublishedData entry `name` (the task allocation module
        subscribes to every entry)."""
        with self._lock:
            msg = newest(self._data_subs.get(name))
            if msg is not None:
                self._data[name] = msg.data
            return self._data.get(name)

    # ---------------------------------------------------------------- subscriptions
    def _ensure_odometry(self) -> None:
        """Subscribe to `odom` on first use. The subscription is read when the pose is asked for
        (the newest message taken from it), never by the executor: odometry comes at 25-50 Hz
        and its readers (control loops, bids, gps nodes) need it at 5-20 Hz, while each message
        the executor delivers costs a rebuild of its wait set (0.2-0.5 ms in rclpy)."""
        if self._odom_sub is not None or self.node is None:
            return
        try:
            from nav_msgs.msg import Odometry
            from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        except ImportError:  # no nav_msgs here: no pose, but everything else works
            return
        with self._lock:
            if self._odom_sub is None:
                qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
                self._odom_sub = self.node.create_subscription(Odometry, "odom", self._on_odom, qos,
                                                               callback_group=on_demand_group(),
                                                               event_callbacks=quiet("sub"))

    def _take_odometry(self) -> None:
        """Take the newest odometry that arrived (under self._lock)."""
        msg = newest(self._odom_sub)
        if msg is not None:
            self._set_odometry(msg)

    def _on_odom(self, msg) -> None:
        """The subscription's callback, should an executor ever deliver odometry itself."""
        with self._lock:
            self._set_odometry(msg)

    def _set_odometry(self, msg) -> None:
        p = msg.pose.pose
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self._odom = msg
        self._pose = Pose(p.position.x, p.position.y, yaw_of(p.orientation), stamp)

    def _subscribe_data(self) -> None:
        from std_msgs.msg import String

        for name, topic in self.published_data.items():
            if name not in self._data_subs:
                self._data_subs[name] = self.node.create_subscription(  # read on demand, as odom
                    String, topic, lambda msg, name=name: self._on_data(name, msg), 1,
                    callback_group=on_demand_group(), event_callbacks=quiet("sub"))

    def _on_data(self, name: str, msg) -> None:
        with self._lock:
            self._data[name] = msg.data

    def resolved(self, topic: str) -> str:
        if self.node is not None:
            try:
                return self.node.resolve_topic_name(topic)
            except Exception:
                pass
        return topic if topic.startswith("/") else f"/{self.robot_name}/{topic}"


# -------------------------------------------------------------------- star imports

def import_star(module_name: str, namespace: dict) -> None:
    """`from module_name import *` into `namespace` (a top-level star import of a setup: or node
    block, which the generator wraps in a function, where Python does not allow it)."""
    mod = importlib.import_module(module_name)
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n in vars(mod) if not n.startswith("_")]
    for n in names:
        namespace[n] = getattr(mod, n)


# -------------------------------------------------------------------- the source map

_source_maps: list[tuple[str, str, dict]] = []
"""(package folder, project root, SOURCE_MAP) of every generated package that registered its map."""


def use_source_map(package_dir: str, project_root: str, source_map: dict) -> None:
    """Register a generated package's source map (its `tdl_support.py` does, at import)."""
    entry = (os.path.realpath(package_dir), project_root, source_map)
    if entry[0] not in [e[0] for e in _source_maps]:
        _source_maps.append(entry)


def source_location(filename: str, lineno: int):
    """The `.tdl` (file, line, element) of a line of a generated module of a registered package."""
    if not filename or not lineno:
        return None
    real = os.path.realpath(filename)
    for package_dir, root, files in _source_maps:
        if not real.startswith(package_dir + os.sep):
            continue
        rel = os.path.relpath(real, package_dir).replace(os.sep, "/")
        for first, last, tdl_file, tdl_line, element in files.get(rel, ()):
            if first <= lineno <= last:
                path = os.path.join(root, tdl_file) if root else tdl_file
                return path, tdl_line + (lineno - first), element
    return None


def _translate(te: traceback.TracebackException, seen: set) -> None:
    if id(te) in seen:
        return
    seen.add(id(te))
    frames = []
    for fs in te.stack:
        loc = source_location(fs.filename, fs.lineno)
        if loc is None:
            frames.append(fs)
            continue
        path, line, element = loc
        generated = f"{os.path.basename(fs.filename)}:{fs.lineno}"
        name = f"{fs.name} [{element}, generated {generated}]"
        frames.append(traceback.FrameSummary(path, line, name, lookup_line=False,
                                             line=(fs.line or "").strip()))
    te.stack = traceback.StackSummary.from_list(frames)
    for nxt in (te.__cause__, te.__context__):
        if nxt is not None:
            _translate(nxt, seen)
    for sub in getattr(te, "exceptions", None) or ():
        _translate(sub, seen)


def format_exception(exc: BaseException) -> str:
    """The traceback of `exc`, each frame of generated code shown at its `.tdl` file and line."""
    te = traceback.TracebackException(type(exc), exc, exc.__traceback__)
    _translate(te, set())
    return "".join(te.format())


def _excepthook(exc_type, exc, tb) -> None:
    if exc is None:
        return
    if exc.__traceback__ is None:
        exc = exc.with_traceback(tb)
    sys.stderr.write(format_exception(exc))


def _thread_excepthook(args) -> None:
    if args.exc_type is SystemExit:
        return
    name = args.thread.name if args.thread is not None else "?"
    sys.stderr.write(f"Exception in thread {name}:\n")
    _excepthook(args.exc_type, args.exc_value, args.exc_traceback)


def install_excepthook() -> None:
    """Uncaught exceptions (main thread and other threads) print `.tdl` locations."""
    sys.excepthook = _excepthook
    threading.excepthook = _thread_excepthook


def report(context: Context, exc: BaseException, what: str) -> None:
    text = f"{what} failed:\n{format_exception(exc)}"
    if context.logger is not None:
        context.logger.error(text.rstrip())
    else:
        sys.stderr.write(text)


# -------------------------------------------------------------------- running actions

class ActionRunner:
    """Runs the robot's simple actions one at a time, each in a daemon worker thread."""

    def __init__(self, module) -> None:
        self.module = module
        self.context: Context = module.tdl
        self._lock = threading.Lock()
        self.current: str | None = None
        self.last_error: str | None = None

    def table(self) -> list[dict]:
        return [{"name": name, "parameters": list(params)}
                for name, (_, params) in self.module.ACTIONS.items()]

    def call(self, name: str, args=()):
        """Run action `name` with `args` in the calling thread; return what it returns."""
        if name not in self.module.ACTIONS:
            raise KeyError(f"robot {self.context.robot_name!r} has no simple action {name!r}")
        function, params = self.module.ACTIONS[name]
        if len(args) != len(params):
            raise TypeError(f"{name}({', '.join(params)}) takes {len(params)} argument(s), "
                            f"{len(args)} given")
        with self._lock:
            if self.current is not None:
                raise RuntimeError(f"robot {self.context.robot_name!r} is busy "
                                   f"with {self.current!r}")
            self.current = name
        self.context._begin_action()
        self.context._fresh_clock()
        try:
            return function(*args)
        finally:
            with self._lock:
                self.current = None

    def start(self, name: str, args=(), done=None) -> threading.Thread:
        """Run action `name` in a new worker thread; `done(result, exception)` is called after."""
        def work() -> None:
            result, error = None, None
            try:
                result = self.call(name, args)
            except BaseException as e:  # reported, never lost in the thread
                error = e
                self.last_error = f"{type(e).__name__}: {e}"
                report(self.context, e, f"simple action {name}")
            if done is not None:
                done(result, error)

        t = threading.Thread(target=work, name=f"tdl-action-{name}", daemon=True)
        t.start()
        return t


# -------------------------------------------------------------------- the executables

def make_executor():
    """The executor of a TDL process: rclpy's SingleThreadedExecutor (measured here: its
    EventsExecutor costs more CPU per /clock message, the MultiThreadedExecutor halves the
    simulation's speed)."""
    import sys

    from rclpy.executors import SingleThreadedExecutor

    # an action thread woken by the clock waits for the GIL the spinning executor holds: hand it over
    # after 1 ms, not CPython's 5 ms (on sim time at RTF 8, 5 ms of wall is 40 ms of the robot's time)
    sys.setswitchinterval(0.001)
    return SingleThreadedExecutor()


def _spin(executor, rclpy, until: threading.Event | None = None) -> None:
    from rclpy.executors import ExternalShutdownException

    failures = 0
    try:
        while rclpy.ok() and not (until is not None and until.is_set()):
            try:
                executor.spin_once(timeout_sec=0.1)
                failures = 0
            except (KeyboardInterrupt, ExternalShutdownException):
                raise
            except RuntimeError as e:  # rclpy could not take one message (a peer died mid-send): go on
                failures += 1
                if failures == 1:
                    sys.stderr.write(f"tdl: a message could not be taken ({e}); going on\n")
                if failures > 100:
                    raise
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


SHUTDOWN_GRACE = 5.0  # seconds the node's teardown may take before the process just exits


def _shutdown(executor, node, rclpy, code: int = 0) -> None:
    """Tear the node down; a teardown that hangs (Fast DDS deleting a writer while peers die at the
    same moment: seen with 40 robot processes stopped at once) ends the process after
    SHUTDOWN_GRACE, with `code`, rather than leaving it behind."""
    def watchdog() -> None:
        sys.stderr.write(f"tdl: shutdown did not finish in {SHUTDOWN_GRACE:g} s; exiting\n")
        sys.stderr.flush()
        os._exit(code)

    timer = threading.Timer(SHUTDOWN_GRACE, watchdog)
    timer.daemon = True
    timer.start()
    try:
        executor.shutdown(timeout_sec=1.0)
    except Exception:
        pass
    _stop_clock_threads()
    try:
        node.destroy_node()
    except Exception:
        pass
    rclpy.try_shutdown()
    timer.cancel()


def action_call_problem(module, name: str, argc: int) -> str | None:
    """Why `name` with `argc` arguments cannot be called on this robot (one line), or None."""
    if name not in module.ACTIONS:
        import difflib

        close = difflib.get_close_matches(name, list(module.ACTIONS), n=1, cutoff=0.6)
        if not close:
            close = [n for n in module.ACTIONS if n.lower() == name.lower()]
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return (f"robot {module.ROBOT_NAME!r} has no simple action {name!r}{hint} "
                f"(it has: {', '.join(module.ACTIONS) or 'none'})")
    params = module.ACTIONS[name][1]
    if argc != len(params):
        return f"{name}({', '.join(params)}) takes {len(params)} argument(s), {argc} given"
    return None


def action_failed(result) -> bool:
    """An action fails when it returns False (the examples' `return drive_to(x, y)`)."""
    return result is False


def run_action(module, args=None) -> int:
    """`run_action NAME [ARG ...]`: run setup:, then one simple action, and exit: 0 when it
    completed, 1 if it raised (its traceback shows the .tdl lines) or returned False, 2 for an
    unknown action or a wrong argument count (one line, no traceback). `--list` prints the table."""
    argv_all = list(sys.argv if args is None else args)
    argv = [a for a in argv_all[1:]]
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    if not argv or argv[0] in ("-h", "--help"):
        sys.stdout.write("usage: run_action NAME [ARG ...] | --list\n")
        return 0 if argv else 2
    if argv[0] == "--list":
        sys.stdout.write("\n".join(f"{name}({', '.join(params)})"
                                   for name, (_, params) in module.ACTIONS.items()) + "\n")
        return 0
    problem = action_call_problem(module, argv[0], len(argv) - 1)
    if problem is not None:
        sys.stderr.write(f"run_action: {problem}\n")
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    init_ros(rclpy, argv_all)
    node = rclpy.create_node("run_action", namespace=module.ROBOT_NAME)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    context: Context = module.tdl
    context.attach(node, module)
    stop = threading.Event()
    spinner = threading.Thread(target=_spin, args=(executor, rclpy, stop), name="tdl-executor",
                               daemon=True)
    spinner.start()
    code = 0
    try:
        try:
            module.setup()
        except BaseException as e:
            sys.stderr.write(f"setup of robot {module.ROBOT_NAME} failed:\n{format_exception(e)}")
            return 1
        try:
            result = ActionRunner(module).call(argv[0], tuple(argv[1:]))
        except KeyboardInterrupt:
            code = 130
        except BaseException as e:
            sys.stderr.write(f"simple action {argv[0]} failed:\n{format_exception(e)}")
            code = 1
        else:
            if action_failed(result):
                sys.stderr.write(f"simple action {argv[0]} failed: it returned False\n")
                code = 1
            elif result is not None:
                sys.stdout.write(f"{result!r}\n")
        return code
    finally:
        context.stop()
        stop.set()
        spinner.join(timeout=2.0)
        _shutdown(executor, node, rclpy)


class Loaded:
    """A node loaded into a process (its own, or a container shared with other robots' nodes):
    `node`, `failed` (set when its code ended with an error: the node is done, as its own process
    would have exited 1), and `stop()` (tell the team, end the action threads; the host then
    destroys the node)."""

    def __init__(self, node, context: "Context", stop=None) -> None:
        self.node = node
        self.context = context
        self.failed = threading.Event()
        self._stop = stop

    def stop(self) -> None:
        try:
            if self._stop is not None:
                self._stop()
        finally:
            self.context.stop()


def load_node(module, node) -> Loaded:
    """A custom rosNode on `node` (created by the host, with its name, namespace, parameters and
    remappings): bind the contract, run its code in a worker thread. The node keeps its callbacks
    when the code returns; when it raises, the traceback names the .tdl lines and `failed` is set."""
    context: Context = module.tdl
    context.attach(node, module)
    loaded = Loaded(node, context)

    def work() -> None:
        try:
            module.run()
        except BaseException as e:
            report(context, e, f"rosNode {node.get_name()} of robot {module.ROBOT_NAME}")
            loaded.failed.set()

    threading.Thread(target=work, name=f"tdl-node-{module.ROBOT_NAME}-{node.get_name()}", daemon=True).start()
    return loaded


def init_ros(rclpy, args) -> None:
    """What every robot process does first: tracebacks in .tdl terms, TDL's discovery profile
    (runtime/dds.py: robots that join find the others within a second), then rclpy.init."""
    from .dds import use_tdl_discovery

    install_excepthook()
    use_tdl_discovery()
    rclpy.init(args=args)


def run_node(module, node_name: str, args=None) -> int:
    """A custom rosNode in its own process: create its node, then run its code in a worker thread
    while the executor spins; when the code returns, the node keeps spinning its callbacks until
    shutdown. Exits 1 if the code raised (its traceback shows the .tdl lines)."""
    import rclpy

    init_ros(rclpy, args)
    node = rclpy.create_node(node_name, namespace=module.ROBOT_NAME)
    lighten(node)
    clock_off_executor(node)
    executor = make_executor()
    executor.add_node(node)
    loaded = None
    try:
        loaded = load_node(module, node)
        _spin(executor, rclpy, loaded.failed)
    finally:
        if loaded is not None:
            loaded.stop()
        else:
            module.tdl.stop()
        code = 1 if loaded is not None and loaded.failed.is_set() else 0
        _shutdown(executor, node, rclpy, code)
    return code
