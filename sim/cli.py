"""`tdl sim PROJECT [--mission FILE] [--gui] [--speed X] [--seed N] [--record DIR] [--timeout S]`.

Checks and builds the project (`tdl build`), starts the world and its bridge (`python -m
sim.bridge`, one process), starts every robot with `tdl launch BUILD --sim-time` (each robot's
generated launch description, its own processes), and with `--mission` submits the mission and
prints a timeline in sim time: assignments with their costs, action starts and ends per robot,
re-allocations, robot positions every few seconds. Exit status 0 when the mission completed, 1 when
it failed, could not be served or the (sim) time ran out, 2 for a bad command line or mission file.
Every process it started ends on exit, error or Ctrl-C. The robots' own output (their nodes' logs)
goes to BUILD/sim/robots.log; errors are shown.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from .kinds import DEFAULT_KIND, KINDS

POSITIONS_EVERY = 5.0  # sim seconds between the timeline's position lines


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("project", metavar="PROJECT", help="the project folder (robot and task .tdl files)")
    p.add_argument("--mission", metavar="FILE", help="a mission to run (JSON or YAML, as `tdl mission submit`)")
    p.add_argument("--world", metavar="FILE", help="robot kinds and start poses (default: PROJECT/sim.json)")
    p.add_argument("--build", metavar="DIR", help="where to build (default: build/sim-<project>)")
    p.add_argument("--gui", action="store_true", help="open PyBullet's window")
    p.add_argument("--speed", type=float, default=0.0, metavar="X",
                   help="sim time per real second, at most (default 0: as fast as the robots keep up; 1: real "
                        "time). Either way the world waits for a robot whose clock or control loop falls "
                        "behind, so its control loops run as at real time")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the world (default 0)")
    p.add_argument("--clock-hz", type=float, default=None, metavar="HZ",
                   help="/clock messages per sim second, the world's control period (default: the bridge's, "
                        "docs/sim.md)")
    p.add_argument("--record", metavar="DIR", help="write the timeline (JSON lines) and trajectories (CSV) here")
    p.add_argument("--robots", nargs="+", metavar="ROBOT", help="simulate only these robots of the project")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="give up after S seconds of sim time (default 300 with --mission; without one, run until "
                        "Ctrl-C)")
    p.add_argument("--no-web", dest="web", action="store_false",
                   help="do not start the mission web interface (tdl serve)")
    p.add_argument("--port", type=int, default=8765, metavar="P",
                   help="the web interface's port (default 8765, or a free one when that is taken)")
    p.add_argument("--container", action="store_true",
                   help="run every robot's nodes in one process (tdl launch --container), for large teams")
    p.add_argument("--processes", type=int, default=0, metavar="N",
                   help="spread the robots' nodes over N processes (tdl launch --processes N)")


def world_config(project: Path, world_file: str | None, robots: list[str]) -> dict:
    path = Path(world_file) if world_file else project / "sim.json"
    config = json.loads(path.read_text()) if path.exists() else {"robots": {}}
    out = {}
    for i, name in enumerate(sorted(robots)):
        spec = dict(config.get("robots", {}).get(name, {}))
        spec.setdefault("kind", name if name in KINDS else DEFAULT_KIND)
        if spec["kind"] not in KINDS:
            raise SystemExit(f"tdl sim: {path}: robot {name}: unknown kind {spec['kind']!r} "
                             f"(kinds: {', '.join(sorted(KINDS))})")
        spec.setdefault("start", [-8.0 + 1.5 * (i % 10), -5.5 + 1.2 * (i // 10), 0.0])
        out[name] = spec
    return {"robots": out}


class Processes:
    """Children in their own process groups, output prefixed; all stopped on exit."""

    def __init__(self) -> None:
        self.children: list[tuple[str, subprocess.Popen]] = []
        self.lock = threading.Lock()
        self.log = None

    def start(self, label: str, cmd: list[str], env: dict, echo) -> subprocess.Popen:
        child = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 stdin=subprocess.DEVNULL, start_new_session=True, bufsize=1, errors="replace")
        self.children.append((label, child))

        def pump() -> None:
            for line in child.stdout:
                echo(label, line.rstrip("\n"))

        threading.Thread(target=pump, daemon=True).start()
        return child

    def stop(self) -> None:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            alive = [c for _, c in reversed(self.children) if c.poll() is None]
            for c in alive:
                try:
                    os.killpg(c.pid, sig)
                except OSError:
                    pass
            end = time.monotonic() + 20.0  # tdl launch escalates SIGINT, SIGTERM, SIGKILL 5 s apart: let it
            while time.monotonic() < end and any(c.poll() is None for c in alive):
                time.sleep(0.05)


def heartbeat_period(speed: float) -> float:
    """The robots' heartbeat period (sim s) at `--speed` (0: unpaced). Heartbeats, and the time a
    silent robot is lost, scale with the speed: at 5x real time a robot process starved of the CPU
    for a second must not be declared lost."""
    return 0.25 * max(1.0, speed / 2.0) if speed > 0 else 1.0


def max_lag(beat: float) -> float:
    """How far (sim s) the world may run ahead of the robots' heartbeat stamps before it waits for
    them. A heartbeat's stamp is up to one period old when it arrives, so the bound must exceed the
    period (or the world would wait for a heartbeat that only its own next step can make due); half
    a second more than that lets a robot handle what the world did in the meantime before it moves
    on. Unpaced, with a team of 20 in one process, 3 s let an award take 3-7 s of sim time to start
    the robots' actions (0.35 s at --speed 1) and the mission 37-40 s against 31; with 1.5 s it took
    32.6 s at the same real-time factor."""
    return max(1.5, beat + 0.5)


def run(args) -> int:
    from tdl_cli.mission import MissionFileError, load_tasks, make_submit, read_mission_file, settled

    if args.timeout is None and args.mission:
        args.timeout = 300.0
    from .bridge import display_available

    if args.gui and not display_available():
        print("tdl sim: --gui needs a display (DISPLAY is not set); run without --gui for the headless simulation",
              file=sys.stderr)
        return 2
    project = Path(args.project).resolve()
    build = Path(args.build or Path("build") / f"sim-{project.name}").resolve()
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[1]), env.get("PYTHONPATH", "")])
    tdl = [sys.executable, "-m", "tdl_cli.main"]
    r = subprocess.run([*tdl, "build", str(project), "-o", str(build)], env=env)
    if r.returncode != 0:
        return r.returncode
    manifest = json.loads((build / "tdl-build.json").read_text())
    robots = [r["name"] for r in manifest["robots"]]
    if args.robots:
        unknown = sorted(set(args.robots) - set(robots))
        if unknown:
            print(f"tdl sim: no robot {unknown[0]!r} in {project} (robots: {', '.join(robots)})", file=sys.stderr)
            return 2
        robots = [r for r in robots if r in args.robots]
    submit = None
    if args.mission:
        try:
            submit = make_submit(read_mission_file(Path(args.mission)), load_tasks(build), args.mission,
                                 f"sim-{int(time.time())}")
        except MissionFileError as e:
            print(f"tdl sim: {e}", file=sys.stderr)
            return 2
    r = subprocess.run([*tdl, "launch", str(build), "--dry-run"], env=env, stdout=subprocess.DEVNULL)
    if r.returncode != 0:
        return r.returncode
    world = world_config(project, args.world, robots)
    (build / "sim").mkdir(exist_ok=True)
    world_path = build / "sim" / "world.json"
    world_path.write_text(json.dumps(world, indent=2))

    record = Path(args.record).resolve() if args.record else None
    timeline = None
    if record is not None:
        record.mkdir(parents=True, exist_ok=True)
        timeline = open(record / "timeline.jsonl", "w")
    out_lock = threading.Lock()
    quiet_labels = {"robots"}

    robots_log = open(build / "sim" / "robots.log", "w")

    def echo(label: str, line: str) -> None:
        if label in quiet_labels:
            robots_log.write(line + "\n")
            if not any(k in line for k in ("ERROR", "Traceback", "Error", "skipping", "[tdl launch]")):
                return
        with out_lock:
            print(f"[{label}] {line}", flush=True)

    speed = args.speed
    beat = heartbeat_period(speed)
    params = [f"heartbeat_period:={beat:.3f}", f"lost_timeout:={10 * beat:.3f}", f"election_delay:={6 * beat:.3f}",
              f"bid_window:={10 * beat:.3f}", f"ack_timeout:={10 * beat:.3f}",  # closes early when all bid
              f"tick_period:={0.2 * beat:.3f}"]  # 5 ticks a heartbeat, as by default
    procs = Processes()
    client = None

    def terminate(*_):  # SIGTERM ends tdl sim as Ctrl-C does: every process it started goes too
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, terminate)
    try:
        bridge = [sys.executable, "-m", "sim.bridge", "--world", str(world_path), "--speed", str(speed),
                  "--seed", str(args.seed), "--max-lag", f"{max_lag(beat):.3f}"]
        if args.clock_hz:
            bridge += ["--clock-hz", str(args.clock_hz)]
        if args.gui:
            bridge.append("--gui")
        if record is not None:
            bridge += ["--record", str(record)]
        procs.start("sim", bridge, env, echo)
        launch = [*tdl, "launch", str(build), *robots, "--sim-time", "--no-build"]
        if args.container:
            launch.append("--container")
        if args.processes:
            launch += ["--processes", str(args.processes)]
        for p in params:
            launch += ["-p", p]
        procs.start("robots", launch, env, echo)
        if args.web:
            _start_web(procs, tdl, build, args.port, env, echo)
        client = SimClient()
        # every robot idle and placed (its gps node's lat/lng reached its bids): the first auction
        # then sees where everyone is, and the same seed gives the same assignments
        ok = client.wait(lambda: client.sim_time() > 0 and len(client.placed()) == len(robots)
                         and client.allocator_ready(), max(120.0, 10.0 * len(robots)))  # 20 robots' 40 processes start slowly on 2 cores
        if not ok:
            print(f"tdl sim: the robots did not come up (idle: {', '.join(sorted(client.idle())) or 'none'}; "
                  f"with a position: {', '.join(sorted(client.placed())) or 'none'}; "
                  f"an auctioneer ready to allocate: {'yes' if client.allocator_ready() else 'no'})",
                  file=sys.stderr)
            return 1
        settle = client.sim_time() + 3 * beat  # every robot's latest beat reached the auctioneer too
        client.wait(lambda: client.sim_time() >= settle, 60.0)
        say(out_lock, timeline, client.sim_time(), f"{len(robots)} robots ready: " +
            ", ".join(f"{n} ({world['robots'][n]['kind']})" for n in sorted(robots)))
        if submit is None:
            say(out_lock, timeline, client.sim_time(), "no mission: running until Ctrl-C" +
                ("" if args.timeout is None else f" or {args.timeout:g} s of sim time"))
            until = float("inf") if args.timeout is None else args.timeout
            while client.sim_time() <= until:
                client.spin(0.1)
                if any(c.poll() is not None for label, c in procs.children if label != "web"):
                    say(out_lock, timeline, client.sim_time(), "a simulation process ended unexpectedly")
                    return 1
            return 0
        mid = submit["mission"]
        client.send(submit)
        start, start_wall = client.sim_time(), time.monotonic()
        printer = TimelinePrinter(client, out_lock, timeline)
        next_positions = start
        while True:
            client.spin(0.05)
            m = client.mission(mid)
            now = client.sim_time()
            if m is not None:
                printer.mission(m)
                if settled(m):
                    break
            if now >= next_positions:
                next_positions = now + POSITIONS_EVERY
                printer.positions()
            if now - start > args.timeout:
                say(out_lock, timeline, now, f"timed out after {args.timeout:g} s of sim time")
                _reasons(out_lock, timeline, now, m)
                return 1
            if any(c.poll() is not None for label, c in procs.children if label != "web"):
                say(out_lock, timeline, now, "a simulation process ended unexpectedly")
                return 1
        printer.positions()
        ok = m["status"] == "completed"
        say(out_lock, timeline, client.sim_time(), f"mission {mid}: {m['status'] if ok else 'not completed'} "
            f"in {client.sim_time() - start:.1f} s of sim time ({time.monotonic() - start_wall:.1f} s wall: real-time "
            f"factor {(client.sim_time() - start) / max(time.monotonic() - start_wall, 1e-9):.1f})")
        _reasons(out_lock, timeline, client.sim_time(), m)
        return 0 if ok else 1
    except KeyboardInterrupt:
        return 130
    finally:
        if client is not None:
            client.close()
        procs.stop()
        robots_log.close()
        if timeline is not None:
            timeline.close()
        if record is not None:
            _plot(record, submit)


def _start_web(procs, tdl: list[str], build: Path, port: int, env: dict, echo) -> None:
    """The mission web interface (tdl serve) on the simulated field's image; it prints its URL (on
    `port`, or any free port when that is taken). Its end does not end the simulation."""
    from .plot import field_image

    field_image(build / "sim")
    procs.start("web", [*tdl, "serve", str(build), "--port", str(port), "--any-port-if-taken"], env, echo)


def _plot(record: Path, submit: dict | None) -> None:
    from .plot import plot
    from .world import geo_to_field

    tasks = []
    for e in (submit or {}).get("composite_tasks", ()):
        if e.get("lat") is not None and e.get("lng") is not None:
            tasks.append((e["id"], *geo_to_field(e["lat"], e["lng"])))
    try:
        path = plot(record, tasks, record / "field.png")
        print(f"tdl sim: recorded {record}/ (timeline.jsonl, trajectory_*.csv, {path.name})", flush=True)
    except OSError as e:
        print(f"tdl sim: could not plot the field: {e}", file=sys.stderr)


def _reasons(lock, timeline, t: float, m: dict | None) -> None:
    for c in (m or {}).get("composites", ()):
        if c["status"] != "completed":
            say(lock, timeline, t, f"  {c['id']} {c['name']}: {c['status']} ({c['reason']}: {c['detail']})")


def say(lock, timeline, t: float, text: str, **data) -> None:
    with lock:
        print(f"[t={t:7.2f}s] {text}", flush=True)
        if timeline is not None:
            timeline.write(json.dumps({"t": round(t, 3), "event": text, **data}) + "\n")
            timeline.flush()


class TimelinePrinter:
    def __init__(self, client, lock, timeline) -> None:
        from tdl_cli.mission import Printer

        outer = self

        class _Out:
            def write(self, text: str) -> None:
                if text.strip():
                    say(outer.lock, outer.timeline, outer.client.sim_time(), text.rstrip("\n"))

            def flush(self) -> None:
                pass

        self.client, self.lock, self.timeline = client, lock, timeline
        self.printer = Printer(_Out())

    def mission(self, m: dict) -> None:
        self.printer.mission(m)

    def positions(self) -> None:
        parts = []
        for name, hb in sorted(self.client.robots.items()):
            pose = hb.get("pose")
            if pose:
                parts.append(f"{name} ({pose['x']:.1f}, {pose['y']:.1f})")
        if self.client.ball is not None:
            parts.append(f"ball ({self.client.ball[0]:.2f}, {self.client.ball[1]:.2f})")
        if parts:
            say(self.lock, self.timeline, self.client.sim_time(), "positions: " + ", ".join(parts),
                robots={n: hb.get("pose") for n, hb in self.client.robots.items()}, ball=self.client.ball)


class SimClient:
    """The timeline's view of the team: a node on sim time that listens to /tdl/* and submits."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        from runtime import protocol as P
        from runtime.node import TOPICS, _qos

        self.P, self.rclpy, self.String = P, rclpy, String
        rclpy.init()
        from runtime.support import make_executor, on_demand_group, quiet

        # Not on sim time: the world's time is read from /clock when the timeline needs it (an
        # observer on sim time would be woken by every /clock message, 20 a sim second, for nothing)
        self.node = rclpy.create_node(f"tdl_sim_client_{os.getpid()}", start_parameter_services=False)
        self.executor = make_executor()  # its own, with the node added once (rclpy.spin_once adds and
        self.executor.add_node(self.node)  # removes it from the global executor at every call)
        self.ledger = None
        self.robots: dict[str, dict] = {}
        self.delivered = 0  # messages taken (see _drain)
        latched, depth, _ = TOPICS[P.MISSIONS]
        self.pub = self.node.create_publisher(String, P.MISSIONS, _qos(latched, depth), event_callbacks=quiet("pub"))
        for topic in (P.STATE, P.ROBOTS):
            latched, _, sub_depth = TOPICS[topic]
            self.node.create_subscription(String, topic, lambda m, t=topic: self._on(t, m.data), _qos(latched, sub_depth),
                                          event_callbacks=quiet("sub"))
        from nav_msgs.msg import Odometry

        self._ball, self._now = None, 0.0
        # read when shown, so never by the executor (and without QoS-event handlers, which the
        # executor would still wait on and run at every message)
        self._ball_sub = self.node.create_subscription(Odometry, "/sim/ball", self._on_ball, 1,
                                                       callback_group=on_demand_group(), event_callbacks=quiet("sub"))
        self._clock_sub = self.node.create_subscription(
            Clock, "/clock", lambda m: None, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
            callback_group=on_demand_group(), event_callbacks=quiet("sub"))

    @property
    def ball(self):
        from runtime.support import newest

        m = newest(self._ball_sub)
        if m is not None:
            self._on_ball(m)
        return self._ball

    def _on_ball(self, m) -> None:
        self._ball = (m.pose.pose.position.x, m.pose.pose.position.y)

    def _on(self, topic: str, text: str) -> None:
        self.delivered += 1
        try:
            msg = self.P.decode(text, topic)
        except self.P.ProtocolError:
            return
        if topic == self.P.STATE:
            if self.ledger is None or (msg["term"], msg["seq"]) > (self.ledger["term"], self.ledger["seq"]):
                self.ledger = msg
        else:
            self.robots[msg["robot"]] = msg

    def sim_time(self) -> float:
        """The world's time: the newest /clock (0 before the first)."""
        from runtime.support import newest

        m = newest(self._clock_sub)
        if m is not None:
            self._now = m.clock.sec + m.clock.nanosec * 1e-9
        return self._now

    def idle(self) -> set[str]:
        return {n for n, hb in self.robots.items() if hb["state"] == "idle"}

    def allocator_ready(self) -> bool:
        """A leader is elected and its allocation library is loaded (a mission submitted earlier
        waits for it in sim time: seconds of it, unpaced, with the import counted as mission time),
        and no other robot is loading it ahead of a failover (about a second of CPU that would
        otherwise be taken from the mission's first seconds)."""
        beats = self.robots.values()
        return (any(hb.get("role") == "leader" and hb.get("allocator", "ready") == "ready" for hb in beats)
                and not any(hb.get("allocator") == "loading" for hb in beats))

    def placed(self) -> set[str]:
        return {n for n, hb in self.robots.items() if hb["state"] == "idle" and hb.get("position")}

    def spin(self, seconds: float) -> None:
        """Wait up to `seconds` of wall time for a message on /tdl/*, then deliver every one that
        has arrived. Nothing else wakes this observer: /clock and the ball are read when shown."""
        self.executor.spin_once(timeout_sec=seconds)
        self._drain()

    def _drain(self) -> None:
        for _ in range(10_000):  # rclpy's executor yields every callback one wait made ready
            before = self.delivered
            self.executor.spin_once(timeout_sec=0)
            if self.delivered == before:
                return  # nothing was waiting

    def wait(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.spin(0.05)
            if cond():
                return True
        return False

    def send(self, msg: dict) -> None:
        self.pub.publish(self.String(data=json.dumps(msg)))

    def mission(self, mid: str):
        return None if self.ledger is None else self.ledger["missions"].get(mid)

    def close(self) -> None:
        try:
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown()
