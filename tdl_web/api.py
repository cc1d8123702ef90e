"""The websocket API of `tdl serve` (/ws): one JSON object per text frame. Pure: no I/O.

Every message is an envelope {"v": 1, "type": ..., "id": ...}: `v` the API version, `id` an
optional client-chosen correlation id (string or integer) echoed in the reply. `parse()` checks a
received frame against the schema of its type and returns it, or raises `ApiError` with the
reason; the server answers that reason in an `error` message and changes nothing. Nothing a client
sends is evaluated: the only interpretation is json.loads plus these checks. See docs/web.md.
"""

from __future__ import annotations

import json
import math

VERSION = 1
MAX_FRAME = 64 * 1024  # bytes of one client message; larger ones are refused with a reason
MAX_NAME = 200
MAX_PLACED = 200  # composite tasks in one preview or submit

CONTROL = {"submit", "cancel"}  # types that need the token
TYPES = {"hello", "ping", "preview", "submit", "cancel", "history", "mission"} | CONTROL


class ApiError(ValueError):
    """A client message that is refused; `code` is machine-readable, the text says why."""

    def __init__(self, code: str, reason: str, id=None) -> None:
        super().__init__(reason)
        self.code, self.reason, self.id = code, reason, id


def _fail(where: str, why: str, id=None):
    raise ApiError("invalid", f"{where}: {why}", id)


def no_duplicate_keys(pairs):
    """json.loads' object_pairs_hook: a key given twice is refused (not the last one winning)."""
    out = {}
    for k, v in pairs:
        if k in out:
            raise ApiError("invalid", f"duplicate key {k!r}")
        out[k] = v
    return out


def _constant(name):
    raise ApiError("invalid", f"{name} is not a JSON number")


def _keys(m: dict, allowed: set, where: str, id) -> None:
    extra = sorted(set(m) - allowed)
    if extra:
        _fail(f"{where}.{extra[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})", id)


def _name(v, where: str, id, optional=False):
    if v is None and optional:
        return None
    if not isinstance(v, str) or not v or len(v) > MAX_NAME or "/" in v:
        _fail(where, f"must be a non-empty string of at most {MAX_NAME} characters without '/'", id)
    return v


def _number(v, where: str, id, lo: float, hi: float):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        _fail(where, "must be a number", id)
    try:
        f = float(v)
    except OverflowError:
        _fail(where, "is too large", id)
    if not math.isfinite(f) or not lo <= f <= hi:
        _fail(where, f"must be a number in [{lo:g}, {hi:g}]", id)
    return f


def _placed(m: dict, where: str, id) -> list[dict]:
    items = m.get("composite_tasks")
    if not isinstance(items, list) or not items or len(items) > MAX_PLACED:
        _fail(f"{where}.composite_tasks", f"must be a list of 1 to {MAX_PLACED} composite tasks", id)
    out, ids = [], set()
    for i, e in enumerate(items):
        w = f"{where}.composite_tasks[{i}]"
        if not isinstance(e, dict):
            _fail(w, "must be an object", id)
        _keys(e, {"id", "name", "lat", "lng", "values", "timeout"}, w, id)
        entry = {"name": _name(e.get("name"), f"{w}.name", id),
                 "lat": _number(e.get("lat"), f"{w}.lat", id, -90, 90),
                 "lng": _number(e.get("lng"), f"{w}.lng", id, -180, 180)}
        cid = _name(e.get("id"), f"{w}.id", id, optional=True)
        if cid is not None:
            if cid in ids:
                _fail(f"{w}.id", f"duplicate id {cid!r}", id)
            ids.add(cid)
            entry["id"] = cid
        if "values" in e:
            vals = e["values"]
            if not isinstance(vals, dict) or len(vals) > 100:
                _fail(f"{w}.values", "must be an object of at most 100 values", id)
            for k, v in vals.items():
                if isinstance(v, bool) or not isinstance(v, (str, int, float)) or (isinstance(v, str) and len(v) > 1000):
                    _fail(f"{w}.values.{k}", "must be a number or a string", id)
                if isinstance(v, float) and not math.isfinite(v):
                    _fail(f"{w}.values.{k}", "must be finite", id)
            entry["values"] = vals
        if "timeout" in e:
            entry["timeout"] = _number(e["timeout"], f"{w}.timeout", id, 0.001, 1e7)
        out.append(entry)
    return out


