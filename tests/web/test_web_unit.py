"""The mission server's pure parts: the API schema, rate limit, live events, preview, journal, history."""

from __future__ import annotations

import copy
import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from tdl_web import api
from tdl_web.journal import MIGRATIONS, VERSION, Journal, JournalError, connect, history, mission_detail
from tdl_web.live import Live, mission_events, mission_view
from tdl_web.preview import palette, preview

REPO = Path(__file__).resolve().parents[2]
PLACED = [{"id": "p", "name": "Play_Ball", "lat": 60.0, "lng": 5.0}]


def frame(**m) -> str:
    return json.dumps({"v": 1, **m})


# ------------------------------------------------------------------ api.parse
@pytest.mark.parametrize("text", [
    frame(type="hello", token="x" * 40), frame(type="ping", id=3), frame(type="history", limit=10),
    frame(type="preview", composite_tasks=PLACED), frame(type="cancel", mission="m1", composite="c"),
    frame(type="submit", id="a", composite_tasks=PLACED, mission="m9", action_timeout=5),
    frame(type="mission", mission="m1"),
])
def test_every_message_type_parses(text):
    m = api.parse(text)
    assert m["type"] == json.loads(text)["type"] and m["v"] == 1


@pytest.mark.parametrize("text, code, says", [
    ("{", "not_json", "not JSON"),
    ("[1, 2]", "invalid", "JSON object"),
    (b"\x00\x01", "binary", "binary"),
    ("x" * (api.MAX_FRAME + 1), "too_large", "more than"),
    (frame(type="launch_missiles"), "unknown_type", "unknown message type"),
    (json.dumps({"v": 2, "type": "ping"}), "version", "API version 1"),
    (json.dumps({"type": "ping"}), "version", "API version"),
    (frame(type="ping", extra=1), "invalid", "ping.extra: unknown key"),
    ('{"v": 1, "type": "ping", "type": "submit"}', "invalid", "duplicate key"),
    (frame(type="preview", composite_tasks=[{"name": "P", "lat": 91, "lng": 0}]), "invalid", "lat"),
    ('{"v": 1, "type": "preview", "composite_tasks": [{"name": "P", "lat": NaN, "lng": 0}]}', "invalid", "NaN"),
    (frame(type="preview", composite_tasks=[]), "invalid", "composite_tasks"),
    (frame(type="preview", composite_tasks=PLACED * 201), "invalid", "1 to 200"),
    (frame(type="preview", composite_tasks=[PLACED[0], PLACED[0]]), "invalid", "duplicate id"),
    (frame(type="cancel", mission="a/b"), "invalid", "without '/'"),
    (frame(type="history", limit=True), "invalid", "limit"),
    (frame(type="ping", id=[1]), "invalid", "id:"),
    (frame(type="preview", composite_tasks=[{"name": "P", "lat": 1, "lng": 1, "values": {"x": {"__import__": 1}}}]),
     "invalid", "values.x"),
    ("[" * 5000 + "]" * 5000, "not_json", "not JSON"),
    ('{"v": 1, "type": "preview", "composite_tasks": [{"name": "P", "lat": 1' + "0" * 400 + ', "lng": 1}]}',
     "invalid", "lat"),
])
def test_bad_messages_are_refused_with_their_reason(text, code, says):
    with pytest.raises(api.ApiError) as e:
        api.parse(text)
    assert e.value.code == code
    assert says in e.value.reason


def test_the_id_of_a_refused_message_is_echoed():
    with pytest.raises(api.ApiError) as e:
        api.parse(frame(type="cancel", id=7))
    assert e.value.id == 7


def test_the_rate_limit_allows_bursts_then_refuses_then_refills():
    r = api.RateLimit(rate=10, burst=5)
    assert [r.allow(0.0) for _ in range(7)] == [True] * 5 + [False] * 2
    assert r.refused == 2
    assert r.allow(0.1) and not r.allow(0.1)  # 0.1 s at 10/s refills one
    assert r.allow(10.0) and r.refused == 0


