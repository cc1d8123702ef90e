"""The live view of the team: robots from their heartbeats, missions from the replicated ledger,
and the events that the ledger's changes imply. Pure: messages and times in, views and events out.

An event has a `tag` that names it uniquely (the award of an epoch, the start of a step of an
epoch, a composite task reaching a status, ...). Events are derived by comparing each new ledger
with the tags already seen, so the same ledger seen twice — or a server restarted with its
journal's tags — yields every event exactly once, and a change that happened while no server was
watching still yields its events when the (latched) ledger arrives.
"""

from __future__ import annotations

TERMINAL = ("completed", "failed", "cancelled")
OFFLINE_AFTER = 5.0  # seconds without a heartbeat before a robot is shown offline


def mission_events(m: dict, seen: set[str]) -> list[dict]:
    """The events of mission `m` whose tags are not in `seen` (which gains them only if the whole
    mission could be read: a malformed one raises and marks nothing seen)."""
    out: list[dict] = []
    new: set[str] = set()

    def emit(tag: str, kind: str, text: str, **data) -> None:
        if tag not in seen and tag not in new:
            new.add(tag)
            out.append({"tag": tag, "kind": kind, "mission": m["id"], "text": text, **data})

    emit(f"{m['id']}:submitted", "mission", f"mission {m['id']} accepted ({len(m['composites'])} composite task(s))",
         status="running")
    for c in m["composites"]:
        for t in c["tasks"]:
            key = f"{m['id']}/{c['id']}/{t['name']}"
            for a in t["attempts"]:
                ep = a["epoch"]
                emit(f"{key}:{ep}:award", "assigned", f"{c['id']}/{t['name']} -> {a['robot']} (cost {a.get('cost') or 0:.1f} m)",
                     composite=c["id"], task=t["name"], robot=a["robot"], cost=a.get("cost"), epoch=ep)
                for s in a.get("steps", ()):
                    emit(f"{key}:{ep}:{s['step']}:start", "started",
                         f"{a['robot']} started {s['name']} ({c['id']}/{t['name']} step {s['step'] + 1})",
                         composite=c["id"], task=t["name"], robot=a["robot"], step=s["step"], action=s["name"], epoch=ep)
                    if s.get("end") is not None:
                        why = f": {s['reason']}" if s.get("reason") else ""
                        emit(f"{key}:{ep}:{s['step']}:end", "ended",
                             f"{a['robot']} {s['outcome']} {s['name']} ({c['id']}/{t['name']} step {s['step'] + 1}){why}",
                             composite=c["id"], task=t["name"], robot=a["robot"], step=s["step"], action=s["name"],
                             outcome=s["outcome"], reason=s.get("reason"), epoch=ep)
                if a["outcome"] not in (None, "completed"):
                    emit(f"{key}:{ep}:realloc", "reallocating",
                         f"re-allocating {c['id']}/{t['name']}: {a['outcome']} on {a['robot']} ({a.get('reason')})",
                         composite=c["id"], task=t["name"], robot=a["robot"], outcome=a["outcome"],
                         reason=a.get("reason"), epoch=ep)
        if c["status"] in TERMINAL or c["status"] == "unallocatable":
            why = f" ({c['reason']}: {c['detail']})" if c.get("reason") else ""
            emit(f"{m['id']}/{c['id']}:{c['status']}:{c.get('reason')}", "composite", f"{c['id']} {c['name']}: {c['status']}{why}",
                 composite=c["id"], status=c["status"], reason=c.get("reason"), detail=c.get("detail"))
    if m["status"] != "running":
        emit(f"{m['id']}:{m['status']}", "mission", f"mission {m['id']}: {m['status']}", status=m["status"])
    seen |= new
    return out


def mission_view(m: dict) -> dict:
    """What the app shows of a mission: statuses per composite task, sub-task and step."""
    comps = []
    for c in m["composites"]:
        tasks = []
        for t in c["tasks"]:
            cur = t["attempts"][-1] if t["attempts"] else None
            steps = []
            for i, st in enumerate(t["steps"]):
                rec = None
                if cur is not None:
                    rec = next((s for s in cur.get("steps", ()) if s["step"] == i), None)
                state = "pending"
                if rec is not None:
                    state = "running" if rec.get("end") is None else rec["outcome"]
                elif i < t.get("done", 0):
                    state = "completed"
                steps.append({"name": st["name"], "id": st.get("id"), "state": state})
            tasks.append({"name": t["name"], "status": t["status"], "robot": t["robot"],
                          "cost": None if cur is None else cur.get("cost"), "attempts": len(t["attempts"]),
                          "done": t.get("done", 0), "steps": steps})
        comps.append({"id": c["id"], "name": c["name"], "status": c["status"], "lat": c.get("lat"),
                      "lng": c.get("lng"), "reason": c.get("reason"), "detail": c.get("detail"), "tasks": tasks})
    return {"id": m["id"], "status": m["status"], "submitted": m.get("submitted"), "composites": comps}


