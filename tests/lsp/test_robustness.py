"""Garbage in, no crash out: random and mangled documents, every request at random positions (also far
beyond the end), out-of-range edits and unknown documents. The server must answer every request, log
no exception from a feature, and still give exact answers on the real workspace afterwards."""

from __future__ import annotations

import asyncio
import random

import pygls.exceptions
import pytest
from lsprotocol import types as lsp

from lsp_helpers import FIXTURE_WS

PLAY = "tasks/play.tdl"
SEED_LINES = [ln for p in sorted(FIXTURE_WS.rglob("*.tdl")) for ln in p.read_text(encoding="utf-8").split("\n")]
ALPHABET = 'abcXYZ_019 \t\t\t():,"\'=#\\\n\n\r{}[]üß𝄞⚽\u200b\x00\ufeff'


def garbage(rng: random.Random) -> str:
    kind = rng.randrange(4)
    if kind == 0:  # noise
        return "".join(rng.choice(ALPHABET) for _ in range(rng.randrange(0, 400)))
    lines = [rng.choice(SEED_LINES) for _ in range(rng.randrange(1, 40))]
    if kind == 1:  # real lines in a random order
        return "\n".join(lines)
    text = "\n".join(lines)
    for _ in range(rng.randrange(1, 30)):  # mangled: characters inserted, deleted, indentation changed
        i = rng.randrange(len(text) + 1)
        op = rng.randrange(3)
        if op == 0:
            text = text[:i] + rng.choice(ALPHABET) + text[i:]
        elif op == 1:
            text = text[:i] + text[i + rng.randrange(1, 5):]
        else:
            text = text[:i] + rng.choice(["\n\t", "\n    ", "\n", "\t\t\t"]) + text[i:]
    if kind == 3:  # a real file, truncated anywhere
        text = rng.choice(list(FIXTURE_WS.rglob("*.tdl"))).read_text(encoding="utf-8")
        text = text[: rng.randrange(len(text) + 1)]
    return text


def positions(rng: random.Random, text: str, n: int) -> list[lsp.Position]:
    lines = text.split("\n")
    out = [lsp.Position(line=10**6, character=10**6), lsp.Position(line=0, character=10**6),
           lsp.Position(line=len(lines), character=0)]
    while len(out) < n:
        line = rng.randrange(len(lines) + 2)
        width = len(lines[line]) if line < len(lines) else 3
        out.append(lsp.Position(line=line, character=rng.randrange(width + 3)))
    return out


def requests(c, uri: str, pos: lsp.Position):
    doc = lsp.TextDocumentIdentifier(uri=uri)
    diag = lsp.Diagnostic(range=lsp.Range(start=pos, end=pos), message="?", code="TDL102",
                          data={"name": "x y", "suggestions": ["a\nb"], "arguments": ["1"]})
    return [
        c.text_document_completion_async(lsp.CompletionParams(text_document=doc, position=pos)),
        c.text_document_hover_async(lsp.HoverParams(text_document=doc, position=pos)),
        c.text_document_definition_async(lsp.DefinitionParams(text_document=doc, position=pos)),
        c.text_document_references_async(lsp.ReferenceParams(
            text_document=doc, position=pos, context=lsp.ReferenceContext(include_declaration=True))),
        c.text_document_prepare_rename_async(lsp.PrepareRenameParams(text_document=doc, position=pos)),
        c.text_document_signature_help_async(lsp.SignatureHelpParams(text_document=doc, position=pos)),
        c.text_document_code_action_async(lsp.CodeActionParams(
            text_document=doc, range=lsp.Range(start=pos, end=pos), context=lsp.CodeActionContext(diagnostics=[diag]))),
    ]


def whole_document(c, uri: str):
    doc = lsp.TextDocumentIdentifier(uri=uri)
    return [
        c.text_document_document_symbol_async(lsp.DocumentSymbolParams(text_document=doc)),
        c.text_document_folding_range_async(lsp.FoldingRangeParams(text_document=doc)),
        c.text_document_semantic_tokens_full_async(lsp.SemanticTokensParams(text_document=doc)),
        c.text_document_diagnostic_async(lsp.DocumentDiagnosticParams(text_document=doc)),
    ]


async def test_garbage_documents_and_positions(session, capfd):
    rng = random.Random(20240611)
    c = session.client
    for n in range(40):
        text = garbage(rng)
        rel = f"scratch/garbage{n}.tdl"
        session.open(rel, text)
        uri = session.uri(rel)
        calls = whole_document(c, uri)
        for pos in positions(rng, text, 6):
            calls += requests(c, uri, pos)
        calls.append(c.text_document_rename_async(lsp.RenameParams(
            text_document=lsp.TextDocumentIdentifier(uri=uri), position=positions(rng, text, 4)[-1], new_name="ok_name")))
        results = await asyncio.wait_for(asyncio.gather(*calls, return_exceptions=True), 30)
        errors = [r for r in results if isinstance(r, BaseException)]
        assert errors == [], (n, text, errors)
        # semantic tokens must stay well formed whatever the text: 5 integers each, none negative
        tokens = results[2].data
        assert len(tokens) % 5 == 0 and all(x >= 0 for x in tokens), (n, text)
        # incremental edits, some of them reaching beyond the end of the text
        for _ in range(3):
            a, b = positions(rng, text, 4)[-2:]
            start, end = (a, b) if (a.line, a.character) <= (b.line, b.character) else (b, a)
            session.versions[uri] += 1
            c.text_document_did_change(lsp.DidChangeTextDocumentParams(
                text_document=lsp.VersionedTextDocumentIdentifier(uri=uri, version=session.versions[uri]),
                content_changes=[lsp.TextDocumentContentChangePartial(range=lsp.Range(start=start, end=end),
                                                                      text=rng.choice(["", "x", "\n\t", "𝄞\n"]))]))
        results = await asyncio.wait_for(asyncio.gather(*whole_document(c, uri), return_exceptions=True), 30)
        assert [r for r in results if isinstance(r, BaseException)] == [], (n, text)
        session.close(rel)
    # unknown documents are empty, not errors
    ghost = session.uri("no/such/file.tdl")
    results = await asyncio.gather(*whole_document(c, ghost), *requests(c, ghost, lsp.Position(line=3, character=3)))
    assert list(results[0]) == [] and list(results[1]) == [] and list(results[2].data) == []
    # an unknown request is answered with MethodNotFound
    with pytest.raises(pygls.exceptions.JsonRpcMethodNotFound):
        await c.protocol.send_request_async("tdl/noSuchMethod", {})
    # still alive and exact
    h = await c.text_document_hover_async(lsp.HoverParams(text_document=session.doc(PLAY),
                                                          position=session.pos(PLAY, "kickBall")))
    assert h.contents.value.startswith("```tdl\nsimpleAction kickBall()\n```")
    await asyncio.sleep(0.2)  # let the server's stderr reach us
    err = capfd.readouterr().err
    assert "Traceback" not in err and " failed" not in err, err[-3000:]
