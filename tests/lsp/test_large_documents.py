"""The shortcuts a keystroke in a 5 MB document takes (issue 13) give what the whole computation gives."""

from __future__ import annotations

import json
import random

import pytest
from lsprotocol import types as lsp

from tdl_core import Workspace
from tdl_core.diagnostics import Diagnostic, Severity, sort_key, sorted_diagnostics
from tdl_core.incremental import IncrementalParser, at_text_lines
from tdl_core.text import Position, Range
from tdl_lsp import python_code
from tdl_lsp.server import TdlServer
from tdl_lsp.state import ServerState, _lint_key, _merged


def _diagnostic(rnd: random.Random, lines: int = 5) -> Diagnostic:
    a = Position(rnd.randint(0, lines), rnd.randint(0, 3))
    b = Position(a.line + rnd.randint(0, 1), rnd.randint(0, 3))
    return Diagnostic(rnd.choice(["TDL001", "TDL204", "TDL101"]), rnd.choice(list(Severity)), rnd.choice("abc"),
                      rnd.choice(["f", "f", "g"]), Range(a, b))


def _same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


def test_sorted_diagnostics_and_the_lint_merge_are_the_plain_sorts():
    rnd = random.Random(1)
    for _ in range(1500):
        ds = [_diagnostic(rnd) for _ in range(rnd.randint(0, 30))]
        base = sorted(ds, key=sort_key)
        assert _same(sorted_diagnostics(ds), base)  # the same objects in the same order, ties included
        mine = [d for d in base if d.file == "f"]
        extra = [_diagnostic(rnd) for _ in range(rnd.randint(1, 5))]
        assert _same(_merged(mine, extra), sorted(mine + extra, key=_lint_key))
        assert _same(_merged(base, extra), sorted(base + extra, key=_lint_key))


def _robot(rnd: random.Random, i: int) -> str:
    body = rnd.choice(["import os\n        return y\n", "pass\n", "x = 1\n", f"return undefined_{i}\n"])
    setup = "    setup:\n        import math\n" if rnd.random() < 0.3 else ""
    return (f"robot r{i}:\n{setup}    simpleAction a{i % 3}(x):\n        {body}"
            "    simpleAction b(q):\n        return q + math\n")


def _edit(rnd: random.Random, blocks: list[str]) -> None:
    k = rnd.randrange(len(blocks))
    op = rnd.random()
    if op < 0.15:  # a line break: the robots after it move
        blocks[k] = blocks[k].replace("\n", "\n\n", 1)
    elif op < 0.6:
        blocks[k] = blocks[k].replace("return", rnd.choice(["return", "return zz +", "import sys;return"]), 1)
    elif op < 0.8:
        blocks[k] = _robot(rnd, rnd.randint(0, 99))
    elif op < 0.9:
        blocks.insert(k, _robot(rnd, rnd.randint(0, 99)))
    elif len(blocks) > 1:
        del blocks[k]


@pytest.mark.parametrize("budgeted", [False, True])
def test_linting_an_edit_gives_what_the_whole_lint_gives(monkeypatch, budgeted):
    """python_code._lint_edit (only the robots an edit changed), with the lint complete or still going
    on a budget at a time, ends with the warnings of one unbudgeted lint of the last version."""
    if budgeted:
        monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 5)
        monkeypatch.setattr(python_code, "LINT_BUDGET_S", 0.0)  # one block per call
    rnd = random.Random(3)
    uri = "file:///t.tdl"
    edits = moves = pending_moves = 0
    for _ in range(20):
        blocks = [_robot(rnd, i) for i in range(rnd.randint(3, 30))]
        parser = IncrementalParser()
        python_code._LINTED.clear()
        doc = parser.parse(uri, "".join(blocks))
        got = python_code.lint_document(doc)
        for _ in range(12):
            for _ in range(rnd.randint(0, 3) if budgeted else 0):
                if python_code.lint_pending([uri]):
                    python_code.lint_more(doc)
            _edit(rnd, blocks)
            doc = parser.parse(uri, "".join(blocks))
            moved = parser.moves.get(uri)
            was_pending = python_code.lint_pending([uri])
            got = python_code.lint_document(doc, moved[0] if moved else None)
            edits += python_code._LINTED[uri].edits > 0
            moves += moved is not None and python_code._LINTED[uri].edits > 0
            pending_moves += moved is not None and was_pending and python_code._LINTED[uri].edits > 0
        while python_code.lint_pending([uri]):
            got = python_code.lint_document(doc)
        python_code._LINTED.clear()
        monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 10**9)
        assert got == python_code.lint_document(doc)
        if budgeted:
            monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 5)
    assert edits > 50 and moves > 10  # the shortcut was taken, with robots moved too
    assert pending_moves > 3 if budgeted else pending_moves == 0  # (moved while a lint was still pending)


