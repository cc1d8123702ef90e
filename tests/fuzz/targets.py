"""Fuzz targets shared by the CI tests (hypothesis, a few seconds each) and bench/fuzz.py (as long as
asked): each `check_*` takes one generated input and raises AssertionError if a tool misbehaves on it
(an exception escaping, a range outside the document or reversed, a request left unanswered)."""

from __future__ import annotations

import asyncio
import json
import random
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SEEDS = sorted((REPO / "tests").rglob("*.tdl"))[:60]
HOSTILE = ["\v", "\f", "\r", "\r\n", "\x00", "\x1c", "\u2028", "\ufeff", "\t", "    ", "(", ")", ":", ",", '"',
           "'", "#", "[" * 50, "{", "9" * 30, "sync(", "after(", "id=", "args=(", "robot ", "compositeTask ",
           "task ", "simpleAction ", "rosNode ", "Parameters:", "setup:", "PublishedData:", "\n", "\n    ",
           "\n        ", "😀", "\udcff"[:0], "é"]


def seed_texts() -> list[str]:
    out = []
    for p in SEEDS:
        try:
            out.append(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):
            pass
    return out or ["robot r:\n    simpleAction go():\n        pass\n"]


def mutate(text: str, rng: random.Random, edits: int) -> str:
    for _ in range(edits):
        i = rng.randrange(len(text) + 1)
        op = rng.randrange(4)
        if op == 0:
            text = text[:i] + rng.choice(HOSTILE) + text[i:]
        elif op == 1:
            text = text[:i] + text[i + rng.randrange(1, 20):]
        elif op == 2:
            j = rng.randrange(len(text) + 1)
            text = text[:i] + text[min(i, j):max(i, j)] * rng.randrange(1, 4) + text[i:]
        else:
            text = text[:i] + "\n" + " " * rng.randrange(0, 13) + text[i:]
    return text


# ------------------------------------------------------------------ the core (what tdl check runs)

def check_core(text: str) -> None:
    from tdl_core import Workspace
    from tdl_core.parser import normalize_line_breaks
    from tdl_core.text import LineIndex

    ws = Workspace()
    ws.set_document("f.tdl", text)
    ws.set_document("g.tdl", text[: len(text) // 2])
    index = LineIndex(normalize_line_breaks(text))
    for d in ws.diagnostics("f.tdl")["f.tdl"]:
        assert d.range.start <= d.range.end, d
        for p in (d.range.start, d.range.end):
            assert 0 <= p.line < index.line_count and 0 <= p.column <= len(index.line_text(p.line)), (d, p)


# ------------------------------------------------------------------ the allocation instance reader

def check_instance(text: str) -> None:
    from runtime.allocation.instance import InstanceError, loads, parse_instance

    try:
        parse_instance(loads(text))
    except (json.JSONDecodeError, InstanceError):
        pass


def instance_text(rng: random.Random) -> str:
    robots = [{"name": f"r{i}", "lat": rng.uniform(-90, 90), "lng": rng.uniform(-180, 180),
               "actions": ["go"], "available": rng.random() < 0.8} for i in range(rng.randrange(4))]
    tasks = [{"id": f"c{i}", "name": "C", "lat": 0, "lng": 0, "tasks": [{"name": "t", "actions": ["go"]}]}
             for i in range(rng.randrange(3))]
    text = json.dumps({"robots": robots, "composite_tasks": tasks})
    pieces = ["[", "]", "{", "}", '"', ",", ":", "1" * rng.randrange(1, 500), "-", "e999", "NaN", "true",
              '"available": true', '"x"', "\\", "\x00", "😀"]
    for _ in range(rng.randrange(1, 6)):
        i = rng.randrange(len(text) + 1)
        text = text[:i] + rng.choice(pieces) * rng.randrange(1, 80) + text[i + rng.randrange(0, 3):]
    return text


# ------------------------------------------------------------------ the language server's message loop

class _Sink:
    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes) -> None:
        self.data += data

    def close(self) -> None:
        pass


class _Bytes:
    """The reader interface of tdl_lsp.framing over a byte string."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    async def readline(self, limit: int) -> bytes:
        from tdl_lsp.framing import FramingError
        end = self.data.find(b"\n")
        if end == -1:
            end = len(self.data) - 1
        if end + 1 > limit:
            raise FramingError("long")
        line, self.data = self.data[:end + 1], self.data[end + 1:]
        return line

    async def readexactly(self, n: int, stall: float) -> bytes:
        from tdl_lsp.framing import FramingError
        if len(self.data) < n:
            raise FramingError("short")
        body, self.data = self.data[:n], self.data[n:]
        return body


def check_frames(data: bytes) -> None:
    """Reading frames from arbitrary bytes ends in bodies, a clean end or FramingError, nothing else."""
    from tdl_lsp.framing import FramingError, read_message

    async def run() -> None:
        reader = _Bytes(data)
        for _ in range(1000):
            try:
                body = await read_message(reader)
            except FramingError:
                return
            if body is None:
                return
    asyncio.run(run())


_PROTOCOL = None


def _protocol():
    global _PROTOCOL
    if _PROTOCOL is None:
        from tdl_lsp.server import server
        sink = _Sink()
        server.protocol.set_writer(sink)
        _PROTOCOL = server.protocol, sink
    return _PROTOCOL


METHODS = ["textDocument/hover", "textDocument/definition", "textDocument/completion", "textDocument/references",
           "textDocument/documentSymbol", "textDocument/codeAction", "workspace/symbol", "textDocument/rename",
           "textDocument/semanticTokens/full", "textDocument/foldingRange", "textDocument/signatureHelp"]


def check_request(method: str, params, msg_id: int) -> None:
    """A request with arbitrary params is answered exactly once (a result or an error)."""
    from tdl_lsp.framing import handle_body

    protocol, sink = _protocol()
    sink.data = b""
    handle_body(protocol, json.dumps({"jsonrpc": "2.0", "id": msg_id, "method": method, "params": params}).encode())
    answers = [json.loads(part.split(b"\r\n\r\n", 1)[1]) for part in sink.data.split(b"Content-Length: ")[1:]]
    mine = [a for a in answers if a.get("id") == msg_id and "method" not in a]
    assert len(mine) == 1, (method, params, answers)
