"""`tdl mission submit | status | cancel`: ROS 2 clients of the runtime that join the graph.

    tdl mission submit FILE [--build DIR] [--id ID] [--wait] [--timeout S] [--format json]
    tdl mission status [--format json]
    tdl mission cancel MISSION_ID [COMPOSITE_ID]

FILE (JSON or YAML) lists composite tasks by name with their parameter values:
{"composite_tasks": [{"name": "Play_Ball", "lat": 60.3693, "lng": 5.3509}, ...]}; each entry may
have an `id`, `values` (other parameters) and a `timeout` (seconds), the file an
`action_timeout`. Names and parameters are checked against DIR/mission/tasks.json before anything
is sent (exit 2 with the exact place); the definitions travel with the mission, so a changed task
needs a `tdl build` and a new submit, never a robot restart.
Exit status of `submit --wait`: 0 when every composite task completed, 1 when one failed, could
not be served, or the time ran out (the reason per composite task is printed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import uuid
from pathlib import Path

from runtime import protocol as P

ENTRY_KEYS = {"id", "name", "lat", "lng", "values", "timeout"}
TERMINAL = ("completed", "failed", "cancelled")


class MissionFileError(Exception):
    """A mission file that cannot be sent: the text names the file and the place."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="mission_command", metavar="ACTION")
    sub.required = True
    s = sub.add_parser("submit", help="send a mission to the team's auctioneer",
                       description="send a mission (JSON or YAML) to the team's auctioneer")
    s.add_argument("file", metavar="FILE", help="the mission: {\"composite_tasks\": [{\"name\", \"lat\", \"lng\"}, ...]}")
    s.add_argument("--build", default="build", metavar="DIR", help="the tdl build folder (default: build)")
    s.add_argument("--id", dest="mission_id", metavar="ID", help="the mission id (default: generated)")
    s.add_argument("--wait", action="store_true", help="print the progress and wait until the mission ends")
    s.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="with --wait: give up after S seconds (exit 1); without: how long to wait for the "
                        "auctioneer to accept the mission (default 15)")
    s.add_argument("--format", choices=("text", "json"), default="text", help="output format (default: text)")
    st = sub.add_parser("status", help="robots, missions, assignments and action states",
                        description="print the team's robots, missions, assignments and action states")
    st.add_argument("--format", choices=("text", "json"), default="text", help="output format (default: text)")
    st.add_argument("--listen", type=float, default=2.0, metavar="S",
                    help="how long to listen (default 2 s: DDS discovery of a joining process takes up to ~1.3 s)")
    c = sub.add_parser("cancel", help="cancel a mission or one of its composite tasks",
                       description="cancel a mission or one composite task of it")
    c.add_argument("mission", metavar="MISSION_ID")
    c.add_argument("composite", metavar="COMPOSITE_ID", nargs="?")
    c.add_argument("--timeout", type=float, default=10.0, metavar="S", help="how long to wait for the auctioneer")


# ------------------------------------------------------------------ reading and checking a mission file