@pytest.mark.parametrize("labelled", [False, True], ids=["text-lines", "labelled"])
def test_an_edited_workspace_index_is_a_fresh_one(monkeypatch, labelled):
    """_DocIndex.impls, _Index.robots_by_name and the capability sets updated for the robots an edit
    changed (or moved) are those a fresh Workspace builds (the same lists, in the same order);
    labelled (every document's blocks at labels), at the lines the labels stand for."""
    from tdl_core import workspace as W

    rnd = random.Random(5)
    used = {"capability": 0}
    after_edit = W._capability_after_edit

    def counting(*args):
        used["capability"] += 1
        return after_edit(*args)

    monkeypatch.setattr(W, "_capability_after_edit", counting)

    def robot() -> str:
        acts = "".join(f"    simpleAction {rnd.choice('abcd')}{rnd.randint(0, 3)}(x{'' if rnd.random() < .5 else ', y'}):\n"
                       "        return x\n" for _ in range(rnd.randint(1, 3)))
        return f"robot r{rnd.randint(0, 12)}:\n{acts}"

    def view(ws: Workspace):
        ix = ws._index

        def line(file: str, n: int) -> int:
            line_map = ws.document(file).line_map
            return n if line_map is None else line_map.real(n)

        key = lambda r: (r.file, line(r.file, r.range.start.line))  # noqa: E731
        return ({k: [(key(r), a.name, line(r.file, a.range.start.line)) for r, a in v] for k, v in ix.impls.items() if v},
                {k: [key(r) for r in v] for k, v in ix.robots_by_name.items()},
                {k: sorted(v) for k, v in ix.capability.items()}, ix.action_names,
                [(d.file, d.code, d.message, line(d.file, d.range.start.line), d.range.start.column,
                  line(d.file, d.range.end.line), d.range.end.column) for d in ws.all_diagnostics()])

    for _ in range(30):
        files = {f"file:///f{k}.tdl": [robot() for _ in range(rnd.randint(1, 12))] for k in range(rnd.randint(1, 3))}
        files["file:///t.tdl"] = ["compositeTask C():\n    task t():\n        a1(x):\n    task u():\n        b2(x, y):\n"]
        ws = Workspace(labelled_above=0 if labelled else None)
        for f, bl in files.items():
            ws.set_document(f, "".join(bl))
        ws.all_diagnostics()
        for _ in range(10):
            f = rnd.choice([k for k in files if not k.endswith("t.tdl")])
            bl = files[f]
            k = rnd.randrange(len(bl))
            op = rnd.random()
            if op < 0.4:
                bl[k] = bl[k].replace("return x", rnd.choice(["return x + 1", "return x"]), 1)
            elif op < 0.5:  # a line break: the robots after it move
                bl[k] = bl[k].replace("\n", "\n\n", 1)
            elif op < 0.8:
                bl[k] = robot()
            elif op < 0.9:
                bl.insert(k, robot())
            elif len(bl) > 1:
                del bl[k]
            ws.set_document(f, "".join(bl))
            fresh = Workspace()
            for g in files:
                fresh.set_document(g, ws.document(g).text)
            assert view(ws) == view(fresh)
    assert used["capability"] > 30


