"""The server's lifecycle: what it announces on initialize, and how it ends — after shutdown/exit, after
exit alone, and when its stdin is closed (the editor died). The process is spawned by hand here so
that its return code and exit time can be checked."""

from __future__ import annotations

import json
import subprocess
import time

from lsprotocol import types as lsp

from lsp_helpers import FIXTURE_WS, SERVER_CMD

EXIT_WITHIN = 5.0  # seconds


async def test_initialize_announces_every_feature(session):
    caps = session.result.capabilities
    assert session.result.server_info.name == "tdl-lsp"
    assert caps.position_encoding == lsp.PositionEncodingKind.Utf16
    assert caps.text_document_sync.change == lsp.TextDocumentSyncKind.Incremental
    assert caps.text_document_sync.open_close is True
    assert list(caps.completion_provider.trigger_characters) == ['"', "(", ",", " ", "."]
    assert list(caps.signature_help_provider.trigger_characters) == ["(", ","]
    assert caps.rename_provider.prepare_provider is True
    assert caps.definition_provider and caps.references_provider and caps.hover_provider
    assert caps.document_symbol_provider and caps.workspace_symbol_provider and caps.folding_range_provider
    assert list(caps.code_action_provider.code_action_kinds) == [lsp.CodeActionKind.QuickFix]
    assert list(caps.semantic_tokens_provider.legend.token_types) == [
        "keyword", "class", "function", "parameter", "string", "number", "variable", "struct", "method",
        "property", "namespace"]
    assert caps.semantic_tokens_provider.full is True
    assert caps.diagnostic_provider.identifier == "tdl"
    ops = caps.workspace.file_operations
    assert [f.pattern.glob for f in ops.did_rename.filters] == ["**/*.tdl"]
    assert ops.did_create and ops.did_delete


def _frame(msg: dict) -> bytes:
    body = json.dumps(msg).encode("utf-8")
    return b"Content-Length: %d\r\n\r\n" % len(body) + body


def _read(stream) -> dict:
    length = None
    while True:
        line = stream.readline()
        assert line, "the server closed its stdout"
        if line in (b"\r\n", b"\n"):
            break
        name, _, value = line.decode("ascii").partition(":")
        if name.lower() == "content-length":
            length = int(value)
    return json.loads(stream.read(length))


def _response(proc, msg_id) -> dict:
    while True:
        msg = _read(proc.stdout)
        if msg.get("id") == msg_id and "method" not in msg:
            return msg


def _spawn() -> subprocess.Popen:
    return subprocess.Popen(SERVER_CMD, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)


def _initialize(proc) -> None:
    proc.stdin.write(_frame({"jsonrpc": "2.0", "id": 1, "method": "initialize", "params": {
        "processId": None, "rootUri": FIXTURE_WS.as_uri(), "capabilities": {}}}))
    proc.stdin.flush()
    assert "capabilities" in _response(proc, 1)["result"]
    proc.stdin.write(_frame({"jsonrpc": "2.0", "method": "initialized", "params": {}}))
    proc.stdin.write(_frame({"jsonrpc": "2.0", "id": 2, "method": "textDocument/hover", "params": {
        "textDocument": {"uri": (FIXTURE_WS / "tasks/play.tdl").as_uri()}, "position": {"line": 8, "character": 3}}}))
    proc.stdin.flush()
    hover = _response(proc, 2)["result"]  # it answers: the workspace was indexed and is queried
    # (no capabilities declared: no Markdown either)
    assert hover["contents"] == {"kind": "plaintext", "value": "simpleAction kickBall()\n\nImplemented by: drone, "
                                                               "turtlebot\n\nTask shot_ball can be performed by: "
                                                               "drone, turtlebot"}


def _wait(proc) -> tuple[int, float]:
    t0 = time.monotonic()
    try:
        rc = proc.wait(timeout=EXIT_WITHIN)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError(f"the server did not exit within {EXIT_WITHIN} s") from None
    return rc, time.monotonic() - t0


def test_shutdown_then_exit_ends_with_code_0():
    proc = _spawn()
    _initialize(proc)
    proc.stdin.write(_frame({"jsonrpc": "2.0", "id": 3, "method": "shutdown"}))
    proc.stdin.flush()
    assert _response(proc, 3) == {"jsonrpc": "2.0", "id": 3, "result": None}
    proc.stdin.write(_frame({"jsonrpc": "2.0", "method": "exit"}))
    proc.stdin.flush()
    rc, _ = _wait(proc)
    assert rc == 0


def test_exit_without_shutdown_ends_with_code_1():
    proc = _spawn()
    _initialize(proc)
    proc.stdin.write(_frame({"jsonrpc": "2.0", "method": "exit"}))
    proc.stdin.flush()
    rc, _ = _wait(proc)
    assert rc == 1  # as the specification asks


def test_closing_stdin_ends_the_server():
    proc = _spawn()
    _initialize(proc)
    proc.stdin.close()  # the editor went away without a word
    rc, _ = _wait(proc)
    assert rc == 0
    assert proc.stdout.read() == b""  # nothing half-written after the end


def test_closing_stdin_before_initialize_ends_the_server():
    proc = _spawn()
    proc.stdin.close()
    rc, _ = _wait(proc)
    assert rc == 0
