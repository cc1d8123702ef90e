"""The wire protocol of the TDL runtime: JSON objects in std_msgs/String on `/tdl/...` topics.

Every message is a JSON object with `schema` and `version`. `decode()` validates a received text
against the schema it names and returns the message, or raises `ProtocolError` saying why: the
node logs that once per (sender, reason) and drops the message; nothing malformed is acted on.
Pure: no ROS, no I/O. See docs/runtime.md for the topics, QoS and examples.
"""

from __future__ import annotations

import json
import math
import threading

# Topics (all std_msgs/String). "latched" = reliable + transient-local: a late joiner gets the
# latest message of every publisher at once.
ROBOTS = "/tdl/robots"  # robot heartbeats (latched, depth 1 per robot)
STATE = "/tdl/mission_state"  # the auctioneer's replicated mission ledger (latched, depth 1)
AUCTION = "/tdl/auction"  # auctioneer -> robots: calls for bids, awards (reliable)
REPORTS = "/tdl/reports"  # robots -> auctioneer: bids, acks, progress (reliable)
MISSIONS = "/tdl/missions"  # clients -> auctioneer: submit, cancel (latched, depth 100)

MAX_TEXT = 1 << 20  # bytes of one message; larger ones are rejected unread
MAX_NAME = 200


class ProtocolError(ValueError):
    """A received message that is not valid; the text says where and why."""


# ------------------------------------------------------------------ schema checking helpers

def _fail(path: str, why: str):
    raise ProtocolError(f"{path}: {why}")


def _str(m: dict, key: str, path: str, optional: bool = False, limit: int = MAX_NAME):
    if key not in m or m[key] is None:
        if optional:
            return None
        _fail(f"{path}.{key}", "missing")
    v = m[key]
    if not isinstance(v, str) or not v or len(v) > limit:
        _fail(f"{path}.{key}", f"must be a non-empty string of at most {limit} characters")
    return v


