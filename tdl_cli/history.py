"""`tdl history [BUILD] [MISSION] [--format text|json|csv] [--limit N]`: past missions from the journal.

Without MISSION: one line (or JSON object, or CSV row) per mission, newest first. With MISSION: its
attempts (who ran which sub-task, the outcome) and its events in order. Reads BUILD/journal.sqlite
(written by `tdl serve`, and so by `tdl sim`) read-only.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("build", metavar="BUILD", nargs="?", default="build", help="the tdl build folder (default: build)")
    p.add_argument("mission", metavar="MISSION", nargs="?", help="show this mission's attempts and events")
    p.add_argument("--format", choices=("text", "json", "csv"), default="text", help="output format (default: text)")
    p.add_argument("--limit", type=int, default=50, metavar="N", help="at most N missions (default 50)")


def _when(t) -> str:
    return "-" if t is None else time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t))


def run(args) -> int:
    import sqlite3

    from tdl_web.journal import JournalError, connect, history, migrate, mission_detail, VERSION

    path = Path(args.build) / "journal.sqlite"
    if not path.exists():
        print(f"tdl history: no journal at {path} (missions are journaled by `tdl serve` and `tdl sim`)",
              file=sys.stderr)
        return 2
    try:
        db = connect(path, readonly=True)
        found = db.execute("PRAGMA user_version").fetchone()[0]
        if found != VERSION:
            db.close()
            db = connect(path)
            migrate(db)
        if args.mission:
            data = mission_detail(db, args.mission)
            if data is None:
                print(f"tdl history: no mission {args.mission!r} in {path}", file=sys.stderr)
                return 2
            rows = None
        else:
            data = None
            rows = history(db, max(1, args.limit))
    except (sqlite3.Error, JournalError) as e:
        print(f"tdl history: {path}: {e}", file=sys.stderr)
        return 2
    out = sys.stdout
    if args.format == "json":
        json.dump(data if rows is None else rows, out, indent=2)
        out.write("\n")
    elif args.format == "csv":
        if rows is None:
            w = csv.writer(out)
            w.writerow(["composite", "task", "epoch", "robot", "cost", "outcome", "reason", "awarded", "ended"])
            for a in data["attempts"]:
                w.writerow([a[k] for k in ("composite", "task", "epoch", "robot", "cost", "outcome", "reason",
                                           "awarded", "ended")])
        else:
            w = csv.writer(out)
            cols = ["id", "submitted_at", "updated_at", "status", "source", "composites", "events", "attempts"]
            w.writerow(cols)
            for r in rows:
                w.writerow([r[k] for k in cols])
    elif rows is None:
        print(f"mission {data['id']}: {data['status']} (submitted {_when(data['submitted_at'])}, "
              f"{data['composites']} composite task(s))")
        for a in data["attempts"]:
            why = f" ({a['reason']})" if a["reason"] else ""
            cost = "-" if a["cost"] is None else f"{a['cost']:.1f}"
            print(f"  {a['composite']}/{a['task']:<16} {a['robot']:<14} cost {cost:>6}  {a['outcome'] or 'running'}{why}")
        for e in data["events"]:
            print(f"  {_when(e['at'])}  {e['text']}")
    else:
        if not rows:
            print("no missions in the journal")
        for r in rows:
            print(f"{_when(r['submitted_at'])}  {r['id']:<28} {r['status']:<10} {r['composites']} composite task(s), "
                  f"{r['attempts']} attempt(s), {r['events']} event(s)")
    return 0