# ------------------------------------------------------------------ live: events from the ledger
def ledger(seq: int, *, step_end: bool = False, status: str = "running") -> dict:
    steps = [{"step": 0, "name": "say", "start": 1.0, "end": 2.0 if step_end else None,
              "outcome": "completed" if step_end else None, "reason": None}]
    task = {"name": "t", "steps": [{"name": "say"}], "status": "completed" if step_end else "running", "robot": "r1",
            "epoch": 5, "done": 1 if step_end else 0,
            "attempts": [{"robot": "r1", "epoch": 5, "cost": 3.0, "awarded": 0.5, "start": 0.5, "end": None,
                          "outcome": None, "reason": None, "steps": steps}]}
    comp = {"id": "c", "name": "C", "status": "completed" if step_end else "running", "reason": None, "detail": None,
            "lat": 1.0, "lng": 2.0, "tasks": [task]}
    return {"schema": "tdl.state", "version": 1, "term": 1, "seq": seq, "leader": "r1", "epoch": 5,
            "missions": {"m": {"id": "m", "status": status, "submitted": 0.0, "composites": [comp]}}}


def test_each_event_comes_once_however_often_the_ledger_is_seen():
    live = Live()
    ev, changed = live.on_ledger(ledger(1))
    assert changed == ["m"]
    assert [e["kind"] for e in ev] == ["mission", "assigned", "started"]
    assert live.on_ledger(ledger(1)) == ([], [])  # the same ledger again
    assert live.on_ledger(ledger(0)) == ([], [])  # an older one
    ev, _ = live.on_ledger(ledger(2, step_end=True, status="completed"))
    assert [e["kind"] for e in ev] == ["ended", "composite", "mission"]
    assert ev[0]["outcome"] == "completed" and ev[-1]["status"] == "completed"


def test_a_restarted_view_with_the_journals_tags_adds_only_what_it_missed():
    first = Live()
    seen = {e["tag"] for e in first.on_ledger(ledger(1))[0]}
    restarted = Live(seen=seen)
    ev, _ = restarted.on_ledger(ledger(7, step_end=True, status="completed"))
    assert [e["kind"] for e in ev] == ["ended", "composite", "mission"]  # what happened while it was down


def test_mission_view_shows_step_states():
    v = mission_view(ledger(1)["missions"]["m"])
    task = v["composites"][0]["tasks"][0]
    assert task["robot"] == "r1" and task["cost"] == 3.0 and task["steps"] == [{"name": "say", "id": None, "state": "running"}]


def test_robots_go_offline_when_silent_and_come_back():
    live = Live(kinds={"r1": "turtlebot"})
    hb = {"robot": "r1", "state": "idle", "seq": 1, "stamp": 1.0, "actions": [{"name": "say", "parameters": []}]}
    assert live.on_robot(hb, now=0.0)[0]["text"] == "r1 online (idle)"
    assert live.tick(3.0) == []
    assert "offline" in live.tick(10.0)[0]["text"]
    assert live.robot_view("r1", 10.0)["state"] == "offline" and live.robot_view("r1", 10.0)["kind"] == "turtlebot"
    assert live.on_robot({**hb, "seq": 2, "stamp": 11.0}, now=11.0)[0]["text"] == "r1 online (idle)"
    assert live.on_robot({**hb, "seq": 1, "stamp": 0.5}, now=12.0) == []  # an older beat
    assert live.robot_view("r1", 12.0)["actions"] == ["say"]


# ------------------------------------------------------------------ preview
DEFS = {"Play_Ball": {"name": "Play_Ball", "parameters": ["lat", "lng"], "tasks": [
    {"name": "defend_goal", "actions": [{"name": "goTo"}, {"name": "moveToGoal"}], "capable_robots": ["tb", "p3"]},
    {"name": "shoot_ball", "actions": [{"name": "goTo"}, {"name": "kickBall"}], "capable_robots": ["p3"]}]}}


def robot(name, lat, actions, state="idle"):
    return {"name": name, "state": state, "position": {"lat": lat, "lng": 5.0}, "actions": actions}


def test_the_preview_gives_each_sub_task_a_capable_robot_with_its_cost():
    team = [robot("tb", 60.0001, ["goTo", "moveToGoal"]), robot("p3", 60.01, ["goTo", "moveToGoal", "kickBall"])]
    r = preview(PLACED, DEFS, team)
    got = {a["task"]: a["robot"] for a in r["assignments"]}
    assert got == {"defend_goal": "tb", "shoot_ball": "p3"}  # the turtlebot cannot kick
    assert r["unassigned"] == [] and all(a["cost"] > 0 for a in r["assignments"])


