"""The language server always answers: bad params get -32602 with the reason; a malformed frame ends
the server with one line on stderr and a non-zero exit (never a live, deaf server)."""

from __future__ import annotations

import pytest

from .lsp_raw import REPO, RawServer, frame

DOC = "file:///tmp/tdl-h13/a.tdl"
TEXT = "robot r:\n    simpleAction go():\n        pass\n"


@pytest.fixture
def server():
    s = RawServer()
    s.initialize()
    s.notify("textDocument/didOpen", {"textDocument": {"uri": DOC, "languageId": "tdl", "version": 1, "text": TEXT}})
    yield s
    s.kill()


BAD_PARAMS = [
    ("textDocument/hover", {"textDocument": {"uri": DOC}, "position": {"line": -1, "character": 0}}, "position"),
    ("textDocument/hover", {"textDocument": {"uri": DOC}, "position": {"line": 2**31, "character": 0}}, "position"),
    ("textDocument/definition", {"textDocument": {"uri": DOC}, "position": None}, "position"),
    ("textDocument/completion", {"textDocument": None, "position": {"line": 0, "character": 0}}, "text_document"),
    ("textDocument/references", {"textDocument": {"uri": DOC}, "position": {"line": "0", "character": 0},
                                 "context": {"includeDeclaration": True}}, None),  # cattrs reads "0" as 0
    ("textDocument/codeAction", {"textDocument": {"uri": DOC}, "range": None,
                                 "context": {"diagnostics": []}}, "range"),
    ("workspace/symbol", {"query": None}, None),  # lsprotocol lets a null query through: answered []
    ("textDocument/hover", None, "params"),
]


def test_every_bad_request_is_answered_with_invalid_params(server):
    for i, (method, params, field) in enumerate(BAD_PARAMS, start=1):
        server.request(i, method, params)
    for i, (method, params, field) in enumerate(BAD_PARAMS, start=1):
        reply = server.response(i)
        if field is None:
            assert "result" in reply, reply
            continue
        assert reply["error"]["code"] == -32602, (method, params, reply)
        assert method in reply["error"]["message"] and field in reply["error"]["message"], reply
    # and the server still works
    server.request(99, "textDocument/hover", {"textDocument": {"uri": DOC}, "position": {"line": 1, "character": 18}})
    assert "error" not in server.response(99)
    server.request(100, "shutdown", None)
    server.response(100)
    server.notify("exit", None)
    code, err = server.finish()
    assert code == 0, err


def test_a_body_that_is_not_json_is_a_parse_error_and_the_server_goes_on(server):
    server.send(frame(b"{not json"))
    server.send(frame(b"[1, 2]"))
    assert server.response(None)["error"]["code"] == -32700
    assert server.response(None)["error"]["code"] == -32600
    server.request(7, "workspace/symbol", {"query": "r"})
    assert "result" in server.response(7)


MALFORMED = {
    "huge length": b"Content-Length: 99999999999999999999\r\n\r\n{}",
    "length above the limit": b"Content-Length: 999999999999\r\n\r\n{}",
    "negative length": b"Content-Length: -5\r\n\r\n{}",
    "non-numeric length": b"Content-Length: abc\r\n\r\n{}",
    "no length": b"Content-Type: application/json\r\n\r\n{}",
    "LF-only header": b"Content-Length: 2\n\n{}",
    "binary garbage": bytes(range(256)) * 4,
    "too short a length": frame({"jsonrpc": "2.0", "id": 5, "method": "workspace/symbol", "params": {"query": ""}},
                                length=20) + b"x" * 10,
    "too long a length": frame({"jsonrpc": "2.0", "id": 5, "method": "workspace/symbol", "params": {"query": ""}},
                               length=10_000),
    "endless header line": b"X" * 20000,
}


@pytest.fixture
def bare_server():
    s = RawServer()  # not even initialized: the framing comes first
    yield s
    s.kill()


@pytest.mark.parametrize("data", list(MALFORMED.values()), ids=list(MALFORMED))
def test_a_malformed_frame_ends_the_server_with_one_line(bare_server, data):
    server = bare_server
    server.send(data)
    code, err = server.finish()
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.startswith("tdl-lsp:")]
    assert len(lines) == 1 and "malformed message from the client" in lines[0], err
    assert "Traceback" not in err