def test_the_publish_sends_what_pygls_sends():
    ls = TdlServer()
    sent = []

    class Writer:
        def write(self, data: bytes) -> None:
            sent.append(data)

    ls.protocol.set_writer(Writer())
    rng = lsp.Range(start=lsp.Position(line=1, character=2), end=lsp.Position(line=1, character=5))
    diags = [lsp.Diagnostic(range=rng, message='m "\u00e9" \\ ', severity=lsp.DiagnosticSeverity.Error, code="TDL001",
                            source="tdl", data={"a": [1]}, tags=[lsp.DiagnosticTag.Unnecessary],
                            related_information=[lsp.DiagnosticRelatedInformation(
                                location=lsp.Location(uri="file:///x", range=rng), message="r")]),
             lsp.Diagnostic(range=rng, message="plain", severity=lsp.DiagnosticSeverity.Hint, source="tdl")]
    uri = 'file:///a%20"diagnostics": [].tdl'
    for version in (None, 3):
        for ds in ([], diags, diags):
            ls.publish_diagnostics(uri, ds, version)
            ls.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(uri=uri, diagnostics=ds, version=version))
            (head_a, body_a), (head_b, body_b) = (m.split(b"\r\n\r\n", 1) for m in sent[-2:])
            assert head_a == head_b
            assert json.loads(body_a) == json.loads(body_b)


def test_a_lint_round_that_finds_nothing_new_changes_nothing(monkeypatch):
    monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 5)
    monkeypatch.setattr(python_code, "LINT_BUDGET_S", 0.0)
    python_code._LINTED.clear()
    s = ServerState()
    uri = "file:///tmp/quiet.tdl"
    text = "".join(f"robot r{i}:\n    simpleAction a{i}(x):\n        return x\n" for i in range(20))
    text += "robot loud:\n    simpleAction b(x):\n        return nowhere\n"
    s.open.add(uri)
    s.set_text(uri, text)
    s.changed_diagnostics(force=[uri])
    rounds = []
    while python_code.lint_pending([uri]):
        rounds.append(s.lint_more())
    assert rounds[-1] is True and not any(rounds[:-1])  # only the round that linted `loud` found one
    assert [d.code for d in s.changed_diagnostics()[uri]] == ["TDL204"]


def test_a_change_is_applied_as_pygls_applies_it():
    from pygls.workspace.position_codec import PositionCodec
    from pygls.workspace.text_document import TextDocument

    from tdl_lsp.text_sync import FastTextDocument

    rnd = random.Random(7)
    # (the second: mostly ASCII lines, whose columns are converted without pygls's loop, and longer
    # runs of edits, each on the text the previous one spliced)
    for alphabet, edits in ((["a", "b", " ", "\n", "\n", "é", "😋"], 5), (["a", "b", " ", "\n", "x"] * 6 + ["é"], 20)):
        for encoding in ("utf-16", "utf-8", "utf-32"):
            codec = PositionCodec(encoding=encoding)
            for _ in range(100):
                text = "".join(rnd.choice(alphabet) for _ in range(rnd.randint(0, 60)))
                if rnd.random() < 0.1:
                    text += rnd.choice(["\r\n", "\r", "\v", "\u2028"])  # other line breaks: pygls's way
                plain = TextDocument("file:///p", text, sync_kind=lsp.TextDocumentSyncKind.Incremental,
                                     position_codec=codec)
                fast = FastTextDocument("file:///p", text, sync_kind=lsp.TextDocumentSyncKind.Incremental,
                                        position_codec=codec)
                for _ in range(edits):
                    n = plain.source.count("\n") + 2
                    a = lsp.Position(line=rnd.randint(0, n), character=rnd.randint(0, 8))
                    b = lsp.Position(line=max(a.line + rnd.randint(-1, 2), 0), character=rnd.randint(0, 8))
                    new = "".join(rnd.choice(alphabet) for _ in range(rnd.randint(0, 4)))

                    def change():
                        return lsp.TextDocumentContentChangePartial(
                            range=lsp.Range(start=lsp.Position(line=a.line, character=a.character),
                                            end=lsp.Position(line=max(b.line, 0), character=b.character)), text=new)

                    plain.apply_change(change())
                    fast.apply_change(change())
                    assert fast.source == plain.source


def _large_robot(rnd: random.Random, i: int) -> str:
    kind = rnd.random()
    if kind < 0.3:  # an error in the robot (recovery)
        return f"robot r{i}:\n    simpleAction go()\n        pass\n    simpleAction ok{i}():\n        pass\n"
    if kind < 0.4:
        return f"robot r{i % 7}:\n    setup:\n        import math\n    simpleAction a{i % 5}(x, x):\n        return (\n"
    return (f"robot r{i}:\n    PublishedData:\n        lat: \"lat\"\n    simpleAction a{i % 5}(x, y):\n"
            f"        z = x + y\n        return z\n    simpleAction b{i % 3}():\n        pass\n")


