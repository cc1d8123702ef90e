"""The journal: missions, assignments, action attempts and events in SQLite (stdlib sqlite3).

One file beside the build (BUILD/journal.sqlite), WAL mode, schema versioned by
`PRAGMA user_version` with forward migrations (MIGRATIONS[i] takes version i to i + 1). All writes
go through one queue and one writer thread, each batch in one `BEGIN IMMEDIATE` transaction, so
the server's event loop never waits on the disk; reads open their own connection. Events are keyed
by their tag (UNIQUE): writing an event twice keeps one. Retention: `prune()` keeps the newest
`keep` missions and their rows.
"""

from __future__ import annotations

import json
import queue
import sqlite3
import threading
import time
from pathlib import Path

MIGRATIONS = [
    # 0 -> 1
    """
    CREATE TABLE missions (
        id TEXT PRIMARY KEY, submitted_at REAL, updated_at REAL, status TEXT, source TEXT,
        composites INTEGER, submit TEXT, state TEXT);
    CREATE TABLE events (
        seq INTEGER PRIMARY KEY AUTOINCREMENT, at REAL NOT NULL, mission TEXT, kind TEXT NOT NULL,
        tag TEXT UNIQUE, text TEXT NOT NULL, data TEXT);
    CREATE TABLE attempts (
        mission TEXT, composite TEXT, task TEXT, epoch INTEGER, robot TEXT, cost REAL,
        outcome TEXT, reason TEXT, awarded REAL, ended REAL,
        PRIMARY KEY (mission, composite, task, epoch));
    """,
    # 1 -> 2: events are read per mission (history, recovery)
    """
    CREATE INDEX events_by_mission ON events (mission, seq);
    CREATE INDEX missions_by_time ON missions (submitted_at);
    """,
]
VERSION = len(MIGRATIONS)


class JournalError(Exception):
    """The journal file cannot be used (newer schema, not a database); the text says why."""


def connect(path: Path, readonly: bool = False) -> sqlite3.Connection:
    if readonly:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5.0)
    else:
        db = sqlite3.connect(path, timeout=10.0, isolation_level=None, check_same_thread=False)
    db.row_factory = sqlite3.Row
    return db


def migrate(db: sqlite3.Connection) -> int:
    """Bring the schema to VERSION; returns the version found."""
    try:
        found = db.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as e:
        raise JournalError(f"not a journal: {e}") from None
    if found > VERSION:
        raise JournalError(f"the journal has schema version {found}, newer than this tdl ({VERSION})")
    for v in range(found, VERSION):
        db.execute("BEGIN IMMEDIATE")
        for stmt in [s.strip() for s in MIGRATIONS[v].split(";") if s.strip()]:
            db.execute(stmt)
        db.execute(f"PRAGMA user_version = {v + 1}")
        db.execute("COMMIT")
    return found


