"""`tdl serve`: one asyncio process serving the web app (HTTP, /) and the websocket API (/ws).

Safety: binds 127.0.0.1 unless told otherwise; control messages (submit, cancel) need the token
printed at start-up (kept in BUILD/web/token, mode 0600); the Origin header of a websocket must be
this server's own; every message is validated (api.py), size- and rate-limited; a refused message
gets an `error` reply with its reason and changes nothing; an exception in a handler is logged and
answered as `internal`, never ends the server. Each client has a bounded send queue drained by its
own writer task: every update is serialised once for all clients, and a client whose queue is full
(it stopped reading) is disconnected instead of slowing the others.
"""

from __future__ import annotations

import asyncio
import json
import logging
import mimetypes
import os
import secrets
import stat
import time
from pathlib import Path

from websockets.asyncio.server import serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Response

from runtime import protocol as P

from . import api
from .journal import Journal, history, mission_detail
from .live import Live, mission_view
from .preview import palette, preview

log = logging.getLogger("tdl.serve")
STATIC = Path(__file__).parent / "static"
QUEUE = 2000  # messages a client may be behind before it is disconnected
FLUSH = 0.02  # at most this often (seconds) robots/missions updates go out
RESEND = 2.0  # a submitted mission is re-sent until the ledger has it
ACCEPT_WITHIN = 30.0
FLOOD_CLOSE = 400  # refused messages in a row before a flooding client is disconnected


def load_token(path: Path) -> str:
    """The control token: kept across restarts in a file only its owner can read."""
    try:
        st = path.stat()
        if stat.S_IMODE(st.st_mode) & 0o077 == 0 and st.st_uid == os.getuid():
            tok = path.read_text().strip()
            if len(tok) >= 32:
                return tok
    except OSError:
        pass
    tok = secrets.token_urlsafe(32)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(tok + "\n")
    os.chmod(path, 0o600)
    return tok


class BundleError(Exception):
    """The build's mission bundle cannot be served; the text says why."""


