"""The robot's task allocation module as a pure state machine: membership, election, bidding,
execution with after/sync, and — on the robot that is elected — the auctioneer.

`Agent.handle(topic, message, now)` and `Agent.tick(now)` take decoded, validated messages and the
node clock's time in seconds, and return a list of effects for the thin rclpy layer (node.py) to
carry out: `Publish(topic, text)`, `StartAction(name, args, timeout)`, `CancelAction()`,
`Log(level, text)`. `Agent.action_done(...)` is called when the action runner finishes. Nothing
here touches ROS, threads or the wall clock, so N agents on an in-memory bus with a fake clock
(tests/runtime/test_runtime_agent.py) run the same code the robots run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from . import protocol as P
from .auctioneer import Auctioneer

MAX_REQUESTS = 200


@dataclass(frozen=True)
class Publish:
    topic: str
    text: str


@dataclass(frozen=True)
class StartAction:
    name: str
    args: tuple
    timeout: float | None


@dataclass(frozen=True)
class CancelAction:
    reason: str


@dataclass(frozen=True)
class Log:
    level: str  # "info" | "warn" | "error"
    text: str


@dataclass
class Timings:
    """Every period and timeout of the runtime, in seconds of the node's clock."""

    heartbeat: float = 0.25  # heartbeat period
    lost: float = 1.5  # a robot silent this long is lost
    election: float = 1.5  # a new robot listens this long before it may elect itself: longer than DDS
    #                        discovery takes (≤ 0.9 s with runtime/fastdds.xml, up to 3 s without)
    bid_window: float = 0.2  # the longest an auction waits for bids
    ack: float = 1.0  # an award not acknowledged in this time is re-auctioned
    action: float = 120.0  # default action timeout (a mission may override it)
    max_attempts: int = 3  # failed attempts of one sub-task before its composite task fails


