"""Helpers of the web tests: a `tdl serve` subprocess, and a small websocket client."""

from __future__ import annotations

import inspect
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from websockets.sync.client import connect

REPO = Path(__file__).resolve().parents[2]
TDL = [sys.executable, "-m", "tdl_cli.main"]
# websockets >= 17 wants connect() as a context manager unless told `legacy=True`; older ones know no flag
LEGACY = {"legacy": True} if "legacy" in inspect.signature(connect).parameters else {}
URL = re.compile(r"tdl serve: (http://[^/]+)/#token=(\S+)")


class Serve:
    """`tdl serve BUILD --port P` as a user starts it; `url`, `token` once it listens."""

    def __init__(self, build: Path, env: dict | None = None, *flags: str, port: int = 0, log: Path | None = None) -> None:
        self.log = log or build / f"serve-{time.monotonic_ns()}.log"
        self.env = dict(env or os.environ)
        self.env["PYTHONPATH"] = os.pathsep.join([str(REPO), self.env.get("PYTHONPATH", "")])
        self.proc = subprocess.Popen([*TDL, "serve", str(build), "--port", str(port), *flags], env=self.env,
                                     stdout=self.log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)
        end = time.monotonic() + 60
        while time.monotonic() < end:
            m = URL.search(self.log.read_text())
            if m:
                self.url, self.token = m.group(1), m.group(2)
                self.ws_url = self.url.replace("http://", "ws://") + "/ws"
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        self.stop()
        raise AssertionError(f"tdl serve did not start:\n{self.log.read_text()}")

    def output(self) -> str:
        return self.log.read_text()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                return self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
        return self.proc.wait(10)


class Client:
    """A websocket client of the API: `request()` waits for the reply to its id; every other
    message is kept in `seen`."""

    def __init__(self, ws_url: str, origin: str | None = None, token: str | None = None) -> None:
        headers = {"Origin": origin} if origin else None
        self.ws = connect(ws_url, additional_headers=headers, open_timeout=10, max_size=None, **LEGACY)
        self.seen: list[dict] = []
        self.next_id = 1
        self.welcome = self.recv()
        self.snapshot = self.recv()
        if token:
            assert self.request(type="hello", token=token)["control"] is True

    def recv(self, timeout: float = 10.0) -> dict:
        return json.loads(self.ws.recv(timeout=timeout))

    def send_raw(self, data) -> None:
        self.ws.send(data)

    def request(self, timeout: float = 10.0, **msg) -> dict:
        mid = self.next_id
        self.next_id += 1
        self.ws.send(json.dumps({"v": 1, "id": mid, **msg}))
        return self.reply_to(mid, timeout)

    def reply_to(self, mid, timeout: float = 10.0) -> dict:
        end = time.monotonic() + timeout
        while True:
            m = self.recv(max(0.01, end - time.monotonic()))
            if m["type"] in ("reply", "error") and m.get("id") == mid:
                return m
            self.seen.append(m)

    def wait_for(self, cond, timeout: float = 60.0) -> dict:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv(max(0.01, end - time.monotonic()))
            self.seen.append(m)
            if cond(m):
                return m
        raise TimeoutError

    def close(self) -> None:
        self.ws.close()
