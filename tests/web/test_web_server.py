"""`tdl serve` under hostile clients: a real server process, real websockets and HTTP. Every bad
message is refused with its reason, nothing changes, and the server stays up for everyone else.
(The ROS side is in test_web_ros.py; here the server runs with --no-ros.)"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import time
import urllib.error
import urllib.request

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from webtools import REPO, TDL, Client, Serve


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    out = tmp_path_factory.mktemp("web") / "build"
    r = subprocess.run([*TDL, "build", str(REPO / "examples" / "desk"), "-o", str(out)], capture_output=True,
                       text=True, cwd=str(REPO), timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


@pytest.fixture(scope="module")
def server(build):
    s = Serve(build, None, "--no-ros")
    yield s
    assert s.alive(), s.output()  # every test below left it running
    assert s.stop() == 0


def get(url: str):
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def healthy(server) -> dict:
    status, _, body = get(server.url + "/api/health")
    assert status == 200
    return json.loads(body)


def test_the_app_is_served_with_a_strict_content_security_policy(server):
    status, headers, body = get(server.url + "/")
    assert status == 200 and b"/app.js" in body
    assert "default-src 'self'" in headers["Content-Security-Policy"]
    assert headers["X-Content-Type-Options"] == "nosniff"
    status, headers, body = get(server.url + "/app.js")
    assert status == 200 and headers["Content-Type"].startswith("text/javascript") and len(body) > 10000
    assert b"leaflet" in body.lower()  # bundled: nothing is fetched from a CDN
    for path in ("/../../etc/passwd", "/app.js/../token", "/web/token", "/journal.sqlite", "/nope"):
        assert get(server.url + path)[0] == 404


def test_the_token_file_is_readable_only_by_its_owner(server, build):
    path = build / "web" / "token"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert path.read_text().strip() == server.token


def test_a_websocket_from_another_origin_is_refused(server):
    with pytest.raises(InvalidStatus) as e:
        Client(server.ws_url, origin="http://evil.example")
    assert e.value.response.status_code == 403
    ok = Client(server.ws_url, origin=server.url)
    assert ok.welcome["type"] == "welcome" and ok.welcome["control"] is False
    ok.close()


def test_the_first_messages_are_the_palette_and_a_snapshot(server):
    c = Client(server.ws_url)
    assert [t["name"] for t in c.welcome["tasks"]] == ["Greet", "Pause"]
    assert c.welcome["tasks"][0]["tasks"][0]["capable_robots"] == ["pc1", "pc2", "pc3"]
    assert c.snapshot["type"] == "snapshot" and c.snapshot["robots"] == []
    c.close()


@pytest.mark.parametrize("data, code", [
    ("{not json", "not_json"),
    ('"a string"', "invalid"),
    (json.dumps({"v": 1, "type": "format_disk"}), "unknown_type"),
    (json.dumps({"v": 1, "type": "ping", "__proto__": {}}), "invalid"),
    (json.dumps({"v": 1, "type": "preview", "composite_tasks": [{"name": "__import__('os').system('x')",
                                                                 "lat": 0, "lng": 0}]}), "reply"),
    ("x" * 70_000, "too_large"),
    (b"\x89PNG binary", "binary"),
])
def test_malformed_messages_get_an_error_with_the_reason_and_the_server_stays_up(server, data, code):
    c = Client(server.ws_url)
    c.send_raw(data)
    m = c.recv()
    if code == "reply":  # a name is data, never code: the preview says it is unknown
        assert m["type"] == "reply" and m["preview"]["unassigned"][0]["reason"] == "unknown_task"
    else:
        assert m["type"] == "error" and m["code"] == code and m["reason"]
    assert c.request(type="ping")["ok"] is True  # the same connection goes on
    c.close()
    assert healthy(server)["ok"]


def test_a_frame_beyond_the_hard_limit_closes_only_that_connection(server):
    c = Client(server.ws_url)
    c.send_raw("x" * (2 << 20))
    with pytest.raises(ConnectionClosed) as e:
        c.recv()
    assert e.value.rcvd is not None and e.value.rcvd.code == 1009  # message too big
    other = Client(server.ws_url)
    assert other.request(type="ping")["ok"]
    other.close()


def test_control_messages_need_the_token(server):
    c = Client(server.ws_url)
    placed = [{"name": "Greet", "lat": 60.0, "lng": 5.0}]
    for msg in ({"type": "submit", "composite_tasks": placed}, {"type": "cancel", "mission": "m1"}):
        r = c.request(**msg)
        assert r["type"] == "error" and r["code"] == "unauthorized" and "token" in r["reason"]
    r = c.request(type="hello", token="wrong" * 10)
    assert r["code"] == "unauthorized"
    assert c.request(type="hello", token=server.token)["control"] is True
    r = c.request(type="submit", composite_tasks=placed)  # authorised, but this server has no robots
    assert r["code"] == "no_ros"
    r = c.request(type="submit", composite_tasks=[{"name": "Greet", "lat": 60.0, "lng": 5.0, "values": {"x": 1}}])
    assert r["type"] == "error"
    c.close()
    assert healthy(server)["refused"] >= 4


def test_a_flooding_client_is_rate_limited_then_disconnected_and_others_are_served(server):
    c = Client(server.ws_url)
    flood = json.dumps({"v": 1, "type": "ping"})
    closed = False
    try:
        for _ in range(3000):
            c.send_raw(flood)
    except ConnectionClosed:
        closed = True
    errors = []
    try:
        while True:
            m = c.recv(timeout=5)
            if m["type"] == "error":
                errors.append(m["code"])
    except (ConnectionClosed, TimeoutError):
        closed = True
    assert "rate_limited" in errors
    assert len(errors) < 20  # refusals are answered at most once a second, not echoed back per message
    assert closed
    other = Client(server.ws_url)
    assert other.request(type="ping")["ok"]
    other.close()


def test_history_and_mission_lookups_answer_from_the_journal(server):
    c = Client(server.ws_url)
    assert c.request(type="history")["history"] == []
    r = c.request(type="mission", mission="nope")
    assert r["code"] == "unknown_mission"
    c.close()


def test_a_second_server_on_a_taken_port_says_so(build, server):
    port = server.url.rsplit(":", 1)[1]
    r = subprocess.run([*TDL, "serve", str(build), "--port", port, "--no-ros"], capture_output=True, text=True,
                       timeout=60, cwd=str(REPO), env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert r.returncode == 1 and "cannot listen" in r.stderr
    other = Serve(build, None, "--no-ros", "--any-port-if-taken", port=int(port))  # as tdl sim starts it
    try:
        assert other.url != server.url and other.url.startswith("http://127.0.0.1:")
        c = Client(other.ws_url, origin=other.url)  # its Origin check knows the port it got
        assert c.request(type="ping")["ok"]
        c.close()
        with pytest.raises(InvalidStatus):
            Client(other.ws_url, origin=server.url)
    finally:
        assert other.stop() == 0


def test_serve_without_a_build_exits_2(tmp_path):
    r = subprocess.run([*TDL, "serve", str(tmp_path)], capture_output=True, text=True, timeout=60, cwd=str(REPO))
    assert r.returncode == 2 and "tdl build" in r.stderr


@pytest.mark.parametrize("text, says", [
    ("{", "not JSON"),
    ('{"composite_tasks": [], "composite_tasks": []}', "duplicate key"),
    ('{"composite_tasks": [{"name": "A", "tasks": [{"name": "t", "actions": [1]}]}]}', "not a mission bundle"),
    ('[]', "not a mission bundle"),
])
def test_serve_of_a_broken_mission_bundle_exits_2_saying_why(tmp_path, text, says):
    (tmp_path / "mission").mkdir()
    (tmp_path / "mission" / "tasks.json").write_text(text)
    r = subprocess.run([*TDL, "serve", str(tmp_path), "--no-ros"], capture_output=True, text=True, timeout=60,
                       cwd=str(REPO))
    assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr
