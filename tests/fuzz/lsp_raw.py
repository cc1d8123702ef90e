"""A raw byte-level client of `tdl-lsp` over stdio, for frames and params no LSP client would send."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def frame(obj, length: int | None = None) -> bytes:
    body = json.dumps(obj).encode() if not isinstance(obj, bytes) else obj
    return f"Content-Length: {len(body) if length is None else length}\r\n\r\n".encode() + body


class RawServer:
    def __init__(self, root: Path | None = None, args: tuple[str, ...] = ()) -> None:
        env = dict(os.environ, PYTHONPATH=str(REPO))
        self.proc = subprocess.Popen([sys.executable, "-m", "tdl_lsp.server", *args], cwd=str(root or REPO), env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.messages: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        out = self.proc.stdout
        while True:
            length = None
            while True:
                line = out.readline()
                if not line:
                    self.messages.put(None)
                    return
                if line == b"\r\n":
                    break
                if line.lower().startswith(b"content-length:"):
                    length = int(line.split(b":")[1])
            self._deliver(out.read(length))

    def _deliver(self, body: bytes) -> None:
        """One message's body, as read: decoded and queued (a benchmark stamps it first)."""
        self.messages.put(json.loads(body))

    def send(self, data: bytes) -> None:
        self.proc.stdin.write(data)
        self.proc.stdin.flush()

    def request(self, id_, method: str, params) -> None:
        self.send(frame({"jsonrpc": "2.0", "id": id_, "method": method, "params": params}))

    def notify(self, method: str, params) -> None:
        self.send(frame({"jsonrpc": "2.0", "method": method, "params": params}))

    def response(self, id_, timeout: float = 30.0) -> dict:
        while True:
            msg = self.messages.get(timeout=timeout)
            assert msg is not None, "the server closed its output"
            if msg.get("id") == id_ and "method" not in msg:
                return msg

    def initialize(self, root_uri: str | None = None) -> dict:
        self.request(0, "initialize", {"processId": None, "rootUri": root_uri, "capabilities": {}})
        result = self.response(0)
        self.notify("initialized", {})
        return result

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        code = self.proc.wait(timeout=timeout)
        err = self.proc.stderr.read().decode(errors="replace")
        return code, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