def test_an_internal_error_is_published_as_a_diagnostic_with_what_could_be_computed(monkeypatch):
    from tdl_core import checks
    from tdl_lsp.state import ServerState

    state = ServerState()
    state.set_text("file:///w/ok.tdl", "robot r:\n    simpleAction go():\n        pass\n")
    state.set_text("file:///w/bad.tdl", "robot s:\n    simpleAction go(:\n        pass\n")
    real = checks.check_document

    def boom(doc):
        if doc.file.endswith("bad.tdl"):
            raise RecursionError("planted")
        return real(doc)
    monkeypatch.setattr(checks, "check_document", boom)
    state.set_text("file:///w/bad.tdl", "robot s:\n    simpleAction go(:\n        pass\n    x\n", lazy=True)
    out = state.changed_diagnostics()
    [internal] = [d for d in out["file:///w/bad.tdl"] if d.code == "TDL000"]
    assert "internal error while checking this file: RecursionError: planted" in internal.message
    assert not [d for d in out.get("file:///w/ok.tdl", []) if d.code == "TDL000"]
    # the workspace checks failing: every file keeps its own diagnostics, plus the internal error
    monkeypatch.setattr(checks, "check_workspace", lambda ws: 1 / 0)
    state.set_text("file:///w/ok.tdl", "robot r:\n    simpleAction go(a, a):\n        pass\n", lazy=True)
    out = state.changed_diagnostics()
    codes = sorted(d.code for d in out["file:///w/ok.tdl"])
    assert codes == ["TDL000", "TDL101"], codes
    assert "ZeroDivisionError" in [d for d in out["file:///w/ok.tdl"] if d.code == "TDL000"][0].message
    monkeypatch.undo()
    state.set_text("file:///w/bad.tdl", "robot s:\n    simpleAction go():\n        pass\n", lazy=True)
    out = state.changed_diagnostics()
    assert not [d for ds in out.values() for d in ds if d.code == "TDL000"]


def test_a_root_like_the_file_system_root_is_not_indexed():
    from tdl_lsp import indexing

    assert indexing.too_broad("/") and indexing.too_broad(str(__import__("pathlib").Path.home()))
    assert indexing.too_broad(str(REPO)) is None
    budget = indexing.Budget(files=2)
    assert budget.take(__file__) and budget.take(__file__) and not budget.take(__file__)
    assert budget.exceeded == "more than 2 .tdl files"


def test_initialize_on_file_root_answers_quickly_and_indexes_nothing():
    s = RawServer()
    try:
        s.request(0, "initialize", {"processId": None, "rootUri": "file:///", "capabilities": {
            "window": {"workDoneProgress": True}}})
        s.response(0)
        s.notify("initialized", {})
        s.request(1, "workspace/symbol", {"query": ""})
        assert s.response(1, timeout=20)["result"] == []
    finally:
        s.kill()


def test_a_request_with_a_key_twice_is_refused(server):
    server.send(frame(b'{"jsonrpc": "2.0", "id": 3, "method": "workspace/symbol", "params": {"query": "a", "query": 1}}'))
    reply = server.response(3)
    assert reply["error"]["code"] == -32600 and "'query' appears more than once" in reply["error"]["message"]


def test_over_tcp_bad_params_are_answered_and_a_malformed_frame_ends_the_server():
    import json
    import os
    import socket
    import subprocess
    import sys
    import time

    port = 20000 + os.getpid() % 20000
    proc = subprocess.Popen([sys.executable, "-m", "tdl_lsp.server", "--tcp", "--port", str(port)], cwd=str(REPO),
                            env=dict(os.environ, PYTHONPATH=str(REPO)), stderr=subprocess.PIPE)
    try:
        for _ in range(100):
            try:
                sock = socket.create_connection(("127.0.0.1", port))
                break
            except OSError:
                time.sleep(0.1)
        sock.settimeout(30)
        sock.sendall(frame({"jsonrpc": "2.0", "id": 1, "method": "textDocument/hover", "params": {
            "textDocument": {"uri": DOC}, "position": {"line": -1, "character": 0}}}))
        data = b""
        while b"-32602" not in data:
            chunk = sock.recv(65536)
            assert chunk, data
            data += chunk
        sock.sendall(b"Content-Length: abc\r\n\r\n")
        while sock.recv(65536):  # the server closes the connection
            pass
        assert proc.wait(timeout=30) == 2
        assert "malformed message from the client" in proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