@pytest.mark.parametrize("labelled", [False, True], ids=["text-lines", "labelled"])
def test_a_large_edited_document_is_what_a_fresh_workspace_makes_of_it(monkeypatch, labelled):
    """The splices a keystroke in a large document takes - the incremental parse from the last
    version's blocks, the remembered robot checks, the sorted list, the LSP conversions and their JSON
    kept at both ends - give what a fresh, non-incremental workspace and a fresh conversion give, on
    random edits (typed characters, new lines, deletions across blocks, pasted robots). Labelled
    (every document's blocks at labels, tdl_core.text.LineMap), the model converted to text lines is."""
    from pygls.protocol import default_converter

    from tdl_core import checks, diagnostics, incremental
    from tdl_core.parser import parse_document

    unstructure = default_converter().unstructure
    used = {"parse": 0, "sort": 0}
    parse_edit, sorted_after_parts = IncrementalParser._parse_edit, diagnostics.sorted_after_parts

    def counting_parse(self, *args):
        out = parse_edit(self, *args)
        used["parse"] += out is not None
        return out

    def counting_sort(*args):
        out = sorted_after_parts(*args)
        used["sort"] += out is not None
        return out

    monkeypatch.setattr(IncrementalParser, "_parse_edit", counting_parse)
    monkeypatch.setattr("tdl_core.workspace.sorted_after_parts", counting_sort)
    rnd = random.Random(13)
    uri = "file:///big.tdl"
    tasks = "file:///tasks.tdl"
    task_text = "compositeTask C():\n    task t():\n        a1(x, y):\n    task u():\n        go():\n"
    for _ in range(2):
        state = ServerState(labelled_above=0 if labelled else 10 ** 9)
        state.python_warnings = False

        def text_range(file: str, rng: Range) -> Range:
            line_map = state.ws.document(file).line_map
            return rng if line_map is None else line_map.real_range(rng)

        text = "".join(_large_robot(rnd, i) for i in range(rnd.randint(120, 200)))
        state.set_text(tasks, task_text)
        state.open.add(uri)
        state.set_text(uri, text)
        state.changed_diagnostics(force=[uri])
        for _ in range(20):
            op = rnd.random()
            at = rnd.randrange(len(text))
            if op < 0.55:
                text = text[:at] + rnd.choice("zx(:\" ") + text[at:]
            elif op < 0.7:
                text = text[:at] + "\n" + text[at:]
            elif op < 0.85:
                text = text[:at] + text[at + rnd.randint(1, 40):]
            else:
                at = text.find("robot", at)
                at = at if at != -1 else len(text)
                text = text[:at] + _large_robot(rnd, rnd.randint(0, 999)) + text[at:]
            state.set_text(uri, text, lazy=True)
            published = state.changed_diagnostics(force=[uri])[uri]
            doc = at_text_lines(state.ws.document(uri))  # (the same document when it is not labelled)
            whole = parse_document(uri, text)
            assert doc.robots == whole.robots and doc.composite_tasks == whole.composite_tasks
            assert sorted(doc.diagnostics, key=repr) == sorted(whole.diagnostics, key=repr)
            checks.remember_robot_checks(False)
            try:
                fresh = Workspace(incremental=False)
                fresh.set_document(tasks, task_text)
                fresh.set_document(uri, text)
                want = fresh.diagnostics()
            finally:
                checks.remember_robot_checks()
            got = state.ws.diagnostics()
            assert [(d.code, d.message, text_range(d.file, d.range), tuple((r.file, text_range(r.file, r.range), r.message)
                                                                          for r in d.related)) for d in got[uri]] == \
                [(d.code, d.message, d.range, tuple((r.file, r.range, r.message) for r in d.related)) for d in want[uri]]
            assert got[tasks] == want[tasks]
            lines = state.lines(uri)
            converted = [state._lsp_diagnostic(d, lines) for d in state.file_diagnostics(uri)]
            assert [unstructure(d) for d in published] == [unstructure(d) for d in converted]
            assert state.diagnostics_json(uri, published, unstructure) == [json.dumps(unstructure(d)) for d in published]
            assert (state.ws.document(uri).line_map is not None) == labelled
    assert used["parse"] > 25 and used["sort"] > 12  # the shortcuts were the ones compared, mostly