def _no_dupes(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise MissionFileError(f"duplicate key {k!r}")
        out[k] = v
    return out


def read_mission_file(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise MissionFileError(f"{path}: cannot read: {e}") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
            raise MissionFileError(f"{path}{where}: not YAML: {getattr(e, 'problem', e)}") from None
    else:
        try:
            data = json.loads(text, object_pairs_hook=_no_dupes)
        except MissionFileError as e:
            raise MissionFileError(f"{path}: {e}") from None
        except json.JSONDecodeError as e:
            raise MissionFileError(f"{path}:{e.lineno}:{e.colno}: not JSON: {e.msg}") from None
        except (ValueError, RecursionError) as e:
            raise MissionFileError(f"{path}: not JSON: {str(e)[:100]}") from None
    return data


def load_tasks(build: Path) -> dict:
    path = build / "mission" / "tasks.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError:
        raise MissionFileError(f"{path} not found: run `tdl build PROJECT -o {build}` first") from None
    except ValueError as e:
        raise MissionFileError(f"{path}: not JSON ({e})") from None
    return {c["name"]: c for c in data.get("composite_tasks", ())}


def _number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def make_submit(data, tasks: dict, source: str, mission_id: str) -> dict:
    """The tdl.submit message of a mission file, or MissionFileError naming the exact place."""
    def bad(where: str, why: str):
        raise MissionFileError(f"{source}: {where}: {why}")

    if not isinstance(data, dict):
        bad("top level", "must be an object with composite_tasks")
    extra = set(data) - {"composite_tasks", "action_timeout", "id"}
    if extra:
        bad(sorted(extra)[0], "unknown key (allowed: composite_tasks, action_timeout, id)")
    entries = data.get("composite_tasks")
    if not isinstance(entries, list) or not entries:
        bad("composite_tasks", "must be a non-empty list")
    out, defs, ids = [], {}, set()
    for i, e in enumerate(entries):
        where = f"composite_tasks[{i}]"
        if not isinstance(e, dict):
            bad(where, "must be an object")
        for k in e:
            if k not in ENTRY_KEYS:
                bad(f"{where}.{k}", f"unknown key (allowed: {', '.join(sorted(ENTRY_KEYS))})")
        name = e.get("name")
        if not isinstance(name, str) or not name:
            bad(f"{where}.name", "missing")
        if name not in tasks:
            import difflib

            close = difflib.get_close_matches(name, list(tasks), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            bad(f"{where}.name", f"unknown composite task {name!r}{hint} (known: {', '.join(sorted(tasks))})")
        values = e.get("values", {})
        if not isinstance(values, dict):
            bad(f"{where}.values", "must be an object")
        for k in ("lat", "lng"):
            if k in e and not _number(e[k]):
                bad(f"{where}.{k}", "must be a finite number")
        if "lat" in e and not -90 <= e["lat"] <= 90:
            bad(f"{where}.lat", "must be in [-90, 90]")
        if "lng" in e and not -180 <= e["lng"] <= 180:
            bad(f"{where}.lng", "must be in [-180, 180]")
        if "timeout" in e and (not _number(e["timeout"]) or e["timeout"] <= 0):
            bad(f"{where}.timeout", "must be a number of seconds > 0")
        given = set(values) | {k for k in ("lat", "lng") if k in e}
        missing = [p for p in tasks[name].get("parameters", ()) if p not in given]
        if missing:
            bad(where, f"missing parameter(s) {', '.join(missing)} of composite task {name}"
                       f"({', '.join(tasks[name].get('parameters', ()))})")
        cid = e.get("id", f"{name}-{i + 1}")
        if not isinstance(cid, str) or not cid or "/" in cid:
            bad(f"{where}.id", "must be a non-empty string without '/'")
        if cid in ids:
            bad(f"{where}.id", f"duplicate id {cid!r}")
        ids.add(cid)
        entry = {"id": cid, "name": name, "values": values}
        for k in ("lat", "lng", "timeout"):
            if k in e:
                entry[k] = e[k]
        out.append(entry)
        d = tasks[name]
        defs[name] = {"name": name, "parameters": d.get("parameters", []),
                      "tasks": [{"name": t["name"], "actions": [
                          {k: a.get(k) for k in ("name", "id", "after", "sync", "args", "positional")}
                          for a in t["actions"]]} for t in d["tasks"]]}
    msg = P.message("tdl.submit", mission=mission_id, definitions=defs, composite_tasks=out)
    if "action_timeout" in data:
        if not _number(data["action_timeout"]) or data["action_timeout"] <= 0:
            bad("action_timeout", "must be a number of seconds > 0")
        msg["action_timeout"] = data["action_timeout"]
    try:
        P.validate(msg, P.MISSIONS)
    except P.ProtocolError as e:
        bad("mission", str(e))
    return msg


# ------------------------------------------------------------------ the ROS client

class Client:
    """A short-lived node that listens to the runtime's topics and sends mission messages."""

    def __init__(self, name: str = "tdl_mission") -> None:
        import rclpy
        from std_msgs.msg import String

        from runtime.node import TOPICS, _qos

        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node(f"{name}_{uuid.uuid4().hex[:6]}")
        self.String = String
        self.ledger: dict | None = None
        self.robots: dict[str, tuple[dict, float]] = {}
        self.progress: list[dict] = []
        latched, depth, sub_depth = TOPICS[P.MISSIONS]
        self.pub = self.node.create_publisher(String, P.MISSIONS, _qos(latched, depth))
        for topic in (P.STATE, P.ROBOTS, P.REPORTS):
            latched, _, sub_depth = TOPICS[topic]
            self.node.create_subscription(String, topic, lambda m, t=topic: self._on(t, m.data), _qos(latched, sub_depth))

    def _on(self, topic: str, text: str) -> None:
        try:
            msg = P.decode(text, topic)
        except P.ProtocolError:
            return
        if topic == P.STATE:
            old = self.ledger
            if old is None or (msg["term"], msg["seq"]) > (old["term"], old["seq"]):
                self.ledger = msg
        elif topic == P.ROBOTS:
            self.robots[msg["robot"]] = (msg, time.monotonic())
        elif msg["schema"] == "tdl.progress":
            self.progress.append(msg)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def send(self, msg: dict) -> None:
        self.pub.publish(self.String(data=json.dumps(msg)))

    def close(self) -> None:
        try:
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown()


def _mission(ledger: dict | None, mid: str) -> dict | None:
    return None if ledger is None else ledger["missions"].get(mid)


class Printer:
    """Prints what changed in a mission between two ledgers: assignments, action starts and ends,
    re-allocations, composite outcomes."""

    def __init__(self, out) -> None:
        self.out = out
        self.seen: set = set()

    def say(self, text: str) -> None:
        self.out.write(text + "\n")
        self.out.flush()

    def mission(self, m: dict) -> None:
        for c in m["composites"]:
            for t in c["tasks"]:
                key = f"{m['id']}/{c['id']}/{t['name']}"
                for a in t["attempts"]:
                    tag = ("award", key, a["epoch"])
                    if tag not in self.seen:
                        self.seen.add(tag)
                        self.say(f"assigned  {key} -> {a['robot']} (cost {a.get('cost') or 0:.1f})")
                    for s in a.get("steps", ()):
                        tag = ("start", key, a["epoch"], s["step"])
                        if tag not in self.seen:
                            self.seen.add(tag)
                            self.say(f"started   {key} step {s['step'] + 1} {s['name']} on {a['robot']}")
                        if s["end"] is not None and ("end",) + tag[1:] not in self.seen:
                            self.seen.add(("end",) + tag[1:])
                            why = f": {s['reason']}" if s.get("reason") else ""
                            self.say(f"{s['outcome']:<9} {key} step {s['step'] + 1} {s['name']} on {a['robot']}{why}")
                    if a["outcome"] not in (None, "completed") and ("realloc", key, a["epoch"]) not in self.seen:
                        self.seen.add(("realloc", key, a["epoch"]))
                        self.say(f"re-allocating {key}: {a['outcome']} on {a['robot']} ({a.get('reason')})")
            tag = ("composite", c["id"], c["status"], c["reason"])
            if tag not in self.seen and (c["status"] in TERMINAL or c["status"] == "unallocatable"):
                self.seen.add(tag)
                why = f" ({c['reason']}: {c['detail']})" if c.get("reason") else ""
                self.say(f"{c['status']:<9} {m['id']}/{c['id']} {c['name']}{why}")


def submit(args) -> int:
    path = Path(args.file)
    mid = args.mission_id or f"m-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:4]}"
    try:
        data = read_mission_file(path)
        if isinstance(data, dict) and args.mission_id is None and isinstance(data.get("id"), str):
            mid = data["id"]
        msg = make_submit(data, load_tasks(Path(args.build)), str(path), mid)
    except MissionFileError as e:
        print(f"tdl mission: {e}", file=sys.stderr)
        return 2
    client = Client()
    printer = Printer(sys.stdout if args.format == "text" else sys.stderr)
    try:
        client.send(msg)
        accept_by = time.monotonic() + (args.timeout if args.timeout and not args.wait else 15.0)
        resend = time.monotonic() + 2.0
        while _mission(client.ledger, mid) is None:
            if time.monotonic() > resend:  # the auctioneer adopts a mission once, by its id
                client.send(msg)
                resend = time.monotonic() + 2.0
            if time.monotonic() > accept_by:
                print(f"tdl mission: no auctioneer accepted mission {mid} (is a robot running? "
                      f"ROS_DOMAIN_ID={__import__('os').environ.get('ROS_DOMAIN_ID', '0')})", file=sys.stderr)
                return 1
            client.spin(0.05)
        if args.format == "text":
            printer.say(f"mission {mid} accepted by {client.ledger['leader']} "
                        f"({len(msg['composite_tasks'])} composite task(s))")
        if not args.wait:
            if args.format == "json":
                print(json.dumps({"mission": mid, "accepted": True, "leader": client.ledger["leader"]}))
            return 0
        deadline = None if args.timeout is None else time.monotonic() + args.timeout
        while True:
            m = _mission(client.ledger, mid)
            printer.mission(m)
            if settled(m):
                break
            if deadline is not None and time.monotonic() > deadline:
                printer.say(f"timed out after {args.timeout:g} s")
                _report(m, args.format, timed_out=True)
                return 1
            client.spin(0.05)
        return _report(m, args.format)
    finally:
        client.close()


def settled(m: dict) -> bool:
    """Every composite task ended, or cannot be served by the robots there are."""
    return m["status"] != "running" or all(c["status"] in TERMINAL or c["status"] == "unallocatable"
                                           for c in m["composites"])


def _report(m: dict, fmt: str, timed_out: bool = False) -> int:
    ok = m["status"] == "completed" and not timed_out
    if fmt == "json":
        status = "timeout" if timed_out else m["status"] if m["status"] != "running" else "unallocatable"
        print(json.dumps({"mission": m["id"], "status": status, "composites": [
            {"id": c["id"], "name": c["name"], "status": c["status"], "reason": c["reason"], "detail": c["detail"],
             "tasks": [{"name": t["name"], "status": t["status"], "robot": t["robot"], "attempts": t["attempts"]}
                       for t in c["tasks"]]} for c in m["composites"]]}, indent=2))
    else:
        word = "timed out" if timed_out else m["status"] if m["status"] != "running" else "not fully served"
        print(f"mission {m['id']}: {word}")
        for c in m["composites"]:
            if c["status"] != "completed":
                why = f": {c['reason']} ({c['detail']})" if c.get("reason") else ""
                print(f"  {c['id']} {c['name']}: {c['status']}{why}")
    return 0 if ok else 1


def status(args) -> int:
    client = Client()
    try:
        client.spin(args.listen)
        now = time.monotonic()
        led = client.ledger
        robots = []
        for name, (hb, seen) in sorted(client.robots.items()):
            robots.append({"robot": name, "state": hb["state"], "role": hb.get("role"), "term": hb.get("term"),
                           "position": hb.get("position"), "heartbeat_age": round(now - seen, 3),
                           "assignment": hb.get("assignment"), "error": hb.get("error")})
        data = {"leader": None if led is None else led["leader"], "term": None if led is None else led["term"],
                "robots": robots, "missions": [] if led is None else list(led["missions"].values())}
        if args.format == "json":
            print(json.dumps(data, indent=2))
            return 0
        print(f"auctioneer: {data['leader'] or 'none seen'}" + (f" (term {data['term']})" if data["term"] else ""))
        print(f"{'robot':<16} {'state':<8} {'role':<7} {'age':>6}  position             assignment")
        for r in robots:
            pos = r["position"]
            where = "-" if not pos else f"{pos['lat']:.5f},{pos['lng']:.5f}"
            job = r["assignment"]
            print(f"{r['robot']:<16} {r['state']:<8} {r['role'] or '':<7} {r['heartbeat_age']:>5.1f}s  {where:<20} "
                  f"{'' if not job else job['key'] + ' step ' + str(job['done'] + 1)}")
        for m in data["missions"]:
            print(f"mission {m['id']}: {m['status']}")
            for c in m["composites"]:
                why = f" ({c['reason']})" if c.get("reason") else ""
                print(f"  {c['id']} {c['name']}: {c['status']}{why}")
                for t in c["tasks"]:
                    print(f"    {t['name']:<20} {t['status']:<10} {t['robot'] or '-'}  step {t['done']}/{len(t['steps'])}")
        return 0
    finally:
        client.close()


def cancel(args) -> int:
    client = Client()
    try:
        client.spin(0.5)
        msg = P.message("tdl.cancel", mission=args.mission)
        if args.composite:
            msg["composite"] = args.composite
        client.send(msg)
        end = time.monotonic() + args.timeout
        while time.monotonic() < end:
            m = _mission(client.ledger, args.mission)
            if m is not None:
                targets = [c for c in m["composites"] if args.composite in (None, c["id"])]
                if not targets:
                    print(f"tdl mission: mission {args.mission} has no composite task {args.composite!r}", file=sys.stderr)
                    return 2
                if all(c["status"] in TERMINAL or c["status"] == "unallocatable" for c in targets):
                    for c in targets:
                        print(f"{m['id']}/{c['id']}: {c['status']}")
                    return 0
            client.spin(0.05)
        print(f"tdl mission: the auctioneer did not confirm the cancel of {args.mission} within {args.timeout:g} s",
              file=sys.stderr)
        return 1
    finally:
        client.close()


def run(args) -> int:
    return {"submit": submit, "status": status, "cancel": cancel}[args.mission_command](args)