def distance_m(lat1: float, lng1: float, lat2: float, lng2: float) -> float:
    """Great-circle distance in metres (the default bid: the thesis bids -distance)."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lng2 - lng1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * 6_371_008.8 * math.asin(min(1.0, math.sqrt(a)))


@dataclass
class Job:
    """The sub-task this robot was awarded and is running."""

    key: str
    epoch: int
    term: int
    steps: list
    action_timeout: float | None
    step: int = 0
    phase: str = "waiting"  # waiting (for after/sync) | running | done
    ready_sent: bool = False

    @property
    def composite(self) -> str:
        return P.composite_key(self.key)


@dataclass
class Peer:
    heartbeat: dict
    seen: float


@dataclass
class Agent:
    name: str
    actions: dict  # action name -> tuple of parameter names (the robot's own table)
    timings: Timings = field(default_factory=Timings)
    method: str = "default"
    package: str = ""
    node_name: str = ""
    started: float | None = None
    state: str = "starting"  # starting | idle | busy | error | offline
    error: str | None = None
    position: tuple | None = None  # (lat, lng) for bidding
    pose: dict | None = None
    published: dict = field(default_factory=dict)
    incarnation: str = ""  # differs on every start of the robot's process
    # whether the allocation library (numpy, scipy) is loaded: an auction closes only then, so that
    # the first auction never blocks the robot (its heartbeats, its clock) on the import
    library_ready: Callable[[], bool] = lambda: True
    # a member's own preload of that library (see may_lead): None (not started), "loading", "ready";
    # its heartbeat says so, so that a simulation starts its mission only once no import is running
    library_preload: Callable[[], str | None] = lambda: None

    def __post_init__(self) -> None:
        self.term = 0  # the highest term seen
        self.seq = 0
        self.peers: dict[str, Peer] = {}
        self.job: Job | None = None
        self.finished: list[dict] = []  # last sub-tasks this robot finished (for a new leader)
        self.ignored: set = set()  # forged awards already logged once
        self.requests: list[dict] = []  # the latest submits and cancels (adopted once, by mission id)
        self.bids: dict[tuple[int, int], tuple] = {}  # (term, auction) -> (keys bid on, ledger epoch then)
        self.ledger: dict | None = None  # latest mission state seen (highest term, seq)
        self.leader: Auctioneer | None = None
        self.last_beat = -math.inf
        self.action_running = False  # the runner's thread has not returned yet
        self.stats = {"sent": 0, "received": 0, "dropped": 0}

    # ---------------------------------------------------------------- lifecycle
    def ready(self, ok: bool, error: str | None = None) -> None:
        """setup: finished (ok) or raised (error)."""
        self.state = "idle" if ok else "error"
        self.error = error

    def stop(self, now: float) -> list:
        """A clean shutdown: tell the others at once (they need not wait for the timeout)."""
        self.state = "offline"
        if self.job is not None:
            self.job = None
        return [self._heartbeat(now)]

    # ---------------------------------------------------------------- inputs
    def handle(self, topic: str, msg: dict, now: float) -> list:
        """One validated message received on `topic`."""
        self.stats["received"] += 1
        if self.started is None:
            self.started = now
        s = msg["schema"]
        out: list = []
        if s == "tdl.robot":
            self._on_heartbeat(msg, now, out)
        elif s == "tdl.state":
            self._on_state(msg, now, out)
        elif s == "tdl.call":
            self._on_call(msg, now, out)
        elif s == "tdl.award":
            self._on_award(msg, now, out)
        if s in ("tdl.submit", "tdl.cancel"):  # kept: a leader elected later must see them too
            self.requests.append(msg)
            del self.requests[:-MAX_REQUESTS]
        if self.leader is not None and s in ("tdl.submit", "tdl.cancel", "tdl.bid", "tdl.ack",
                                             "tdl.progress", "tdl.robot"):
            self.leader.handle(msg, now, self._live(now))
            out += self._leader_effects(now)
        out += self._drive(now)
        return out

    def tick(self, now: float) -> list:
        if self.started is None:
            self.started = now
        out: list = []
        self._elect(now, out)
        if self.leader is not None:
            self.leader.tick(now, self._live(now))
            out += self._leader_effects(now)
        out += self._drive(now)
        if now - self.last_beat >= self.timings.heartbeat:
            out.append(self._heartbeat(now))
        return out

    def action_done(self, now: float, result, error: str | None, timed_out: bool = False) -> list:
        """The action runner finished the current action (or gave up on it after its timeout)."""
        self.action_running = False
        job = self.job
        if job is None or job.phase != "running":
            return [self._heartbeat(now)]
        step = job.steps[job.step]
        out: list = []
        if timed_out or error is not None or result is False:
            reason = ("timed out" if timed_out else error if error is not None else "returned False")
            reason = f"{step['name']}: {reason}"
            out.append(self._progress(job, "failed", now, reason))
            self._finish(job, "failed", reason)
        else:
            out.append(self._progress(job, "completed", now))
            job.step += 1
            job.phase = "waiting"
            job.ready_sent = False
            if job.step >= len(job.steps):
                self._finish(job, "completed")
        out += self._drive(now)
        out.append(self._heartbeat(now))
        return out

    # ---------------------------------------------------------------- membership and election
    def _live(self, now: float) -> dict[str, dict]:
        """Robots with a fresh heartbeat (this one included), name -> latest heartbeat."""
        live = {n: p.heartbeat for n, p in self.peers.items()
                if now - p.seen <= self.timings.lost and p.heartbeat["state"] != "offline"}
        if self.state != "offline":
            live[self.name] = self._beat_body(now)
        return live

    def _on_heartbeat(self, msg: dict, now: float, out: list) -> None:
        name = msg["robot"]
        if name == self.name:
            return
        old = self.peers.get(name)
        if old is not None and msg["seq"] <= old.heartbeat["seq"] and msg.get("incarnation") == \
                old.heartbeat.get("incarnation"):
            return  # a duplicate or reordered beat
        self.peers[name] = Peer(msg, now)
        term = msg.get("term") or 0
        if msg.get("role") == "leader":
            if term > self.term:
                self.term = term
            if self.leader is not None and (term, _neg(name)) > (self.leader.term, _neg(self.name)):
                out.append(Log("warn", f"robot {name} leads term {term}: stepping down from term "
                                       f"{self.leader.term}"))
                self._step_down(now, out)

    def _step_down(self, now: float, out: list) -> None:
        """Hand over: publish this term's ledger once more, for the new leader to merge."""
        self.leader.dirty = True
        out += self._leader_effects(now, force=True)
        self.leader = None

    def current_leader(self, now: float) -> tuple[str, int] | None:
        """(name, term) of the live robot that leads the highest term, if any."""
        best = None
        if self.leader is not None:
            best = (self.leader.term, _neg(self.name), self.name)
        for n, p in self.peers.items():
            hb = p.heartbeat
            if hb.get("role") == "leader" and now - p.seen <= self.timings.lost and hb["state"] != "offline":
                cand = (hb.get("term") or 0, _neg(n), n)
                if best is None or cand > best:
                    best = cand
        return None if best is None else (best[2], best[0])

    def may_lead(self, now: float) -> bool:
        """True if this robot leads, or would be elected if the leader were lost now: the live
        robot with the smallest name other than the leader. These robots load the auctioneer's
        allocation library ahead of need; the others never have to. A robot still listening for
        its peers (the election delay) does not guess: having heard only the leader, every robot
        would think itself next, and each would spend its ~1 s of CPU on the import."""
        if self.leader is not None:
            return True
        if self.started is None or now - self.started < self.timings.election:
            return False
        lead = self.current_leader(now)
        others = sorted(n for n in self._live(now) if lead is None or n != lead[0])
        return bool(others) and others[0] == self.name

    def _elect(self, now: float, out: list) -> None:
        if self.leader is not None or self.state in ("offline", "starting"):
            return
        if self.current_leader(now) is not None:
            return
        if now - self.started < self.timings.election:
            return  # listen first: a leader may already exist
        live = self._live(now)
        candidates = sorted(n for n, hb in live.items() if hb["state"] != "starting")
        if not candidates or candidates[0] != self.name:
            return
        self.term += 1
        self.leader = Auctioneer(self.name, self.term, self.timings, self.method, self.ledger, now)
        self.leader.library_ready = self.library_ready
        out.append(Log("info", f"robot {self.name} is the auctioneer (term {self.term})"))
        live = self._live(now)
        for msg in self.requests:  # submits and cancels sent while there was no auctioneer
            self.leader.handle(msg, now, live)
        for name, hb in live.items():  # what every robot runs, before the first ledger goes out
            if name != self.name:
                self.leader.handle(hb, now, live)
        if self.job is not None:
            self.leader.handle(self._beat_body(now), now, live)
        out.append(self._heartbeat(now))

    # ---------------------------------------------------------------- bidding
    def _from_leader(self, term: int) -> bool:
        """A message of the leader of `term`: current (or newer) terms only."""
        if term < self.term:
            return False
        self.term = term
        return True

    def free(self) -> bool:
        return self.state == "idle" and self.job is None and not self.action_running

    def _capable(self, item: dict) -> bool:
        if self.name in item.get("exclude", ()):
            return False
        for name, argc in item["actions"]:
            params = self.actions.get(name)
            if params is None or len(params) != argc:
                return False
        return True

    def _on_call(self, msg: dict, now: float, out: list) -> None:
        if not self._from_leader(msg["term"]):
            return
        costs = {}
        if self.free():  # a busy robot answers too, with no bid, so the auction need not wait for it
            for item in msg["items"]:
                if self._capable(item):
                    costs[item["key"]] = self.cost(item)
        seen_epoch = 0 if self.ledger is None else self.ledger.get("epoch", 0)
        self.bids[(msg["term"], msg["auction"])] = (set(costs), seen_epoch)
        while len(self.bids) > 8:
            self.bids.pop(next(iter(self.bids)))
        self.stats["sent"] += 1
        out.append(Publish(P.REPORTS, P.encode("tdl.bid", term=msg["term"], auction=msg["auction"],
                                               robot=self.name, costs=costs)))

    def cost(self, item: dict) -> float:
        """This robot's bid: its distance to the composite task (0 when either place is unknown)."""
        if self.position is None or item.get("lat") is None or item.get("lng") is None:
            return 0.0
        return distance_m(self.position[0], self.position[1], item["lat"], item["lng"])

    def _bid_on(self, award: dict) -> bool:
        """An award answers a bid: this robot bid on its key in that auction, and its epoch is newer
        than every epoch the robot had seen when it bid (epochs only grow)."""
        keys, seen_epoch = self.bids.get((award["term"], award["auction"]), ((), 0))
        return award["key"] in keys and award["epoch"] > seen_epoch

    def _on_award(self, msg: dict, now: float, out: list) -> None:
        if msg["robot"] != self.name or not self._from_leader(msg["term"]):
            return
        job = self.job
        if job is not None and job.key == msg["key"] and job.epoch == msg["epoch"]:
            accept = True  # a repeated award
        elif not self._bid_on(msg):
            if (msg["key"], msg["epoch"]) in self.ignored:
                return
            self.ignored.add((msg["key"], msg["epoch"]))
            out.append(Log("warn", f"ignored an award of {msg['key']} (epoch {msg['epoch']}) that answers no bid "
                                   f"of this robot (term {msg['term']}, auction {msg['auction']})"))
            return
        elif self.free():
            accept = all(self._capable({"actions": [[s["name"], len(s.get("args", ()))]]}) for s in msg["steps"])
            if accept:
                self.job = Job(msg["key"], msg["epoch"], msg["term"], msg["steps"], msg.get("action_timeout"))
                self.state = "busy"
        else:
            accept = False
        self.stats["sent"] += 1
        out.append(Publish(P.REPORTS, P.encode("tdl.ack", term=msg["term"], robot=self.name, key=msg["key"],
                                               epoch=msg["epoch"], accept=accept)))
        if accept:
            out.append(Log("info", f"awarded {msg['key']} (epoch {msg['epoch']})"))

    # ---------------------------------------------------------------- execution
    def _on_state(self, msg: dict, now: float, out: list) -> None:
        if self.leader is not None and msg["leader"] != self.name and \
                (msg["term"], _neg(msg["leader"])) < (self.leader.term, _neg(self.name)):
            # the ledger of a leader this one outranks: an older term (a healed partition) or the
            # same term won by name (two robots that elected themselves before they heard each other)
            self.leader.merge(msg, now)
            out += self._leader_effects(now)
            return
        if msg["term"] < self.term:
            return
        old = self.ledger
        if old is not None and (msg["term"], msg["seq"]) <= (old["term"], old["seq"]):
            return
        self.term = msg["term"]
        self.ledger = msg
        if self.leader is not None and msg["leader"] != self.name:  # it outranks this leader (see above)
            out.append(Log("warn", f"robot {msg['leader']} publishes term {msg['term']}: stepping down"))
            self._step_down(now, out)
        self._fence(out)

    def _task_in_ledger(self, key: str) -> dict | None:
        if self.ledger is None:
            return None
        mission, composite, task = key.split("/", 2)
        m = self.ledger["missions"].get(mission)
        if not isinstance(m, dict):
            return None
        for c in m.get("composites", ()):
            if c.get("id") == composite:
                for t in c.get("tasks", ()):
                    if t.get("name") == task:
                        return {"composite": c, "task": t}
        return None

    def _fence(self, out: list) -> None:
        """Stop a sub-task the ledger no longer gives this robot (re-assigned after this robot was
        declared lost, cancelled, or failed): a ledger at least as new as the award decides."""
        job = self.job
        if job is None or self.ledger is None or self.ledger.get("epoch", 0) < job.epoch:
            return
        found = self._task_in_ledger(job.key)
        t = None if found is None else found["task"]
        if t is not None and t.get("epoch") == job.epoch and t.get("robot") == self.name and \
                t.get("status") in ("awarded", "running"):
            return
        why = "cancelled" if t is not None and t.get("status") == "cancelled" else "re-assigned or withdrawn"
        out.append(Log("warn", f"{job.key} (epoch {job.epoch}) is no longer this robot's: {why}; stopping"))
        if job.phase == "running":
            out.append(CancelAction(why))
        self.job = None
        self.state = "idle" if self.state == "busy" else self.state

    def _finish(self, job: Job, outcome: str, reason: str | None = None) -> None:
        entry = {"key": job.key, "epoch": job.epoch, "outcome": outcome}
        if reason:
            entry["reason"] = reason[:500]
        self.finished = (self.finished + [entry])[-20:]
        self.job = None
        if self.state == "busy":
            self.state = "idle"

    def _gates_open(self, job: Job, out: list, now: float) -> bool:
        step = job.steps[job.step]
        after = step.get("after") or ()
        found = self._task_in_ledger(job.key) if (after or step.get("sync") is not None) else None
        composite = None if found is None else found["composite"]
        if after:
            done = set() if composite is None else set(composite.get("done_ids", ()))
            if not set(after) <= done:
                return False
        sync = step.get("sync")
        if sync is not None:
            if not job.ready_sent:
                job.ready_sent = True
                out.append(self._progress(job, "ready", now))
            group = None if composite is None else composite.get("sync", {}).get(str(sync))
            released = group is not None and group.get("released_epoch", {}).get(job.key.rsplit("/", 1)[1]) == job.epoch
            if not released:
                return False
        return True

    def _drive(self, now: float) -> list:
        out: list = []
        job = self.job
        if job is None or job.phase != "waiting" or self.action_running:
            return out
        if job.step >= len(job.steps):
            return out
        if not self._gates_open(job, out, now):
            return out
        step = job.steps[job.step]
        job.phase = "running"
        self.action_running = True
        timeout = job.action_timeout if job.action_timeout is not None else self.timings.action
        out.append(self._progress(job, "started", now))
        out.append(StartAction(step["name"], tuple(step.get("args", ())), timeout))
        return out

    def _progress(self, job: Job, event: str, now: float, reason: str | None = None) -> Publish:
        self.stats["sent"] += 1
        fields = {"robot": self.name, "key": job.key, "epoch": job.epoch, "step": job.step,
                  "event": event, "time": now}
        if reason is not None:
            fields["reason"] = reason[:2000]
        return Publish(P.REPORTS, P.encode("tdl.progress", **fields))

    # ---------------------------------------------------------------- heartbeat
    def _beat_body(self, now: float) -> dict:
        job = self.job
        return P.message(
            "tdl.robot", robot=self.name, package=self.package, node=self.node_name,
            state="busy" if self.state == "idle" and (job is not None or self.action_running) else self.state,
            role="leader" if self.leader is not None else "member",
            term=self.leader.term if self.leader is not None else self.term,
            # the leader's allocation library: "loading" until the first auction can close; a
            # member's: its preload ahead of a failover, or None
            allocator=(self.library_preload() if self.leader is None
                       else "ready" if self.library_ready() else "loading"),
            error=self.error,
            actions=[{"name": n, "parameters": list(p)} for n, p in self.actions.items()],
            position=None if self.position is None else {"lat": self.position[0], "lng": self.position[1]},
            pose=self.pose, published_data=self.published,
            assignment=None if job is None else {"key": job.key, "epoch": job.epoch, "done": job.step,
                                                  "phase": job.phase},
            finished=self.finished, seq=self.seq, stamp=now)

    def _heartbeat(self, now: float) -> Publish:
        self.seq += 1
        self.last_beat = now
        self.stats["sent"] += 1
        body = self._beat_body(now)
        body["incarnation"] = self.incarnation
        return Publish(P.ROBOTS, _json(body))

    def _leader_effects(self, now: float, force: bool = False) -> list:
        out = []
        if self.leader is None:
            return out
        for topic, text in self.leader.drain(now, force):
            self.stats["sent"] += 1
            out.append(Publish(topic, text))
        for level, text in self.leader.drain_logs():
            out.append(Log(level, text))
        return out


def _neg(name: str) -> tuple:
    """Order names so that the smaller name compares greater (ties of terms go to it)."""
    return tuple(-ord(c) for c in name)


def _json(body: dict) -> str:
    import json

    return json.dumps(body, separators=(",", ":"))