def load_bundle(path: Path) -> dict:
    """mission/tasks.json, checked for what the server reads (duplicate keys refused)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"), object_pairs_hook=api.no_duplicate_keys)
    except api.ApiError as e:
        raise BundleError(f"{path}: {e.reason}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise BundleError(f"{path}: cannot read: {e}") from None
    except (ValueError, RecursionError) as e:
        raise BundleError(f"{path}: not JSON: {str(e)[:120]}") from None
    comps = data.get("composite_tasks") if isinstance(data, dict) else None
    ok = isinstance(comps, list) and all(
        isinstance(c, dict) and isinstance(c.get("name"), str) and isinstance(c.get("tasks"), list)
        and all(isinstance(t, dict) and isinstance(t.get("name"), str) and isinstance(t.get("actions"), list)
                and all(isinstance(a, dict) and isinstance(a.get("name"), str) for a in t["actions"])
                for t in c["tasks"]) for c in comps)
    if not ok:
        raise BundleError(f"{path}: not a mission bundle (composite_tasks with tasks and actions): run tdl build again")
    return data


class Client:
    def __init__(self, ws) -> None:
        self.ws = ws
        self.queue: asyncio.Queue = asyncio.Queue(QUEUE)
        self.control = False
        self.rate = api.RateLimit()
        self.last_refusal_reply = 0.0
        self.writer: asyncio.Task | None = None


class Server:
    def __init__(self, build: Path, host: str = "127.0.0.1", port: int = 8765, tiles: str | None = None,
                 origins: list[str] | None = None, journal: Path | None = None, static: Path = STATIC,
                 ros: bool = True, any_port: bool = False) -> None:
        self.build = Path(build)
        self.any_port = any_port
        self.host, self.port, self.tiles = host, port, tiles
        self.extra_origins = list(origins or ())
        self.static = Path(static)
        self.tasks_json = load_bundle(self.build / "mission" / "tasks.json")
        self.definitions = {c["name"]: c for c in self.tasks_json["composite_tasks"]}
        self.palette = palette(self.tasks_json)
        self.field = self._field()
        kinds = {}
        world = self.build / "sim" / "world.json"
        if world.exists():
            try:
                kinds = {n: r.get("kind") for n, r in json.loads(world.read_text())["robots"].items()}
            except (ValueError, KeyError, AttributeError):
                pass
        self.token = load_token(self.build / "web" / "token")
        self.journal = Journal(journal or self.build / "journal.sqlite")
        self.journal.prune()
        rec = self.journal.recover()
        self.live = Live(seen=rec["tags"], kinds=kinds)
        self.recent = rec["events"]  # the event log a new client gets
        self.recovered_missions = rec["missions"]
        self.clients: set[Client] = set()
        self.pending: dict[str, dict] = {}  # mission id -> {"msg", "next", "until"}
        self.dirty_robots: set[str] = set()
        self.dirty_missions: set[str] = set()
        self.ball: dict | None = None
        self.dirty_world = False
        self.flush_handle = None
        self.last_flush = 0.0
        self.stats = {"received": 0, "refused": 0, "sent": 0, "dropped_clients": 0, "rejected_ros": 0}
        self.warned: set = set()
        self.use_ros = ros
        self.ros = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.event_seq = max([e.get("seq") or 0 for e in self.recent] or [0])

    def _field(self) -> dict | None:
        meta = self.build / "sim" / "field.json"
        self.frame = None
        if not meta.exists():
            return None
        try:
            f = json.loads(meta.read_text())
            if "m_per_deg_lat" in f:
                self.frame = (f["center"][0], f["center"][1], float(f["m_per_deg_lat"]))
            return {"image": "/field.png", "bounds": f["bounds"], "center": f.get("center")}
        except (ValueError, KeyError, TypeError, IndexError):
            return None

    def on_ball(self, x: float, y: float) -> None:
        """The simulated ball, field frame -> geo (the field image's frame)."""
        import math

        lat0, lng0, m = self.frame
        ball = {"lat": lat0 + y / m, "lng": lng0 + x / (m * math.cos(math.radians(lat0)))}
        if ball != self.ball:
            self.ball = ball
            self.dirty_world = True
            self._schedule_flush()

    # ------------------------------------------------------------------ ROS side (called on the loop)
    def on_ros(self, topic: str, text: str) -> None:
        now = time.monotonic()
        try:
            msg = P.decode(text, topic)
        except P.ProtocolError as e:
            self.stats["rejected_ros"] += 1
            key = (P.sender_of(text), str(e)[:80])
            if key not in self.warned and len(self.warned) < 1000:
                self.warned.add(key)
                log.warning("dropped a message on %s from %s: %s", topic, key[0], e)
            return
        try:
            if topic == P.ROBOTS:
                events = self.live.on_robot(msg, now)
                self.dirty_robots.add(msg["robot"])
            else:
                events, changed = self.live.on_ledger(msg)
                for mid in changed:
                    m = self.live.mission(mid)
                    self.journal.mission_state(m)
                    self.pending.pop(mid, None)
                    self.dirty_missions.add(mid)
            self._events(events)
        except (KeyError, TypeError, ValueError, AttributeError) as e:  # valid envelope, unexpected content
            self.stats["rejected_ros"] += 1
            key = (topic, type(e).__name__)
            if key not in self.warned:
                self.warned.add(key)
                log.warning("could not use a message on %s: %s: %s", topic, type(e).__name__, e)
        self._schedule_flush()

    def _events(self, events: list[dict]) -> None:
        if not events:
            return
        at = time.time()
        for e in events:
            e["at"] = at
            self.event_seq += 1
            e["seq"] = self.event_seq
        self.journal.events(events, at)
        self.recent = (self.recent + events)[-200:]
        self.broadcast(api.message("events", events=events))

    def _schedule_flush(self) -> None:
        if self.flush_handle is None and self.loop is not None:
            delay = max(0.0, self.last_flush + FLUSH - time.monotonic())
            self.flush_handle = self.loop.call_later(delay, self._flush)

    def _flush(self) -> None:
        self.flush_handle = None
        self.last_flush = now = time.monotonic()
        if self.dirty_robots:
            names, self.dirty_robots = sorted(self.dirty_robots), set()
            self.broadcast(api.message("robots", robots=[self.live.robot_view(n, now) for n in names],
                                       t=time.time()))
        if self.dirty_world:
            self.dirty_world = False
            self.broadcast(api.message("world", ball=self.ball))
        if self.dirty_missions:
            mids, self.dirty_missions = sorted(self.dirty_missions), set()
            views = [mission_view(self.live.mission(m)) for m in mids if self.live.mission(m) is not None]
            self.broadcast(api.message("missions", missions=views, **self.live.leader()))

    async def _housekeeping(self) -> None:
        while True:
            await asyncio.sleep(0.5)
            try:
                now = time.monotonic()
                self._events(self.live.tick(now))
                for r in self.live.robots:
                    self.dirty_robots.add(r)  # heartbeat ages move on
                self._schedule_flush()
                for mid, p in list(self.pending.items()):
                    if self.live.mission(mid) is not None:
                        self.pending.pop(mid)
                    elif now > p["until"]:
                        self.pending.pop(mid)
                        self._events([{"tag": f"{mid}:not_accepted", "kind": "mission", "mission": mid,
                                       "text": f"mission {mid}: no auctioneer accepted it within {ACCEPT_WITHIN:g} s "
                                               f"(is a robot running?)"}])
                    elif now > p["next"] and self.ros is not None:
                        self.ros.publish(p["msg"])
                        p["next"] = now + RESEND
            except Exception:
                log.exception("housekeeping failed")

    # ------------------------------------------------------------------ clients
    def broadcast(self, msg: dict) -> None:
        text = api.dumps(msg)
        for c in list(self.clients):
            self._send(c, text)

    def _send(self, c: Client, text: str) -> None:
        try:
            c.queue.put_nowait(text)
        except asyncio.QueueFull:
            self.stats["dropped_clients"] += 1
            log.warning("a client fell %d messages behind: disconnected", QUEUE)
            self.clients.discard(c)
            asyncio.ensure_future(c.ws.close(1008, "too slow: fell behind"))

    def reply(self, c: Client, msg: dict) -> None:
        self._send(c, api.dumps(msg))

    async def _writer(self, c: Client) -> None:
        try:
            while True:
                text = await c.queue.get()
                await c.ws.send(text)
                self.stats["sent"] += 1
        except ConnectionClosed:
            pass

    def welcome(self, c: Client) -> dict:
        return api.message("welcome", server="tdl serve", api=api.VERSION, control=c.control,
                           tasks=self.palette, field=self.field, tiles=self.tiles,
                           limits={"frame": api.MAX_FRAME, "rate": c.rate.rate, "burst": c.rate.burst})

    def snapshot(self) -> dict:
        now = time.monotonic()
        missions = self.live.missions_view()
        if not missions and self.recovered_missions:
            missions = [mission_view(m) for m in self.recovered_missions.values()]
        return api.message("snapshot", robots=self.live.robots_view(now), missions=missions, ball=self.ball,
                           events=self.recent, **self.live.leader())

    async def handler(self, ws) -> None:
        c = Client(ws)
        self.clients.add(c)
        c.writer = asyncio.ensure_future(self._writer(c))
        self.reply(c, self.welcome(c))
        self.reply(c, self.snapshot())
        try:
            async for frame in ws:
                self.stats["received"] += 1
                try:
                    await self.handle(c, frame)
                except api.ApiError as e:
                    self.refuse(c, e)
                except Exception as e:  # a bug: say so, keep serving
                    log.exception("handling a message failed")
                    self.reply(c, api.error("internal", f"internal error: {type(e).__name__}"))
                if c.rate.refused > FLOOD_CLOSE:  # said directly: queued replies die with the connection
                    await ws.send(api.dumps(api.error("rate_limited", f"disconnected: {FLOOD_CLOSE} messages "
                                                      f"refused in a row for flooding")))
                    await ws.close(1008, "flooding: too many messages")
                    break
        except ConnectionClosed:
            pass
        finally:
            self.clients.discard(c)
            c.writer.cancel()

    def refuse(self, c: Client, e: api.ApiError) -> None:
        self.stats["refused"] += 1
        key = ("client", e.code)
        if key not in self.warned:
            self.warned.add(key)
            log.warning("refused a client message (%s): %s", e.code, e.reason)
        if e.code == "rate_limited":
            now = time.monotonic()
            if now - c.last_refusal_reply < 1.0:
                return  # one reply a second while flooding
            c.last_refusal_reply = now
        self.reply(c, api.error(e.code, e.reason, e.id))

    async def handle(self, c: Client, frame) -> None:
        if not c.rate.allow(time.monotonic()):
            raise api.ApiError("rate_limited", f"more than {c.rate.rate:g} messages a second: slow down")
        m = api.parse(frame)
        kind, id = m["type"], m["id"]
        if kind in api.CONTROL and not c.control:
            raise api.ApiError("unauthorized", f"{kind} needs the server's token: send hello with it first", id)
        if kind in api.CONTROL and self.ros is None:
            raise api.ApiError("no_ros", "this server is not connected to the robots (started with --no-ros)", id)
        if kind == "hello":
            if m["token"] is not None:
                if not secrets.compare_digest(m["token"].encode(), self.token.encode()):
                    raise api.ApiError("unauthorized", "wrong token", id)
                c.control = True
            self.reply(c, api.message("reply", id=id, ok=True, control=c.control))
        elif kind == "ping":
            self.reply(c, api.message("reply", id=id, ok=True, pong=time.time()))
        elif kind == "preview":
            robots = self.live.robots_view(time.monotonic())
            result = await asyncio.to_thread(preview, m["composite_tasks"], self.definitions, robots)
            self.reply(c, api.message("reply", id=id, ok=True, preview=result))
        elif kind == "submit":
            self.submit(c, m)
        elif kind == "cancel":
            msg = P.message("tdl.cancel", mission=m["mission"])
            if m["composite"]:
                msg["composite"] = m["composite"]
            known = self.live.mission(m["mission"])
            if known is None:
                raise api.ApiError("unknown_mission", f"no mission {m['mission']!r} in the ledger", id)
            if m["composite"] and m["composite"] not in {c["id"] for c in known["composites"]}:
                raise api.ApiError("unknown_mission", f"mission {m['mission']!r} has no composite task "
                                                      f"{m['composite']!r}", id)
            self._publish(msg)
            self._events([{"tag": None, "kind": "control", "mission": m["mission"],
                           "text": f"cancel requested: {m['mission']}" + (f"/{m['composite']}" if m["composite"] else "")}])
            self.reply(c, api.message("reply", id=id, ok=True))
        elif kind == "history":
            rows = await asyncio.to_thread(self._read, lambda db: history(db, m["limit"]))
            self.reply(c, api.message("reply", id=id, ok=True, history=rows))
        elif kind == "mission":
            detail = await asyncio.to_thread(self._read, lambda db: mission_detail(db, m["mission"]))
            if detail is None:
                raise api.ApiError("unknown_mission", f"no mission {m['mission']!r} in the journal", id)
            self.reply(c, api.message("reply", id=id, ok=True, mission=detail))

    def _read(self, fn):
        from .journal import connect

        db = connect(self.journal.path, readonly=True)
        try:
            return fn(db)
        finally:
            db.close()

    def submit(self, c: Client, m: dict) -> None:
        from tdl_cli.mission import MissionFileError, make_submit

        mid = m["mission"] or f"m-{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"
        if self.live.mission(mid) is not None or mid in self.pending:
            raise api.ApiError("duplicate", f"mission {mid!r} exists already", m["id"])
        data = {"composite_tasks": m["composite_tasks"]}
        if "action_timeout" in m:
            data["action_timeout"] = m["action_timeout"]
        try:
            msg = make_submit(data, self.definitions, "submit", mid)
        except MissionFileError as e:
            raise api.ApiError("invalid", str(e).removeprefix("submit: "), m["id"]) from None
        self.journal.submitted(mid, msg, "web")
        now = time.monotonic()
        self.pending[mid] = {"msg": msg, "next": now + RESEND, "until": now + ACCEPT_WITHIN}
        self._publish(msg)
        self._events([{"tag": f"{mid}:sent", "kind": "control", "mission": mid,
                       "text": f"mission {mid} sent ({len(msg['composite_tasks'])} composite task(s))"}])
        self.reply(c, api.message("reply", id=m["id"], ok=True, mission=mid, composite_tasks=msg["composite_tasks"]))

    def _publish(self, msg: dict) -> None:
        self.ros.publish(msg)

    # ------------------------------------------------------------------ HTTP
    def origins(self) -> list:
        hosts = {self.host, "127.0.0.1", "localhost"} if self.host in ("127.0.0.1", "localhost", "::1") else {self.host}
        return [f"http://{h}:{self.port}" for h in sorted(hosts)] + self.extra_origins

    def headers(self, ctype: str) -> Headers:
        tiles = ""
        if self.tiles:
            from urllib.parse import urlsplit

            u = urlsplit(self.tiles.replace("{s}", "a"))
            tiles = f" {u.scheme}://{'*.' + u.netloc.split('.', 1)[1] if '{s}' in self.tiles else u.netloc}"
        return Headers([
            ("Content-Type", ctype), ("Cache-Control", "no-cache"), ("X-Content-Type-Options", "nosniff"),
            ("Referrer-Policy", "no-referrer"), ("X-Frame-Options", "DENY"),
            ("Content-Security-Policy", f"default-src 'self'; img-src 'self' data:{tiles}; style-src 'self' "
                                        f"'unsafe-inline'; connect-src 'self' ws://{self.host}:{self.port} "
                                        f"ws://localhost:{self.port} ws://127.0.0.1:{self.port}")])

    def process_request(self, connection, request):
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            origin = request.headers.get("Origin")
            if origin is not None and origin not in self.origins():
                key = ("origin", origin[:100])
                if key not in self.warned and len(self.warned) < 1000:
                    self.warned.add(key)
                    log.warning("refused a websocket from origin %s", origin[:100])
                return Response(403, "Forbidden", self.headers("text/plain"), b"origin not allowed\n")
            return None  # the websocket handshake goes on
        files = {"/": self.static / "index.html", "/field.png": self.build / "sim" / "field.png"}
        if path in files:
            f = files[path]
        elif path.count("/") == 1 and path[1:] in {"app.js", "app.css", "app.js.map", "app.css.map"}:
            f = self.static / path[1:]
        elif path == "/api/health":
            body = json.dumps({"ok": True, "clients": len(self.clients), "robots": len(self.live.robots),
                               "journal_failed": self.journal.failed, **self.stats}).encode()
            return Response(200, "OK", self.headers("application/json"), body)
        else:
            return Response(404, "Not Found", self.headers("text/plain"), b"not found\n")
        try:
            body = f.read_bytes()
        except OSError:
            return Response(404, "Not Found", self.headers("text/plain"), b"not found\n")
        ctype = mimetypes.guess_type(f.name)[0] or "application/octet-stream"
        if ctype.startswith("text/") or ctype.endswith("javascript") or ctype.endswith("json"):
            ctype += "; charset=utf-8"
        return Response(200, "OK", self.headers(ctype), body)

    # ------------------------------------------------------------------ running
    async def run(self, ready=None, stop: asyncio.Future | None = None) -> None:
        self.loop = asyncio.get_running_loop()
        if self.use_ros:
            from .ros import RosBridge

            loop = self.loop
            ball = None if self.frame is None else (lambda x, y: loop.call_soon_threadsafe(self.on_ball, x, y))
            self.ros = RosBridge(lambda topic, text: loop.call_soon_threadsafe(self.on_ros, topic, text), ball)
        if not (self.static / "index.html").exists():
            log.warning("the web app is not built (%s missing): run `make web`", self.static / "index.html")
        house = asyncio.ensure_future(self._housekeeping())
        try:
            opts = dict(process_request=self.process_request, max_size=1 << 20, max_queue=64,
                        compression=None,  # per-client deflate of every update costs more than it saves here
                        ping_interval=20, ping_timeout=20, server_header="tdl-serve")
            try:
                server = await serve(self.handler, self.host, self.port, **opts)
            except OSError:
                if not self.any_port or self.port == 0:
                    raise
                server = await serve(self.handler, self.host, 0, **opts)
            async with server:
                self.port = server.sockets[0].getsockname()[1]  # port 0: the one the system gave
                if ready is not None:
                    ready(self)
                await (stop if stop is not None else asyncio.Future())
        finally:
            house.cancel()
            if self.ros is not None:
                self.ros.close()
            self.journal.flush(5.0)
            self.journal.close()