@pytest.mark.parametrize("team, placed, reason", [
    ([robot("tb", 60.0, ["goTo", "moveToGoal"])], PLACED, "no_capable_robot"),
    ([robot("p3", 60.0, ["goTo", "moveToGoal", "kickBall"])], PLACED, "too_few_robots"),
    ([robot("tb", 60.0, ["goTo", "moveToGoal"]), robot("p3", 60.0, ["goTo", "moveToGoal", "kickBall"], "busy")],
     PLACED, "no_capable_robot_available"),
    ([], PLACED, "no_robot"),
    ([robot("tb", 60.0, ["goTo"])], [{"id": "x", "name": "Nope", "lat": 1.0, "lng": 1.0}], "unknown_task"),
])
def test_the_preview_says_why_a_task_cannot_be_served(team, placed, reason):
    r = preview(placed, DEFS, team)
    assert r["assignments"] == []
    assert [u["reason"] for u in r["unassigned"]] == [reason]
    assert r["unassigned"][0]["detail"]


def test_the_palette_lists_sub_tasks_actions_and_capable_robots():
    p = palette({"composite_tasks": list(DEFS.values())})
    assert p[0]["tasks"][1] == {"name": "shoot_ball", "actions": ["goTo", "kickBall"], "capable_robots": ["p3"]}


# ------------------------------------------------------------------ journal
def test_a_new_journal_has_the_latest_schema_and_wal(tmp_path):
    j = Journal(tmp_path / "j.sqlite")
    j.close()
    db = connect(tmp_path / "j.sqlite")
    assert db.execute("PRAGMA user_version").fetchone()[0] == VERSION
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_an_old_journal_is_migrated_and_keeps_its_rows(tmp_path):
    path = tmp_path / "j.sqlite"
    db = sqlite3.connect(path)
    db.executescript(MIGRATIONS[0] + "; PRAGMA user_version = 1;")
    db.execute("INSERT INTO events (at, mission, kind, tag, text) VALUES (1, 'm', 'mission', 'm:x', 'old')")
    db.commit()
    db.close()
    j = Journal(path)
    assert j.found_version == 1
    assert j.recover()["tags"] == {"m:x"}
    j.close()
    db = connect(path)
    assert db.execute("SELECT name FROM sqlite_master WHERE name = 'events_by_mission'").fetchone() is not None


def test_a_journal_from_a_newer_tdl_or_not_a_journal_is_refused(tmp_path):
    path = tmp_path / "j.sqlite"
    sqlite3.connect(path).execute(f"PRAGMA user_version = {VERSION + 1}")
    with pytest.raises(JournalError, match="newer"):
        Journal(path)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(JournalError, match="not a journal"):
        Journal(junk)


def test_events_are_written_once_per_tag_and_missions_keep_their_attempts(tmp_path):
    j = Journal(tmp_path / "j.sqlite")
    live = Live()
    m = ledger(1)["missions"]["m"]
    j.submitted("m", {"composite_tasks": [{}]}, "web", at=1.0)
    ev, _ = live.on_ledger(ledger(1))
    j.events(ev, at=2.0)
    j.events(ev, at=3.0)  # again: ignored
    j.mission_state(m, at=2.0)
    done = ledger(2, step_end=True, status="completed")
    ev2, _ = live.on_ledger(done)
    j.events(ev2, at=4.0)
    j.mission_state(done["missions"]["m"], at=4.0)
    assert j.flush()
    rec = j.recover()
    j.close()
    assert rec["tags"] == {e["tag"] for e in ev + ev2} and len(rec["events"]) == len(ev + ev2)
    assert rec["missions"]["m"]["status"] == "completed"
    db = connect(tmp_path / "j.sqlite")
    h = history(db)
    assert [(r["id"], r["status"], r["source"], r["events"], r["attempts"]) for r in h] == [("m", "completed", "web", 6, 1)]
    d = mission_detail(db, "m")
    assert d["attempts"][0]["robot"] == "r1" and [e["kind"] for e in d["events"]][-1] == "mission"
    assert mission_detail(db, "nope") is None


def test_prune_keeps_the_newest_missions(tmp_path):
    j = Journal(tmp_path / "j.sqlite", keep=2)
    for i in range(4):
        j.submitted(f"m{i}", {"composite_tasks": []}, "web", at=float(i))
        j.events([{"tag": f"m{i}:e", "kind": "mission", "mission": f"m{i}", "text": "x"}])
    j.prune()
    j.flush()
    j.close()
    db = connect(tmp_path / "j.sqlite")
    assert [r["id"] for r in history(db)] == ["m3", "m2"]
    assert {r[0] for r in db.execute("SELECT mission FROM events")} == {"m2", "m3"}