class Journal:
    def __init__(self, path: Path, keep: int = 1000) -> None:
        self.path = Path(path)
        self.db = connect(self.path)
        try:
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.found_version = migrate(self.db)
        except sqlite3.DatabaseError as e:
            raise JournalError(f"{self.path}: not a journal: {e}") from None
        except JournalError as e:
            raise JournalError(f"{self.path}: {e}") from None
        self.keep = keep
        self.q: queue.Queue = queue.Queue()
        self.written = 0
        self.failed: str | None = None
        self._idle = threading.Event()
        self._idle.set()
        self.thread = threading.Thread(target=self._writer, name="tdl-journal", daemon=True)
        self.thread.start()

    # ------------------------------------------------------------- writing (queued)
    def _writer(self) -> None:
        while True:
            batch = [self.q.get()]
            while True:  # everything queued meanwhile goes into the same transaction
                try:
                    batch.append(self.q.get_nowait())
                except queue.Empty:
                    break
            stop = any(b is None for b in batch)
            ops = [b for b in batch if b is not None]
            if ops:
                try:
                    self.db.execute("BEGIN IMMEDIATE")
                    for op in ops:
                        op(self.db)
                    self.db.execute("COMMIT")
                    self.written += len(ops)
                except sqlite3.Error as e:
                    self.failed = str(e)
                    try:
                        self.db.execute("ROLLBACK")
                    except sqlite3.Error:
                        pass
            if self.q.empty():
                self._idle.set()
            if stop:
                return

    def _put(self, op) -> None:
        self._idle.clear()
        self.q.put(op)

    def events(self, events: list[dict], at: float | None = None) -> None:
        at = time.time() if at is None else at
        rows = [(e.get("at", at), e.get("mission"), e["kind"], e.get("tag"), e["text"],
                 json.dumps({k: v for k, v in e.items() if k not in ("tag", "kind", "mission", "text", "at", "seq")}))
                for e in events]

        def op(db):
            db.executemany("INSERT OR IGNORE INTO events (at, mission, kind, tag, text, data) VALUES (?,?,?,?,?,?)", rows)
        if rows:
            self._put(op)

    def submitted(self, mid: str, msg: dict, source: str, at: float | None = None) -> None:
        at = time.time() if at is None else at
        text = json.dumps(msg)

        def op(db):
            db.execute("INSERT INTO missions (id, submitted_at, updated_at, status, source, composites, submit) "
                       "VALUES (?,?,?,?,?,?,?) ON CONFLICT(id) DO UPDATE SET submit=excluded.submit, "
                       "source=excluded.source", (mid, at, at, "submitted", source, len(msg.get("composite_tasks", ())), text))
        self._put(op)

    def mission_state(self, m: dict, at: float | None = None) -> None:
        """The mission as the ledger has it now (its status, its attempts)."""
        at = time.time() if at is None else at
        text = json.dumps(m)
        rows = []
        for c in m["composites"]:
            for t in c["tasks"]:
                for a in t["attempts"]:
                    rows.append((m["id"], c["id"], t["name"], a["epoch"], a["robot"], a.get("cost"), a.get("outcome"),
                                 a.get("reason"), a.get("awarded"), a.get("end")))

        def op(db):
            db.execute("INSERT INTO missions (id, submitted_at, updated_at, status, source, composites, state) "
                       "VALUES (?,?,?,?,?,?,?) ON CONFLICT(id) DO UPDATE SET updated_at=excluded.updated_at, "
                       "status=excluded.status, state=excluded.state, composites=excluded.composites",
                       (m["id"], at, at, m["status"], "ros", len(m["composites"]), text))
            db.executemany("INSERT INTO attempts (mission, composite, task, epoch, robot, cost, outcome, reason, awarded, ended) "
                           "VALUES (?,?,?,?,?,?,?,?,?,?) ON CONFLICT DO UPDATE SET outcome=excluded.outcome, "
                           "reason=excluded.reason, ended=excluded.ended", rows)
        self._put(op)

    def prune(self) -> None:
        keep = self.keep

        def op(db):
            old = [r[0] for r in db.execute("SELECT id FROM missions ORDER BY submitted_at DESC LIMIT -1 OFFSET ?", (keep,))]
            for mid in old:
                for table, col in (("events", "mission"), ("attempts", "mission"), ("missions", "id")):
                    db.execute(f"DELETE FROM {table} WHERE {col} = ?", (mid,))
        self._put(op)

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until everything queued is written."""
        return self._idle.wait(timeout)

    def close(self) -> None:
        self.q.put(None)
        self.thread.join(10.0)
        self.db.close()

    # ------------------------------------------------------------- reading (own connection)
    def recover(self, recent: int = 200) -> dict:
        """What a restarted server needs: every event tag, the last state of each mission, recent events."""
        db = connect(self.path)
        try:
            tags = {r[0] for r in db.execute("SELECT tag FROM events WHERE tag IS NOT NULL")}
            missions = {}
            for r in db.execute("SELECT id, state FROM missions WHERE state IS NOT NULL"):
                try:
                    missions[r["id"]] = json.loads(r["state"])
                except ValueError:
                    pass
            events = [event_row(r) for r in db.execute(
                "SELECT * FROM (SELECT * FROM events ORDER BY seq DESC LIMIT ?) ORDER BY seq", (recent,))]
            return {"tags": tags, "missions": missions, "events": events}
        finally:
            db.close()


def event_row(r) -> dict:
    e = {"seq": r["seq"], "at": r["at"], "mission": r["mission"], "kind": r["kind"], "tag": r["tag"], "text": r["text"]}
    try:
        e.update(json.loads(r["data"] or "{}"))
    except ValueError:
        pass
    return e


def history(db: sqlite3.Connection, limit: int = 50) -> list[dict]:
    rows = db.execute("SELECT m.id, m.submitted_at, m.updated_at, m.status, m.source, m.composites, "
                      "(SELECT COUNT(*) FROM events e WHERE e.mission = m.id) AS events, "
                      "(SELECT COUNT(*) FROM attempts a WHERE a.mission = m.id) AS attempts "
                      "FROM missions m ORDER BY m.submitted_at DESC LIMIT ?", (limit,)).fetchall()
    return [dict(r) for r in rows]


def mission_detail(db: sqlite3.Connection, mid: str) -> dict | None:
    row = db.execute("SELECT * FROM missions WHERE id = ?", (mid,)).fetchone()
    if row is None:
        return None
    out = {k: row[k] for k in ("id", "submitted_at", "updated_at", "status", "source", "composites")}
    out["attempts"] = [dict(r) for r in db.execute(
        "SELECT composite, task, epoch, robot, cost, outcome, reason, awarded, ended FROM attempts "
        "WHERE mission = ? ORDER BY awarded, epoch", (mid,))]
    out["events"] = [event_row(r) for r in db.execute("SELECT * FROM events WHERE mission = ? ORDER BY seq", (mid,))]
    return out