def test_a_diagnostic_json_is_what_cattrs_and_json_give():
    """state.diagnostic_json's template (the usual diagnostic) writes json.dumps(unstructure(d)),
    byte for byte; the others go through cattrs."""
    from pygls.protocol import default_converter

    from tdl_lsp.state import diagnostic_json

    unstructure = default_converter().unstructure
    rnd = random.Random(2)
    for _ in range(400):
        rng = lsp.Range(start=lsp.Position(line=rnd.randint(0, 10**6), character=rnd.randint(0, 300)),
                        end=lsp.Position(line=rnd.randint(0, 10**6), character=rnd.randint(0, 300)))
        message = "".join(rnd.choice(['a', ' ', '"', '\\', '\u00e9', '\n', '\t', "'", '\U0001f600', '\x01'])
                          for _ in range(rnd.randint(0, 12)))
        extra = rnd.choice([{}, {}, {"tags": [lsp.DiagnosticTag.Unnecessary]}, {"data": {"a": 1}},
                            {"code": 7}, {"related_information": []}])
        d = lsp.Diagnostic(range=rng, message=message, severity=rnd.choice(list(lsp.DiagnosticSeverity)),
                           **{"code": rnd.choice(["TDL001", "TDL301"]), "source": "tdl", **extra})
        assert diagnostic_json(d, unstructure) == json.dumps(unstructure(d))


def test_a_sorted_list_after_an_edit_is_the_plain_sort():
    """diagnostics.sorted_after_parts (a few diagnostics taken out of the last sorted list, a few put
    in, found part by part) gives sorted_diagnostics of the new parts' concatenation, ties included,
    or None."""
    from tdl_core.diagnostics import sorted_after_parts

    rnd = random.Random(7)
    spliced = many = 0
    for trial in range(750):
        size = 1 if trial % 5 else 6  # (every fifth: long lists and tens of changes, merged in one pass)
        spread = 5 if size == 1 else 100_000  # (few ties among many)
        old = ([_diagnostic(rnd, spread) for _ in range(rnd.randint(0, 60 * size))],
               [_diagnostic(rnd, spread) for _ in range(rnd.randint(0, 30 * size))])
        new = (list(old[0]), list(old[1]))
        for _ in range(rnd.randint(0, 4) if size == 1 else rnd.randint(90, 160)):
            part = new[rnd.randrange(2)]
            op, k = rnd.random() * (1 if size == 1 else 0.8), rnd.randint(0, len(part))
            if op < 0.4 and k < len(part):
                part[k] = _diagnostic(rnd, spread)
            elif op < 0.7:
                part.insert(k, _diagnostic(rnd, spread))
            elif op < 0.8 and k < len(part):
                del part[k]
            elif op < 0.9 and new[0] and new[1]:
                new[1].insert(0, new[0].pop())  # (a kept one moved to the other part)
            elif len(part) > 2:
                part[0], part[-1] = part[-1], part[0]  # (kept ones in another order)
        got = sorted_after_parts(old, sorted_diagnostics(old[0] + old[1]), new)
        if got is not None:
            assert _same(got, sorted_diagnostics(new[0] + new[1]))
            spliced += old != new
            many += size > 1
    assert spliced > 150 and many > 20


def test_the_documented_tdl003_is_what_the_server_says():
    """docs/diagnostics.md's TDL003 example: 60k diagnostics, one every 4 lines at column 5."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md").read_text(encoding="utf-8")
    documented = doc.split("## TDL003", 1)[1].split("```\n", 2)[1].strip()
    state = ServerState()
    diags = [Diagnostic("TDL001", Severity.ERROR, "syntax error", "big.tdl", Range(Position(4 * k + 1, 4), Position(4 * k + 1, 9)))
             for k in range(60_000)]
    shown = state.shown("big.tdl", diags)
    assert len(shown) == 1001 and shown[:1000] == diags[:1000]
    d = shown[-1]
    line = f"{d.file}:{d.range.start.line + 1}:{d.range.start.column + 1}: {d.severity.value}: {d.message} [{d.code}]"
    assert line == documented
    assert state.shown("big.tdl", diags)[-1] is d  # the same object while nothing changed
    assert state.shown("big.tdl", diags[:1000]) == diags[:1000]