def parse(text) -> dict:
    """One client frame -> a checked message (a fresh dict holding only known keys)."""
    if isinstance(text, (bytes, bytearray)):
        raise ApiError("binary", "binary frames are not part of the API: send JSON text")
    if len(text) > MAX_FRAME:
        raise ApiError("too_large", f"message of {len(text)} characters, more than {MAX_FRAME}")
    try:
        m = json.loads(text, object_pairs_hook=no_duplicate_keys, parse_constant=_constant)
    except ApiError:
        raise
    except (ValueError, RecursionError) as e:
        raise ApiError("not_json", f"not JSON: {str(e)[:120]}") from None
    if not isinstance(m, dict):
        raise ApiError("invalid", "a message must be a JSON object")
    id = m.get("id")
    if id is not None and (isinstance(id, bool) or not isinstance(id, (str, int))
                           or (isinstance(id, str) and len(id) > 64) or (isinstance(id, int) and abs(id) > 2**53)):
        raise ApiError("invalid", "id: must be a string of at most 64 characters or an integer")
    if m.get("v") != VERSION:
        raise ApiError("version", f"v: this server speaks API version {VERSION}, not {m.get('v')!r}", id)
    kind = m.get("type")
    if kind not in TYPES:
        raise ApiError("unknown_type", f"type: unknown message type {kind!r} (known: {', '.join(sorted(TYPES))})", id)
    out = {"v": VERSION, "type": kind, "id": id}
    base = {"v", "type", "id"}
    if kind == "hello":
        _keys(m, base | {"token"}, kind, id)
        tok = m.get("token")
        if tok is not None and (not isinstance(tok, str) or len(tok) > 200):
            _fail("hello.token", "must be a string", id)
        out["token"] = tok
    elif kind in ("ping",):
        _keys(m, base, kind, id)
    elif kind == "preview":
        _keys(m, base | {"composite_tasks"}, kind, id)
        out["composite_tasks"] = _placed(m, kind, id)
    elif kind == "submit":
        _keys(m, base | {"composite_tasks", "mission", "action_timeout"}, kind, id)
        out["composite_tasks"] = _placed(m, kind, id)
        out["mission"] = _name(m.get("mission"), "submit.mission", id, optional=True)
        if m.get("action_timeout") is not None:
            out["action_timeout"] = _number(m["action_timeout"], "submit.action_timeout", id, 0.001, 1e7)
    elif kind == "cancel":
        _keys(m, base | {"mission", "composite"}, kind, id)
        out["mission"] = _name(m.get("mission"), "cancel.mission", id)
        out["composite"] = _name(m.get("composite"), "cancel.composite", id, optional=True)
    elif kind == "history":
        _keys(m, base | {"limit"}, kind, id)
        lim = m.get("limit", 50)
        if isinstance(lim, bool) or not isinstance(lim, int) or not 1 <= lim <= 1000:
            _fail("history.limit", "must be an integer in [1, 1000]", id)
        out["limit"] = lim
    elif kind == "mission":
        _keys(m, base | {"mission"}, kind, id)
        out["mission"] = _name(m.get("mission"), "mission.mission", id)
    return out


def message(kind: str, **fields) -> dict:
    return {"v": VERSION, "type": kind, **fields}


def error(code: str, reason: str, id=None) -> dict:
    return message("error", id=id, code=code, reason=reason)


def dumps(m: dict) -> str:
    return json.dumps(m, separators=(",", ":"), allow_nan=False)


class RateLimit:
    """A token bucket: `rate` messages per second, bursts of `burst`; `allow(now)` takes one."""

    def __init__(self, rate: float = 20.0, burst: float = 40.0) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self.last = burst, None
        self.refused = 0  # refused in a row

    def allow(self, now: float) -> bool:
        if self.last is not None:
            self.tokens = min(self.burst, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            self.refused = 0
            return True
        self.refused += 1
        return False