# ------------------------------------------------------------------ tdl history
def run_history(*args):
    return subprocess.run([sys.executable, "-m", "tdl_cli.main", "history", *args], capture_output=True, text=True,
                          cwd=str(REPO), timeout=60)


def test_tdl_history_lists_and_exports_missions(tmp_path):
    j = Journal(tmp_path / "journal.sqlite")
    m = copy.deepcopy(ledger(2, step_end=True, status="completed")["missions"]["m"])
    j.submitted("m", {"composite_tasks": [{}]}, "web", at=1.0)
    j.mission_state(m)
    j.events(Live().on_ledger(ledger(2, step_end=True, status="completed"))[0])
    j.flush()
    j.close()
    text = run_history(str(tmp_path))
    assert text.returncode == 0 and "m " in text.stdout and "completed" in text.stdout
    rows = json.loads(run_history(str(tmp_path), "--format", "json").stdout)
    assert rows[0]["id"] == "m" and rows[0]["attempts"] == 1
    csv_out = run_history(str(tmp_path), "--format", "csv").stdout.splitlines()
    assert csv_out[0].startswith("id,submitted_at") and csv_out[1].startswith("m,")
    one = run_history(str(tmp_path), "m")
    assert "t" in one.stdout and "r1" in one.stdout and "mission m: completed" in one.stdout
    detail = json.loads(run_history(str(tmp_path), "m", "--format", "json").stdout)
    assert detail["attempts"][0]["outcome"] is None and detail["events"]
    assert run_history(str(tmp_path), "zzz").returncode == 2
    missing = run_history(str(tmp_path / "nowhere"))
    assert missing.returncode == 2 and "no journal" in missing.stderr


# ------------------------------------------------------------------ the server's handling of ROS input
def test_malformed_or_unexpected_runtime_messages_are_dropped_and_counted(tmp_path):
    from tdl_web.server import Server

    (tmp_path / "mission").mkdir()
    (tmp_path / "mission" / "tasks.json").write_text(json.dumps({"composite_tasks": list(DEFS.values())}))
    s = Server(tmp_path, ros=False)
    try:
        s.on_ros("/tdl/mission_state", "{not json")
        s.on_ros("/tdl/robots", json.dumps({"schema": "tdl.robot", "version": 1, "robot": "x"}))  # old version
        odd = dict(ledger(1))
        odd["missions"] = {"m": {"id": "m", "status": "running", "composites": [{"id": "c", "tasks": [{}]}]}}
        s.on_ros("/tdl/mission_state", json.dumps(odd))  # a valid envelope with content this server cannot read
        assert s.stats["rejected_ros"] == 3
        s.on_ros("/tdl/mission_state", json.dumps(ledger(2)))
        assert s.live.mission("m")["status"] == "running" and s.stats["rejected_ros"] == 3
        assert [e["kind"] for e in s.recent] == ["mission", "assigned", "started"]
    finally:
        s.journal.close()


# ------------------------------------------------------------------ fuzz: nothing but ApiError escapes
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

JSONISH = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
                       lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=5),
                       max_leaves=25)
KEYS = st.sampled_from(["v", "type", "id", "token", "composite_tasks", "mission", "composite", "limit", "name", "lat",
                        "lng", "values", "timeout", "action_timeout"])
MESSAGES = st.fixed_dictionaries({"v": st.sampled_from([1, 1, 1, 2, "1", None]),
                                  "type": st.sampled_from(sorted(api.TYPES) + ["x", None])},
                                 optional={"id": JSONISH, **{k: JSONISH for k in ["token", "mission", "composite", "limit"]},
                                           "composite_tasks": st.lists(st.dictionaries(KEYS, JSONISH, max_size=6), max_size=3)})


@settings(max_examples=150, deadline=None)
@given(st.one_of(st.text(max_size=200), st.binary(max_size=50), MESSAGES.map(lambda m: json.dumps(m, allow_nan=True))))
def test_parse_returns_a_checked_message_or_refuses_it(text):
    try:
        m = api.parse(text)
    except api.ApiError as e:
        assert e.code and e.reason
        return
    assert m["type"] in api.TYPES and m["v"] == 1
    json.dumps(m, allow_nan=False)  # what was accepted can be echoed