class Live:
    """Robots and missions as last heard, and the events their changes imply."""

    def __init__(self, seen: set[str] | None = None, kinds: dict[str, str] | None = None) -> None:
        self.ledger: dict | None = None
        self.robots: dict[str, dict] = {}  # name -> {"hb", "seen", "online"}
        self.seen: set[str] = set(seen or ())
        self.kinds = dict(kinds or {})

    # --------------------------------------------------------------- input
    def on_ledger(self, msg: dict) -> tuple[list[dict], list[str]]:
        """A tdl.state message -> (new events, ids of missions that changed). Older ledgers are ignored."""
        old = self.ledger
        if old is not None and (msg["term"], msg["seq"]) <= (old["term"], old["seq"]):
            return [], []
        self.ledger = msg
        events, changed = [], []
        for mid, m in msg["missions"].items():
            if not isinstance(m, dict) or not isinstance(m.get("composites"), list):
                continue
            if old is None or old["missions"].get(mid) != m:
                changed.append(mid)
                events += mission_events(m, self.seen)
        return events, changed

    def on_robot(self, msg: dict, now: float) -> list[dict]:
        """A tdl.robot heartbeat -> events (a robot came online or changed state)."""
        name = msg["robot"]
        prev = self.robots.get(name)
        if prev is not None and msg["seq"] < prev["hb"]["seq"] and msg["stamp"] <= prev["hb"]["stamp"]:
            return []  # an older beat (a restarted robot starts at seq 0 with a newer stamp)
        self.robots[name] = {"hb": msg, "seen": now, "online": True}
        events = []
        if prev is None or not prev["online"]:
            events.append({"tag": None, "kind": "robot", "robot": name, "text": f"{name} online ({msg['state']})"})
        elif prev["hb"]["state"] != msg["state"] and "error" in (msg["state"], prev["hb"]["state"]):
            events.append({"tag": None, "kind": "robot", "robot": name,
                           "text": f"{name} {msg['state']}" + (f": {msg.get('error')}" if msg.get("error") else "")})
        return events

    def tick(self, now: float) -> list[dict]:
        """Robots silent for OFFLINE_AFTER seconds go offline (an event each)."""
        events = []
        for name, r in self.robots.items():
            if r["online"] and now - r["seen"] > OFFLINE_AFTER:
                r["online"] = False
                events.append({"tag": None, "kind": "robot", "robot": name,
                               "text": f"{name} offline (no heartbeat for {now - r['seen']:.0f} s)"})
        return events

    # --------------------------------------------------------------- views
    def robot_view(self, name: str, now: float) -> dict:
        r = self.robots[name]
        hb = r["hb"]
        job = hb.get("assignment")
        return {"name": name, "kind": self.kinds.get(name), "state": hb["state"] if r["online"] else "offline",
                "role": hb.get("role"), "term": hb.get("term"), "position": hb.get("position"), "pose": hb.get("pose"),
                "assignment": job, "error": hb.get("error"), "age": round(now - r["seen"], 2),
                "seq": hb["seq"], "stamp": hb["stamp"],
                "actions": [a["name"] for a in hb.get("actions") or ()]}

    def robots_view(self, now: float) -> list[dict]:
        return [self.robot_view(n, now) for n in sorted(self.robots)]

    def missions_view(self) -> list[dict]:
        if self.ledger is None:
            return []
        return [mission_view(m) for m in self.ledger["missions"].values()
                if isinstance(m, dict) and isinstance(m.get("composites"), list)]

    def mission(self, mid: str) -> dict | None:
        return None if self.ledger is None else self.ledger["missions"].get(mid)

    def leader(self) -> dict:
        led = self.ledger
        return {"leader": None if led is None else led["leader"], "term": None if led is None else led["term"]}
