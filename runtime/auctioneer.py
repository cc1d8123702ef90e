"""The auctioneer: the mission ledger, auctions, awards, progress, sync, faults. Pure.

The robot elected leader runs one `Auctioneer` for its term. Its whole state is the ledger — a
JSON-ready dict published (reliable, transient-local) on /tdl/mission_state after every change —
plus the auction in flight. A new leader starts from the latest ledger it saw and from the robots'
heartbeats (which carry each robot's assignment and progress), so a failover loses nothing and
runs nothing twice.

Ledger: {"term", "seq", "leader", "epoch", "missions": {id: mission}} with
  mission   {"id", "status", "submitted", "action_timeout", "composites": [composite]}
  composite {"id", "name", "values", "lat", "lng", "timeout", "deadline", "status", "reason",
             "detail", "done_ids", "sync": {N: group}, "tasks": [task]}
  task      {"name", "steps", "status", "robot", "epoch", "done", "excluded", "attempts",
             "award_deadline"}
  group     {"members", "ready": {task: epoch}, "released": bool, "released_epoch": {task: epoch},
             "release_time"}
Statuses: mission running | completed | failed | cancelled; composite queued | running | completed
| failed | unallocatable | cancelled; task pending | awarded | running | completed | failed |
cancelled. Every award gets a new epoch (ledger["epoch"] is the last one issued), unique across
terms (term * EPOCHS_PER_TERM + n): progress of any other epoch is stale and ignored, and a robot
fences itself off a task whose epoch is not its own. When two leaders meet (a network partition
healed), the one of the higher term merges the other's ledger: per task the higher epoch wins,
completed ids are united, finished composite tasks stay finished.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable

from . import protocol as P

TERMINAL_COMPOSITE = ("completed", "failed", "cancelled")
EPOCHS_PER_TERM = 1_000_000
TASK_RANK = {"pending": 0, "awarded": 1, "running": 2, "failed": 3, "cancelled": 4, "completed": 5}


class Auctioneer:
    def __init__(self, name: str, term: int, timings, method: str, ledger: dict | None, now: float) -> None:
        self.name = name
        self.term = term
        self.t = timings
        self.method = method
        if ledger is not None:
            self.ledger = copy.deepcopy({k: ledger[k] for k in ("epoch", "missions", "seq")})
        else:
            self.ledger = {"epoch": 0, "missions": {}, "seq": 0}
        self.ledger.update(term=term, leader=name)
        self.ledger["epoch"] = max(self.ledger["epoch"], term * EPOCHS_PER_TERM)
        self.auction_seq = 0
        self.library_ready: Callable[[], bool] = lambda: True  # see Agent.library_ready
        self.auction: dict | None = None  # {"id", "items", "deadline", "bids": {robot: costs}, "invited"}
        self.outbox: list[tuple[str, str]] = []
        self.logs: list[tuple[str, str]] = []
        self.dirty = True
        self.state_at = -math.inf
        self.started = now
        self.merged_at = -math.inf  # robots of a merged ledger get `lost` seconds to be heard
        self.stats = {"auctions": 0, "awards": 0, "reallocations": 0}
        # what the previous leader had awarded but not seen acknowledged gets a fresh deadline
        for _, _, t in self._tasks():
            if t["status"] == "awarded":
                t["award_deadline"] = now + self.t.ack + self.t.lost

    # ---------------------------------------------------------------- outputs
    STATE_INTERVAL = 0.03
    """The ledger is published at most this often (bursts of acks and progress coalesce into one
    state message); a change waits at most this long plus one tick."""

    def drain(self, now: float, force: bool = False) -> list[tuple[str, str]]:
        if self.dirty and (force or now - self.state_at >= self.STATE_INTERVAL):
            self.ledger["seq"] += 1
            self.outbox.append((P.STATE, P.encode("tdl.state", **self.ledger)))
            self.dirty = False
            self.state_at = now
        out, self.outbox = self.outbox, []
        return out

    def drain_logs(self) -> list[tuple[str, str]]:
        out, self.logs = self.logs, []
        return out

    def _log(self, level: str, text: str) -> None:
        self.logs.append((level, text))

    # ---------------------------------------------------------------- traversal
    def _tasks(self):
        for m in self.ledger["missions"].values():
            for c in m["composites"]:
                for t in c["tasks"]:
                    yield m, c, t

    def _find(self, key: str):
        mission, composite, task = key.split("/", 2)
        m = self.ledger["missions"].get(mission)
        if m is None:
            return None
        for c in m["composites"]:
            if c["id"] == composite:
                for t in c["tasks"]:
                    if t["name"] == task:
                        return m, c, t
        return None

    # ---------------------------------------------------------------- inputs
    def handle(self, msg: dict, now: float, live: dict) -> None:
        s = msg["schema"]
        if s == "tdl.submit":
            self._submit(msg, now)
        elif s == "tdl.cancel":
            self._cancel(msg, now)
        elif s == "tdl.bid":
            a = self.auction
            if a is not None and msg["term"] == self.term and msg["auction"] == a["id"]:
                a["bids"][msg["robot"]] = msg["costs"]
                if set(a["invited"]) <= set(a["bids"]):
                    self._close(now, live)
        elif s == "tdl.ack":
            self._ack(msg, now)
        elif s == "tdl.progress":
            self._progress(msg, now)
        elif s == "tdl.robot":
            self._reconcile(msg, now)
        self._advance(now, live)

    def tick(self, now: float, live: dict) -> None:
        self._faults(now, live)
        a = self.auction
        if a is not None and now >= a["deadline"]:
            self._close(now, live)
        self._advance(now, live)

    # ---------------------------------------------------------------- missions
    def _submit(self, msg: dict, now: float) -> None:
        mid = msg["mission"]
        if mid in self.ledger["missions"]:
            return  # already adopted (a repeated or latched submit)
        composites = []
        for e in msg["composite_tasks"]:
            d = msg["definitions"][e["name"]]
            values = entry_values(e)
            lat, lng = values.get("lat"), values.get("lng")
            lat = float(lat) if _is_num(lat) else None
            lng = float(lng) if _is_num(lng) else None
            tasks, sync = [], {}
            for td in d["tasks"]:
                steps = []
                for j, a in enumerate(td["actions"]):
                    args = [values[p] for p in a.get("positional", ())] + list(a.get("args", ()))
                    step = {"name": a["name"], "args": args}
                    if a.get("id"):
                        step["id"] = a["id"]
                    if a.get("after"):
                        step["after"] = list(a["after"])
                    if a.get("sync") is not None:
                        step["sync"] = a["sync"]
                        g = sync.setdefault(str(a["sync"]), {"members": [], "ready": {}, "released": False,
                                                             "released_epoch": {}, "release_time": None})
                        if td["name"] not in g["members"]:
                            g["members"].append(td["name"])
                    steps.append(step)
                tasks.append({"name": td["name"], "steps": steps, "status": "pending", "robot": None,
                              "epoch": None, "done": 0, "excluded": [], "attempts": [],
                              "award_deadline": None})
            timeout = e.get("timeout")
            composites.append({
                "id": e["id"], "name": e["name"], "values": values, "lat": lat, "lng": lng,
                "timeout": timeout, "deadline": None if timeout is None else now + timeout,
                "status": "queued", "reason": None, "detail": None, "done_ids": [], "sync": sync,
                "tasks": tasks, "submitted": now, "finished": None})
        self.ledger["missions"][mid] = {"id": mid, "status": "running", "submitted": now, "finished": None,
                                        "action_timeout": msg.get("action_timeout"), "composites": composites}
        self._log("info", f"mission {mid}: {len(composites)} composite task(s) queued")
        self.dirty = True

    def _cancel(self, msg: dict, now: float) -> None:
        m = self.ledger["missions"].get(msg["mission"])
        if m is None:
            return
        for c in m["composites"]:
            if msg.get("composite") not in (None, c["id"]) or c["status"] in TERMINAL_COMPOSITE:
                continue
            self._end_composite(c, "cancelled", "cancelled", "cancelled by the user", now)
        self._update_mission(m, now)
        self.dirty = True

    def _end_composite(self, c: dict, status: str, reason: str | None, detail: str | None, now: float) -> None:
        c["status"], c["reason"], c["detail"], c["finished"] = status, reason, detail, now
        for t in c["tasks"]:
            if t["status"] not in ("completed", "failed", "cancelled"):
                if t["status"] in ("awarded", "running") and t["attempts"]:
                    att = t["attempts"][-1]
                    if att["end"] is None:
                        att["end"], att["outcome"] = now, status
                t["status"] = "cancelled" if status == "cancelled" else "failed"

    def _update_mission(self, m: dict, now: float) -> None:
        if m["status"] != "running":
            return
        statuses = [c["status"] for c in m["composites"]]
        if all(s in TERMINAL_COMPOSITE for s in statuses):  # unallocatable ones may still be served
            if all(s == "completed" for s in statuses):
                m["status"] = "completed"
            elif all(s == "cancelled" for s in statuses):
                m["status"] = "cancelled"
            else:
                m["status"] = "failed"
            m["finished"] = now
            self._log("info", f"mission {m['id']}: {m['status']}")

    # ---------------------------------------------------------------- awards and progress
    def _ack(self, msg: dict, now: float) -> None:
        found = self._find(msg["key"])
        if found is None:
            return
        m, c, t = found
        if t["epoch"] != msg["epoch"] or t["robot"] != msg["robot"] or t["status"] != "awarded":
            return
        if msg["accept"]:
            t["status"] = "running"
            t["award_deadline"] = None
        else:
            self._retry(c, t, now, "declined", f"robot {msg['robot']} declined the award", exclude=False)
        self.dirty = True

    def _progress(self, msg: dict, now: float) -> None:
        found = self._find(msg["key"])
        if found is None:
            return
        m, c, t = found
        if t["epoch"] != msg["epoch"] or t["robot"] != msg["robot"] or t["status"] not in ("awarded", "running"):
            return  # stale: another epoch, or the task has moved on
        t["status"] = "running"
        t["award_deadline"] = None
        step = msg["step"]
        if step >= len(t["steps"]):
            return
        ev = msg["event"]
        att = t["attempts"][-1] if t["attempts"] else None
        if ev == "started":
            if att is not None:
                att.setdefault("steps", []).append({"step": step, "name": t["steps"][step]["name"],
                                                    "start": msg["time"], "end": None, "outcome": None})
        elif ev == "ready":
            g = c["sync"].get(str(t["steps"][step].get("sync")))
            if g is not None:
                g["ready"][t["name"]] = t["epoch"]
                if g["released"]:
                    g["released_epoch"][t["name"]] = t["epoch"]
                elif all(g["ready"].get(n) == _epoch_of(c, n) for n in g["members"]):
                    g["released"] = True
                    g["released_epoch"] = dict(g["ready"])
                    g["release_time"] = now
        elif ev == "completed":
            self._step_done(c, t, step, msg["time"], "completed")
            t["done"] = max(t["done"], step + 1)
            sid = t["steps"][step].get("id")
            if sid and sid not in c["done_ids"]:
                c["done_ids"].append(sid)
            if t["done"] >= len(t["steps"]):
                self._task_completed(m, c, t, now)
        elif ev == "failed":
            self._step_done(c, t, step, msg["time"], "failed", msg.get("reason"))
            self._retry(c, t, now, "failed", msg.get("reason") or "failed", exclude=True)
        self.dirty = True

    @staticmethod
    def _step_done(c: dict, t: dict, step: int, when: float, outcome: str, reason: str | None = None) -> None:
        att = t["attempts"][-1] if t["attempts"] else None
        if att is None:
            return
        for s in reversed(att.get("steps", [])):
            if s["step"] == step and s["end"] is None:
                s["end"], s["outcome"] = when, outcome
                if reason:
                    s["reason"] = reason
                return

    @staticmethod
    def _close_steps(t: dict, now: float, outcome: str) -> None:
        """Steps still open when their attempt ends (their own report may come later, or never:
        a heartbeat told the end first) end with it."""
        if t["attempts"]:
            for s in t["attempts"][-1].get("steps", ()):
                if s["end"] is None:
                    s["end"], s["outcome"] = now, outcome

    def _task_completed(self, m: dict, c: dict, t: dict, now: float) -> None:
        t["status"] = "completed"
        self._close_steps(t, now, "completed")
        if t["attempts"]:
            t["attempts"][-1].update(end=now, outcome="completed")
        if all(x["status"] == "completed" for x in c["tasks"]):
            c["status"], c["finished"], c["reason"], c["detail"] = "completed", now, None, None
            self._log("info", f"{m['id']}/{c['id']} ({c['name']}): completed")
        self._update_mission(m, now)

    def _retry(self, c: dict, t: dict, now: float, outcome: str, reason: str, exclude: bool) -> None:
        """The attempt of `t` ended without completing it: re-auction it (excluding the robot if it
        failed the task), or fail the composite task once the attempts are used up."""
        robot = t["robot"]
        self._close_steps(t, now, outcome)
        if t["attempts"]:
            att = t["attempts"][-1]
            if att["end"] is None:
                att.update(end=now, outcome=outcome, reason=reason)
        if exclude and robot and robot not in t["excluded"]:
            t["excluded"].append(robot)
        t["status"], t["robot"], t["award_deadline"] = "pending", None, None
        self.stats["reallocations"] += 1
        self._log("warn", f"{self._key_of(c, t)}: {outcome} on {robot} ({reason}); re-allocating")
        failures = sum(1 for a in t["attempts"] if a["outcome"] == "failed")
        if failures >= self.t.max_attempts:
            self._end_composite(c, "failed", "attempts_exhausted",
                                f"sub-task {t['name']!r} failed {failures} times; last: {reason}", now)
            for m in self.ledger["missions"].values():
                if c in m["composites"]:
                    self._update_mission(m, now)

    def _key_of(self, c: dict, t: dict) -> str:
        for m in self.ledger["missions"].values():
            if c in m["composites"]:
                return P.task_key(m["id"], c["id"], t["name"])
        return f"?/{c['id']}/{t['name']}"

    def _reconcile(self, hb: dict, now: float) -> None:
        """A robot's heartbeat tells what it runs and what it finished: progress whose messages
        were lost with the previous leader is recovered from it."""
        name = hb["robot"]
        for f in hb.get("finished") or ():
            found = self._find(f["key"])
            if found is None:
                continue
            m, c, t = found
            if t["epoch"] == f["epoch"] and t["robot"] == name and t["status"] in ("awarded", "running"):
                if f["outcome"] == "completed":
                    for j, st in enumerate(t["steps"]):
                        if st.get("id") and st["id"] not in c["done_ids"]:
                            c["done_ids"].append(st["id"])
                    t["done"] = len(t["steps"])
                    self._task_completed(m, c, t, now)
                else:
                    self._retry(c, t, now, "failed", f.get("reason") or "failed", exclude=True)
                self.dirty = True
        job = hb.get("assignment")
        if job is None:
            return
        found = self._find(job["key"])
        if found is None:
            return
        m, c, t = found
        if self._orphan(c, t, job, now, name):
            return
        if t["epoch"] == job["epoch"] and t["robot"] == name and t["status"] in ("awarded", "running"):
            if t["status"] == "awarded":
                t["status"], t["award_deadline"] = "running", None
                self.dirty = True
            if job["done"] > t["done"]:
                for st in t["steps"][t["done"]:job["done"]]:
                    if st.get("id") and st["id"] not in c["done_ids"]:
                        c["done_ids"].append(st["id"])
                t["done"] = job["done"]
                self.dirty = True

    def merge(self, other: dict, now: float) -> None:
        """Fold the ledger of another (older-term) leader into this one."""
        self.ledger["epoch"] = max(self.ledger["epoch"], other.get("epoch", 0))
        for mid, om in other["missions"].items():
            mine = self.ledger["missions"].get(mid)
            if mine is None:
                self.ledger["missions"][mid] = copy.deepcopy(om)
                self.dirty = True
                continue
            by_id = {c["id"]: c for c in mine["composites"]}
            for oc in om["composites"]:
                c = by_id.get(oc["id"])
                if c is None:
                    continue
                for x in oc["done_ids"]:
                    if x not in c["done_ids"]:
                        c["done_ids"].append(x)
                tasks = {t["name"]: t for t in c["tasks"]}
                for ot in oc["tasks"]:
                    t = tasks.get(ot["name"])
                    if t is None:
                        continue
                    newer = (ot["epoch"] or 0, TASK_RANK[ot["status"]]) > (t["epoch"] or 0, TASK_RANK[t["status"]])
                    if newer:
                        t.clear()
                        t.update(copy.deepcopy(ot))
                if oc["status"] in TERMINAL_COMPOSITE and c["status"] not in TERMINAL_COMPOSITE:
                    c.update(status=oc["status"], reason=oc["reason"], detail=oc["detail"], finished=oc["finished"])
                elif all(t["status"] == "completed" for t in c["tasks"]) and c["status"] != "completed":
                    c.update(status="completed", reason=None, detail=None, finished=now)
                elif c["status"] in ("queued", "unallocatable") and any(t["status"] != "pending" for t in c["tasks"]):
                    c["status"] = "running"
            self._update_mission(mine, now)
        self.merged_at = now
        self._log("warn", f"merged the ledger of {other['leader']} (term {other['term']})")
        self.dirty = True

    def _orphan(self, c: dict, t: dict, job: dict, now: float, name: str) -> bool:
        """A robot runs an award of an earlier term that this ledger never saw (the old leader died
        before publishing it): adopt it rather than run the sub-task twice."""
        if t["status"] != "pending" or c["status"] in TERMINAL_COMPOSITE:
            return False
        if job["epoch"] // EPOCHS_PER_TERM >= self.term or job["epoch"] <= max(
                (a["epoch"] for a in t["attempts"]), default=0):
            return False  # not from an earlier term, or older than what this ledger knows
        t.update(status="running", robot=name, epoch=job["epoch"], done=job["done"], award_deadline=None)
        t["attempts"].append({"robot": name, "epoch": job["epoch"], "cost": None, "awarded": now, "start": now,
                              "end": None, "outcome": None, "reason": "adopted from the robot's heartbeat",
                              "steps": []})
        for st in t["steps"][:job["done"]]:
            if st.get("id") and st["id"] not in c["done_ids"]:
                c["done_ids"].append(st["id"])
        if c["status"] in ("queued", "unallocatable"):
            c["status"], c["reason"], c["detail"] = "running", None, None
        self._log("warn", f"adopted {job['key']} (epoch {job['epoch']}) from {name}: its award never reached "
                          f"the ledger before the previous auctioneer died")
        self.dirty = True
        return True

    # ---------------------------------------------------------------- faults
    def _faults(self, now: float, live: dict) -> None:
        for m, c, t in list(self._tasks()):
            if c["status"] in TERMINAL_COMPOSITE:
                continue
            if t["status"] in ("awarded", "running") and t["robot"] not in live and now - self.merged_at > self.t.lost:
                self._retry(c, t, now, "lost", f"robot {t['robot']} lost (no heartbeat for {self.t.lost:g} s)",
                            exclude=False)
                self.dirty = True
            elif t["status"] == "awarded" and t["award_deadline"] is not None and now > t["award_deadline"]:
                self._retry(c, t, now, "unacknowledged", f"robot {t['robot']} did not acknowledge its award",
                            exclude=False)
                self.dirty = True
        for m in self.ledger["missions"].values():
            for c in m["composites"]:
                if c["status"] not in TERMINAL_COMPOSITE and c["deadline"] is not None and now > c["deadline"]:
                    self._end_composite(c, "failed", "timeout", f"not completed within {c['timeout']:g} s", now)
                    self._update_mission(m, now)
                    self.dirty = True

    # ---------------------------------------------------------------- auctions
    def _capable_anywhere(self, t: dict, live: dict, free_only: bool) -> list[str]:
        needs = [(s["name"], len(s.get("args", ()))) for s in t["steps"]]
        out = []
        for name, hb in live.items():
            if name in t["excluded"] or hb["state"] in ("error", "offline", "starting"):
                continue
            if free_only and hb["state"] != "idle":
                continue
            table = {a["name"]: len(a["parameters"]) for a in hb.get("actions") or ()}
            if all(table.get(n) == k for n, k in needs):
                out.append(name)
        return out

    def _pending_work(self, live: dict, now: float) -> list[tuple[dict, dict, list[dict]]]:
        """(mission, composite, tasks to staff) in submission order; marks what nobody can serve."""
        work = []
        for m in self.ledger["missions"].values():
            if m["status"] != "running":
                continue
            for c in m["composites"]:
                if c["status"] in TERMINAL_COMPOSITE:
                    continue
                todo = [t for t in c["tasks"] if t["status"] == "pending"]
                if not todo:
                    continue
                missing = [t for t in todo if not self._capable_anywhere(t, live, free_only=False)]
                if missing and c["status"] == "queued" and now - c["submitted"] < 2 * self.t.heartbeat:
                    continue  # a capable robot's first heartbeat may still be on its way
                if missing:
                    t = missing[0]
                    acts = ", ".join(dict.fromkeys(f"{s['name']}/{len(s.get('args', ()))}" for s in t["steps"]))
                    if c["status"] == "queued" or c["status"] == "unallocatable":
                        if c["status"] != "unallocatable":
                            self._log("warn", f"{m['id']}/{c['id']} ({c['name']}): unallocatable: no live robot "
                                              f"implements every action of {t['name']!r} ({acts})")
                            c["status"], c["reason"] = "unallocatable", "no_capable_robot"
                            c["detail"] = f"no live robot implements every action of sub-task {t['name']!r} ({acts})"
                            self._update_mission(m, now)
                            self.dirty = True
                    elif t["excluded"]:  # every capable robot failed it: give up, saying why
                        self._end_composite(c, "failed", "no_capable_robot_left",
                                            f"sub-task {t['name']!r}: every live robot that implements {acts} "
                                            f"failed it ({', '.join(t['excluded'])})", now)
                        self._update_mission(m, now)
                        self.dirty = True
                    elif c["reason"] != "no_capable_robot":  # its robot was lost: wait for one
                        c["reason"] = "no_capable_robot"
                        c["detail"] = f"sub-task {t['name']!r} waits for a live robot that implements {acts}"
                        self.dirty = True
                    continue
                if c["status"] == "unallocatable":
                    c["status"], c["reason"], c["detail"] = "queued", None, None  # a capable robot joined
                    self.dirty = True
                work.append((m, c, todo))
        return work

    def _advance(self, now: float, live: dict) -> None:
        if self.auction is not None:
            return
        work = self._pending_work(live, now)
        if not work:
            return
        free = sorted(n for n, hb in live.items() if hb["state"] == "idle")
        if not free:
            for m, c, _ in work:
                if c["reason"] != "no_capable_robot_available":
                    c["reason"], c["detail"] = "no_capable_robot_available", "every capable robot is busy"
                    self.dirty = True
            return
        items = []
        for m, c, todo in work:
            for t in todo:
                items.append({"key": P.task_key(m["id"], c["id"], t["name"]),
                              "actions": [[n, k] for n, k in
                                          dict.fromkeys((s["name"], len(s.get("args", ()))) for s in t["steps"])],
                              "lat": c["lat"], "lng": c["lng"], "exclude": list(t["excluded"])})
        self.auction_seq += 1
        self.stats["auctions"] += 1
        self.auction = {"id": self.auction_seq, "items": items, "deadline": now + self.t.bid_window,
                        "bids": {}, "invited": free, "opened": now}
        self.outbox.append((P.AUCTION, P.encode("tdl.call", term=self.term, auction=self.auction_seq,
                                                items=[{k: v for k, v in it.items() if v is not None}
                                                       for it in items])))

    def _close(self, now: float, live: dict) -> None:
        if not self.library_ready():
            return  # the auction stays open (its bids kept) until the library is loaded: next tick
        import numpy as np

        from .allocation import CompositeTask, Robot, SubTask, allocate

        a, self.auction = self.auction, None
        bids = {r: costs for r, costs in a["bids"].items() if r in live and live[r]["state"] == "idle"}
        missing = sorted(set(a["invited"]) - set(a["bids"]))
        self._log("info", f"auction {a['id']}: {len(a['items'])} item(s), bids from {len(a['bids'])} of "
                          f"{len(a['invited'])} invited in {now - a['opened']:.3f} s"
                          + (f" (no bid from {', '.join(missing)})" if missing else ""))
        groups: dict[str, list[dict]] = {}
        for it in a["items"]:
            groups.setdefault(P.composite_key(it["key"]), []).append(it)
        still = []
        for ck, its in groups.items():
            found = self._find(its[0]["key"])
            if found is None or found[1]["status"] in TERMINAL_COMPOSITE:
                continue
            its = [it for it in its if self._find(it["key"])[2]["status"] == "pending"]
            if its:
                still.append((ck, its))
        robots_names = sorted(bids)
        if not still or not robots_names:
            return
        keys = [it["key"] for _, its in still for it in its]
        comps = [CompositeTask(id=ck, name=ck, lat=0.0, lng=0.0,
                               tasks=tuple(SubTask(it["key"], frozenset({"x"})) for it in its))
                 for ck, its in still]
        robots = [Robot(name=r, lat=0.0, lng=0.0, actions=frozenset({"x"})) for r in robots_names]
        cost = np.full((len(robots), len(keys)), np.inf)
        for i, r in enumerate(robots_names):
            for k, key in enumerate(keys):
                v = bids[r].get(key)
                if v is not None:
                    cost[i, k] = float(v)
        alloc = allocate(robots, comps, method=self.method, time_limit=0.2, cost_model=lambda rs, cs: cost)
        pairs = canonical_ties([(a.task, a.robot) for a in alloc.assignments], robots_names, keys, cost)
        for key, robot in pairs:
            bid = float(cost[robots_names.index(robot), keys.index(key)])
            found = self._find(key)
            if found is None:
                continue
            m, c, t = found
            self.ledger["epoch"] += 1
            epoch = self.ledger["epoch"]
            t.update(status="awarded", robot=robot, epoch=epoch, done=0, award_deadline=now + self.t.ack)
            t["attempts"].append({"robot": robot, "epoch": epoch, "cost": bid, "awarded": now,
                                  "start": now, "end": None, "outcome": None, "reason": None, "steps": []})
            if c["status"] in ("queued", "unallocatable"):
                c["status"] = "running"
            c["reason"], c["detail"] = None, None
            self.stats["awards"] += 1
            timeout = self.ledger["missions"][m["id"]].get("action_timeout")
            fields = {"term": self.term, "auction": a["id"], "robot": robot, "key": key, "epoch": epoch,
                      "steps": t["steps"]}
            if timeout is not None:
                fields["action_timeout"] = timeout
            self.outbox.append((P.AUCTION, P.encode("tdl.award", **fields)))
            self._log("info", f"award {key} -> {robot} (cost {bid:.1f}, epoch {epoch})")
        for u in alloc.unassigned:
            for ck, its in still:
                if ck == u.composite_task:
                    f = self._find(its[0]["key"])
                    if f is not None and f[1]["status"] == "queued":
                        f[1]["reason"], f[1]["detail"] = u.reason.value, u.detail
        self.dirty = True


def canonical_ties(pairs: list[tuple[str, str]], robots: list[str], keys: list[str], cost) -> list[tuple[str, str]]:
    """Break ties the same way every time: two sub-tasks whose robots could swap at no extra cost
    (the default costs are per composite task, so the sub-tasks of one always tie) go to the robots
    in name order, in sub-task order. Otherwise bids that differ by a rounding error would decide.
    `pairs`: (key, robot) assignments; `cost[robot index, key index]`."""
    ri = {r: i for i, r in enumerate(robots)}
    ki = {k: i for i, k in enumerate(keys)}
    out = sorted(pairs, key=lambda kr: ki[kr[0]])
    changed = True
    while changed:
        changed = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                (ka, ra), (kb, rb) = out[i], out[j]
                if ra <= rb:
                    continue
                now = cost[ri[ra], ki[ka]] + cost[ri[rb], ki[kb]]
                swapped = cost[ri[rb], ki[ka]] + cost[ri[ra], ki[kb]]
                if swapped <= now + 1e-6 * max(1.0, abs(now)):
                    out[i], out[j] = (ka, rb), (kb, ra)
                    changed = True
    return out


def entry_values(entry: dict) -> dict:
    """The composite task's parameter values of a mission entry: its `values`, with `lat`/`lng`."""
    values = dict(entry.get("values", {}))
    for k in ("lat", "lng"):
        if entry.get(k) is not None:
            values.setdefault(k, entry[k])
    return values


def _is_num(v) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    if isinstance(v, str):
        try:
            return math.isfinite(float(v))
        except ValueError:
            return False
    return False


def _epoch_of(c: dict, task_name: str):
    for t in c["tasks"]:
        if t["name"] == task_name:
            return t["epoch"]
    return None
