"""Features while the text is being edited: typing keystroke by keystroke, quick fixes for what was just
typed, tokens of freshly typed lines, and clients without Markdown or snippet support."""

from __future__ import annotations

import pytest
from lsprotocol import types as lsp

from lsp_helpers import apply_edits, summary
from tdl_core import Workspace

PLAY, ENT, TEAM = "tasks/play.tdl", "tasks/entertain.tdl", "robots/team.tdl"


async def test_typing_a_reference_keystroke_by_keystroke(session):
    session.open(PLAY)
    await session.diagnostics(PLAY, version=1)
    end = session.pos(PLAY, 'kickBall(after("1")):', len('kickBall(after("1")):'))
    session.edit(PLAY, lsp.Range(start=end, end=end), "\n\t\t")
    for ch in "jum":  # three keystrokes, each its own didChange, as an editor sends them
        at = lsp.Position(line=end.line + 1, character=2 + ("jum".index(ch)))
        session.edit(PLAY, lsp.Range(start=at, end=at), ch)
    cursor = lsp.Position(line=end.line + 1, character=5)
    result = await session.client.text_document_completion_async(lsp.CompletionParams(
        text_document=session.doc(PLAY), position=cursor))
    assert "jumpToGoal" in [i.label for i in result.items]
    # the half-typed name is a syntax error in the latest version at least
    v = session.versions[session.uri(PLAY)]
    diags = await session.diagnostics(PLAY, version=v)
    assert [d.code for d in diags] == ["TDL001"] and diags[0].range.start.line == end.line + 1
    for ch in "pToGoal():":
        at = lsp.Position(line=end.line + 1, character=len(session.text(PLAY).split("\n")[end.line + 1]))
        v = session.edit(PLAY, lsp.Range(start=at, end=at), ch)
    # now shot_ball needs jumpToGoal, which only turtlebot has: both tasks need turtlebot (TDL108)
    diags = await session.diagnostics(PLAY, version=v)
    assert summary(diags) == [("TDL108", 1, 14)]
    assert diags[0].severity == lsp.DiagnosticSeverity.Warning
    assert session.text(PLAY).endswith('kickBall(after("1")):\n\t\tjumpToGoal():\n')
    # versions were published in order, and the last one is the last version sent
    versions = [p.version for p in session.client.published if p.uri == session.uri(PLAY) and p.version]
    assert versions == sorted(versions) and versions[-1] == v


async def test_quick_fix_stub_takes_the_arguments_of_the_reference(session):
    text = session.path(ENT).read_text().replace("\t\tkikBall():", '\t\tkikBall(args=("a", 2)):\n\t\tspinAround(lat,lng):')
    session.open(ENT, text)
    diags = await session.diagnostics(ENT, version=1)
    assert summary(diags) == [("TDL102", 10, 2), ("TDL102", 11, 2)]
    stubs = {}
    for d in diags:
        actions = await session.client.text_document_code_action_async(lsp.CodeActionParams(
            text_document=session.doc(ENT), range=d.range, context=lsp.CodeActionContext(diagnostics=[d])))
        drone = next(a for a in actions if a.title.endswith("in robot drone"))
        (uri, edits), = drone.edit.changes.items()
        stubs[d.data["name"]] = edits[0].new_text
        assert session.rel(uri) == TEAM
    assert stubs == {"kikBall": "\n\n    simpleAction kikBall(arg1, arg2):\n        pass",
                     "spinAround": "\n\n    simpleAction spinAround(lat, lng):\n        pass"}
    # both stubs applied, one after the other: every reference resolves, with the right arity
    team = session.path(TEAM).read_text()
    for name in ("kikBall", "spinAround"):
        robot_end = lsp.Position(line=len(team.rstrip("\n").split("\n")) - 1,
                                 character=len(team.rstrip("\n").split("\n")[-1]))
        team = apply_edits(team, [lsp.TextEdit(range=lsp.Range(start=robot_end, end=robot_end), new_text=stubs[name])])
    ws = Workspace()
    for rel, t in ((TEAM, team), (ENT, text), (PLAY, session.path(PLAY).read_text()),
                   ("robots/turtlebot.tdl", session.path("robots/turtlebot.tdl").read_text())):
        ws.set_document(rel, t)
    assert [(d.code, d.file) for d in ws.all_diagnostics()] == [("TDL301", TEAM)]  # takeOff, still unused