def _num(m: dict, key: str, path: str, optional: bool = False, lo: float | None = None,
         hi: float | None = None):
    if key not in m or m[key] is None:
        if optional:
            return None
        _fail(f"{path}.{key}", "missing")
    v = m[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        _fail(f"{path}.{key}", "must be a number")
    try:
        f = float(v)
    except OverflowError:
        _fail(f"{path}.{key}", "is too large")
    if not math.isfinite(f) or (lo is not None and f < lo) or (hi is not None and f > hi):
        _fail(f"{path}.{key}", f"must be a finite number{'' if lo is None else f' in [{lo}, {hi}]'}")
    return f


def _int(m: dict, key: str, path: str, optional: bool = False, lo: int = 0):
    if key not in m or m[key] is None:
        if optional:
            return None
        _fail(f"{path}.{key}", "missing")
    v = m[key]
    if isinstance(v, bool) or not isinstance(v, int) or v < lo or v > 2**62:
        _fail(f"{path}.{key}", f"must be an integer >= {lo}")
    return v


def _list(m: dict, key: str, path: str, optional: bool = False, limit: int = 10000) -> list:
    if key not in m or m[key] is None:
        if optional:
            return []
        _fail(f"{path}.{key}", "missing")
    v = m[key]
    if not isinstance(v, list) or len(v) > limit:
        _fail(f"{path}.{key}", f"must be a list of at most {limit} items")
    return v


def _obj(v, path: str) -> dict:
    if not isinstance(v, dict):
        _fail(path, "must be an object")
    return v


def _enum(m: dict, key: str, path: str, values: tuple[str, ...]):
    v = m.get(key)
    if v not in values:
        _fail(f"{path}.{key}", f"must be one of {', '.join(values)}")
    return v


# ------------------------------------------------------------------ the message schemas

def _check_steps(steps, path: str) -> None:
    for j, st in enumerate(steps):
        p = f"{path}[{j}]"
        _obj(st, p)
        _str(st, "name", p)
        _str(st, "id", p, optional=True)
        for k, a in enumerate(_list(st, "after", p, optional=True, limit=100)):
            if not isinstance(a, str) or not a:
                _fail(f"{p}.after[{k}]", "must be a non-empty string")
        _int(st, "sync", p, optional=True)
        for k, a in enumerate(_list(st, "args", p, optional=True, limit=100)):
            if not isinstance(a, (str, int, float)) or isinstance(a, bool):
                _fail(f"{p}.args[{k}]", "must be a string or a number")


def _check_definition(d, path: str) -> None:
    """A composite-task definition as in mission/tasks.json (what travels with a mission)."""
    _obj(d, path)
    _str(d, "name", path)
    for i, p in enumerate(_list(d, "parameters", path, optional=True, limit=100)):
        if not isinstance(p, str) or not p:
            _fail(f"{path}.parameters[{i}]", "must be a non-empty string")
    tasks = _list(d, "tasks", path, limit=1000)
    if not tasks:
        _fail(f"{path}.tasks", "must not be empty")
    names = set()
    for i, t in enumerate(tasks):
        p = f"{path}.tasks[{i}]"
        _obj(t, p)
        n = _str(t, "name", p)
        if n in names:
            _fail(f"{p}.name", f"duplicate task {n!r}")
        names.add(n)
        acts = _list(t, "actions", p, limit=1000)
        if not acts:
            _fail(f"{p}.actions", "must not be empty")
        _check_steps(acts, f"{p}.actions")


def _check_robot(m: dict, path: str) -> None:
    _str(m, "robot", path)
    _enum(m, "state", path, ("starting", "idle", "busy", "error", "offline"))
    _int(m, "seq", path)
    _num(m, "stamp", path)
    _int(m, "term", path, optional=True)
    for i, a in enumerate(_list(m, "actions", path, optional=True, limit=10000)):
        p = f"{path}.actions[{i}]"
        _obj(a, p)
        _str(a, "name", p)
        params = _list(a, "parameters", p, limit=100)
        if not all(isinstance(x, str) for x in params):
            _fail(f"{p}.parameters", "must be strings")
    pos = m.get("position")
    if pos is not None:
        _obj(pos, f"{path}.position")
        _num(pos, "lat", f"{path}.position", lo=-90, hi=90)
        _num(pos, "lng", f"{path}.position", lo=-180, hi=180)
    job = m.get("assignment")
    if job is not None:
        _obj(job, f"{path}.assignment")
        _str(job, "key", f"{path}.assignment", limit=3 * MAX_NAME + 2)
        _int(job, "epoch", f"{path}.assignment", lo=1)
        _int(job, "done", f"{path}.assignment")
    for i, f in enumerate(_list(m, "finished", path, optional=True, limit=100)):
        p = f"{path}.finished[{i}]"
        _obj(f, p)
        _str(f, "key", p, limit=3 * MAX_NAME + 2)
        _int(f, "epoch", p, lo=1)
        _enum(f, "outcome", p, ("completed", "failed"))
        _str(f, "reason", p, optional=True, limit=500)


def _check_submit(m: dict, path: str) -> None:
    if "/" in _str(m, "mission", path):
        _fail(f"{path}.mission", "must not contain '/'")
    defs = _obj(m.get("definitions"), f"{path}.definitions")
    if len(defs) > 1000:
        _fail(f"{path}.definitions", "too many")
    for name, d in defs.items():
        _check_definition(d, f"{path}.definitions.{name}")
    entries = _list(m, "composite_tasks", path, limit=1000)
    if not entries:
        _fail(f"{path}.composite_tasks", "must not be empty")
    ids = set()
    for i, e in enumerate(entries):
        p = f"{path}.composite_tasks[{i}]"
        _obj(e, p)
        cid = _str(e, "id", p)
        if "/" in cid:
            _fail(f"{p}.id", "must not contain '/'")
        if cid in ids:
            _fail(f"{p}.id", f"duplicate id {cid!r}")
        ids.add(cid)
        name = _str(e, "name", p)
        if name not in defs:
            _fail(f"{p}.name", f"no definition of composite task {name!r} travels with the mission")
        values = _obj(e.get("values", {}), f"{p}.values")
        for k, v in values.items():
            if isinstance(v, bool) or not isinstance(v, (str, int, float)):
                _fail(f"{p}.values.{k}", "must be a string or a number")
        _num(e, "lat", p, optional=True, lo=-90, hi=90)
        _num(e, "lng", p, optional=True, lo=-180, hi=180)
        _num(e, "timeout", p, optional=True, lo=0)
        given = set(values) | {k for k in ("lat", "lng") if e.get(k) is not None}
        needed = set(defs[name].get("parameters") or ())
        for t in defs[name]["tasks"]:
            for a in t["actions"]:
                needed.update(x for x in a.get("positional") or () if isinstance(x, str))
        missing = sorted(needed - given)
        if missing:
            _fail(p, f"no value for parameter(s) {', '.join(missing)} of composite task {name!r}")
    _num(m, "action_timeout", path, optional=True, lo=0)


def _check_cancel(m: dict, path: str) -> None:
    _str(m, "mission", path)
    _str(m, "composite", path, optional=True)


def _check_call(m: dict, path: str) -> None:
    _int(m, "term", path, lo=1)
    _int(m, "auction", path, lo=1)
    for i, it in enumerate(_list(m, "items", path, limit=10000)):
        p = f"{path}.items[{i}]"
        _obj(it, p)
        _str(it, "key", p, limit=3 * MAX_NAME + 2)
        for k, a in enumerate(_list(it, "actions", p, limit=1000)):
            if (not isinstance(a, list) or len(a) != 2 or not isinstance(a[0], str)
                    or isinstance(a[1], bool) or not isinstance(a[1], int)):
                _fail(f"{p}.actions[{k}]", "must be [name, argument count]")
        _num(it, "lat", p, optional=True, lo=-90, hi=90)
        _num(it, "lng", p, optional=True, lo=-180, hi=180)
        for k, r in enumerate(_list(it, "exclude", p, optional=True)):
            if not isinstance(r, str):
                _fail(f"{p}.exclude[{k}]", "must be a robot name")


def _check_award(m: dict, path: str) -> None:
    _int(m, "term", path, lo=1)
    _int(m, "auction", path, lo=1)
    _str(m, "robot", path)
    _str(m, "key", path, limit=3 * MAX_NAME + 2)
    _int(m, "epoch", path, lo=1)
    _check_steps(_list(m, "steps", path, limit=1000), f"{path}.steps")
    _num(m, "action_timeout", path, optional=True, lo=0)


def _check_bid(m: dict, path: str) -> None:
    _int(m, "term", path, lo=1)
    _int(m, "auction", path, lo=1)
    _str(m, "robot", path)
    costs = _obj(m.get("costs"), f"{path}.costs")
    for k, v in costs.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            _fail(f"{path}.costs.{k}", "must be a finite number >= 0")


def _check_ack(m: dict, path: str) -> None:
    _int(m, "term", path, lo=1)
    _str(m, "robot", path)
    _str(m, "key", path, limit=3 * MAX_NAME + 2)
    _int(m, "epoch", path, lo=1)
    if not isinstance(m.get("accept"), bool):
        _fail(f"{path}.accept", "must be true or false")


def _check_progress(m: dict, path: str) -> None:
    _str(m, "robot", path)
    _str(m, "key", path, limit=3 * MAX_NAME + 2)
    _int(m, "epoch", path, lo=1)
    _int(m, "step", path)
    _enum(m, "event", path, ("ready", "started", "completed", "failed"))
    _num(m, "time", path)
    _str(m, "reason", path, optional=True, limit=2000)


def _check_state(m: dict, path: str) -> None:
    _int(m, "term", path, lo=1)
    _int(m, "seq", path)
    _str(m, "leader", path)
    _int(m, "epoch", path)
    _obj(m.get("missions"), f"{path}.missions")


SCHEMAS = {
    # schema name -> (supported version, checker)
    "tdl.robot": (2, _check_robot),
    "tdl.submit": (1, _check_submit),
    "tdl.cancel": (1, _check_cancel),
    "tdl.call": (1, _check_call),
    "tdl.award": (1, _check_award),
    "tdl.bid": (1, _check_bid),
    "tdl.ack": (1, _check_ack),
    "tdl.progress": (1, _check_progress),
    "tdl.state": (1, _check_state),
}

TOPIC_SCHEMAS = {
    ROBOTS: {"tdl.robot"},
    STATE: {"tdl.state"},
    AUCTION: {"tdl.call", "tdl.award"},
    REPORTS: {"tdl.bid", "tdl.ack", "tdl.progress"},
    MISSIONS: {"tdl.submit", "tdl.cancel"},
}


def _no_duplicate_keys(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ProtocolError(f"duplicate key {k!r}")
        out[k] = v
    return out


def _reject_constant(name):
    raise ProtocolError(f"{name} is not a JSON number")


def validate(message, topic: str | None = None) -> dict:
    """Check a decoded message against its schema (and the schemas allowed on `topic`)."""
    if not isinstance(message, dict):
        raise ProtocolError("message: must be a JSON object")
    schema, version = message.get("schema"), message.get("version")
    if schema not in SCHEMAS:
        raise ProtocolError(f"schema: unknown schema {schema!r}")
    supported, check = SCHEMAS[schema]
    if version != supported:
        raise ProtocolError(f"version: {schema} version {version!r} is not supported (this runtime "
                            f"speaks version {supported})")
    if topic is not None and schema not in TOPIC_SCHEMAS.get(topic, {schema}):
        raise ProtocolError(f"schema: {schema} does not belong on {topic}")
    check(message, schema)
    return message


# Texts this process has already validated, by topic. Several robots in one process (a container)
# each receive every message; the strict parse (a Python hook that rejects duplicate keys) and the
# schema check are the costly part, and for a text that passed them once, C's plain json.loads gives
# an equal message, a fresh one for each robot (messages are never shared between agents).
# Bounded in entries and bytes; oldest out first.
_VALID_MAX_ENTRIES = 256
_VALID_MAX_BYTES = 8 << 20
_VALID_MAX_TEXT = 256 << 10
_valid: dict[tuple[str | None, str], int] = {}
_valid_bytes = 0
_valid_lock = threading.Lock()  # decode runs on executors and on a web server's threads alike


def decode(text, topic: str | None = None) -> dict:
    """Parse and validate one received message; raises ProtocolError."""
    global _valid_bytes
    if not isinstance(text, str):
        raise ProtocolError("message: not text")
    if len(text) > MAX_TEXT:
        raise ProtocolError(f"message: {len(text)} bytes, more than {MAX_TEXT}")
    key = (topic, text)
    if key in _valid:
        return json.loads(text)
    try:
        message = json.loads(text, object_pairs_hook=_no_duplicate_keys, parse_constant=_reject_constant)
    except ProtocolError:
        raise
    except (ValueError, RecursionError) as e:
        raise ProtocolError(f"message: not JSON ({str(e)[:120]})") from None
    message = validate(message, topic)
    if len(text) <= _VALID_MAX_TEXT:
        with _valid_lock:
            if key not in _valid:
                _valid[key] = len(text)
                _valid_bytes += len(text)
            while len(_valid) > _VALID_MAX_ENTRIES or _valid_bytes > _VALID_MAX_BYTES:
                _valid_bytes -= _valid.pop(next(iter(_valid)))
    return message


def encode(schema: str, **fields) -> str:
    """The JSON text of a message of `schema` at the version this runtime speaks."""
    return json.dumps({"schema": schema, "version": SCHEMAS[schema][0], **fields},
                      separators=(",", ":"), sort_keys=False)


def message(schema: str, **fields) -> dict:
    return {"schema": schema, "version": SCHEMAS[schema][0], **fields}


def sender_of(text: str) -> str:
    """Best-effort sender name of a (possibly malformed) message, for rate-limited logging."""
    try:
        m = json.loads(text)
        return str(m.get("robot") or m.get("leader") or m.get("mission") or "?")[:MAX_NAME]
    except Exception:
        return "?"


def task_key(mission: str, composite: str, task: str) -> str:
    return f"{mission}/{composite}/{task}"


def composite_key(key: str) -> str:
    return key.rsplit("/", 1)[0]