async def test_tokens_of_typed_lines_ignore_keywords_in_strings_and_comments(session):
    rel = "tasks/new.tdl"
    session.open(rel, 'compositeTask C(lat,lng):  # a task after id\n\ttask t():\n'
                      '\t\tprint_(args=("task after id", "sync"), id="x"):\n')
    legend = session.result.capabilities.semantic_tokens_provider.legend
    got = await session.client.text_document_semantic_tokens_full_async(
        lsp.SemanticTokensParams(text_document=session.doc(rel)))
    data, out, line, start = got.data, [], 0, 0
    for i in range(0, len(data), 5):
        line += data[i]
        start = start + data[i + 1] if data[i] == 0 else data[i + 1]
        if legend.token_types[data[i + 3]] == "keyword":
            out.append((line, start, data[i + 2]))
    assert out == [(0, 0, 13), (1, 1, 4), (2, 9, 4), (2, 41, 2)]  # compositeTask, task, args, id


async def test_client_without_markdown_or_snippets(start_session):
    s = await start_session(markdown=False, snippets=False)
    s.open("scratch/plain.tdl", "compositeTask P(lat,lng):\n\ttask t():\n\t\t\n")
    result = await s.client.text_document_completion_async(lsp.CompletionParams(
        text_document=s.doc("scratch/plain.tdl"), position=lsp.Position(line=2, character=2)))
    items = {i.label: i for i in result.items}
    assert (items["print_"].insert_text, items["print_"].insert_text_format) == (
        'print_(args=("arg1", "arg2")):', lsp.InsertTextFormat.PlainText)
    assert items["print_"].documentation == lsp.MarkupContent(kind=lsp.MarkupKind.PlainText,
                                                              value="Implemented by: rover")
    h = await s.client.text_document_hover_async(lsp.HoverParams(
        text_document=s.doc(PLAY), position=s.pos(PLAY, "kickBall")))
    assert h.contents == lsp.MarkupContent(kind=lsp.MarkupKind.PlainText, value=(
        "simpleAction kickBall()\n\nImplemented by: drone, turtlebot\n\n"
        "Task shot_ball can be performed by: drone, turtlebot"))
    s.open("scratch/robot.tdl", "robot r:\n\tsimpleAction a():\n\t\tpass\n\t\n")
    result = await s.client.text_document_completion_async(lsp.CompletionParams(
        text_document=s.doc("scratch/robot.tdl"), position=lsp.Position(line=3, character=1)))
    assert result.items[0].insert_text == "simpleAction name():\n\tpass"


async def test_quick_fix_for_an_after_that_names_no_id(session):
    session.open(ENT)
    v = session.replace(ENT, 'after("greeted")', 'after("greetd")')
    diags = await session.diagnostics(ENT, version=v)
    bad = next(d for d in diags if d.code == "TDL104")
    actions = await session.client.text_document_code_action_async(lsp.CodeActionParams(
        text_document=session.doc(ENT), range=bad.range, context=lsp.CodeActionContext(diagnostics=[bad])))
    assert [a.title for a in actions] == ["Change to 'greeted'"]
    (uri, edits), = actions[0].edit.changes.items()
    fixed = apply_edits(session.text(ENT), list(edits))
    assert fixed == session.path(ENT).read_text()  # back to the original, quotes and all


@pytest.mark.parametrize("labelled", [False, True], ids=["moved", "labelled"])
async def test_a_line_break_above_many_robots_moves_their_diagnostics_symbols_and_hovers(start_session, labelled):
    """After an Enter above them, the robots that moved are made lazily (tdl_core.incremental), or,
    labelled (the server's large documents: `--labelled-above`), stay where they are in the model
    while their text lines move: every feature that reads them sees them at their new lines."""
    session = await start_session(server_args=("--labelled-above", "0") if labelled else ())
    rel = "robots/many.tdl"
    text = "".join(f"robot many{i}:\n    simpleAction act{i}(x):\n        return x\n" for i in range(40))
    session.open(rel, text)
    before = await session.diagnostics(rel, version=1)
    assert len(before) == 40 and {d.code for d in before} == {"TDL301"}  # used by no task
    end = session.pos(rel, "robot many0:", len("robot many0:"))
    v = session.edit(rel, lsp.Range(start=end, end=end), "\n")
    after = await session.diagnostics(rel, version=v)
    assert [(d.code, d.message, d.range.start.line - (d.range.start.line > 0)) for d in after] == \
        [(d.code, d.message, d.range.start.line) for d in before]
    symbols = await session.client.text_document_document_symbol_async(
        lsp.DocumentSymbolParams(text_document=session.doc(rel)))
    assert [(s.name, s.range.start.line) for s in symbols] == [(f"many{i}", 3 * i + (i > 0)) for i in range(40)]
    hover = await session.client.text_document_hover_async(lsp.HoverParams(
        text_document=session.doc(rel), position=session.pos(rel, "act25", 1)))
    assert hover is not None and "act25" in str(hover.contents)
    assert hover.range is None or hover.range.start.line == 3 * 25 + 2
