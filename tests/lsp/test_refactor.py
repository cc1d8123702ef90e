"""Rename and code actions. The server only answers with edits; the tests apply them the way an editor
would and check the result with tdl_core itself (so a wrong range or indentation shows up as a parse
or check error, not just as a different string)."""

from __future__ import annotations

import pytest
from lsprotocol import types as lsp
from pygls.exceptions import JsonRpcException

from lsp_helpers import WORKSPACE_FILES, apply_edits
from tdl_core import Workspace

pytestmark = pytest.mark.asyncio(loop_scope="module")

PLAY, ENT, TEAM, TURTLE = "tasks/play.tdl", "tasks/entertain.tdl", "robots/team.tdl", "robots/turtlebot.tdl"


def check(s, texts: dict[str, str]) -> dict[str, list[tuple]]:
    """tdl_core's diagnostics of the workspace with some files replaced: {file: [(code, line, col)]}."""
    ws = Workspace()
    for rel in WORKSPACE_FILES:
        ws.set_document(rel, texts.get(rel, s.text(rel)))
    return {f: [(d.code, d.range.start.line, d.range.start.column) for d in ds] for f, ds in ws.diagnostics().items()}


BASELINE = {TEAM: [("TDL301", 17, 17)], TURTLE: [], ENT: [("TDL102", 10, 2)], PLAY: []}


def applied(s, edit: lsp.WorkspaceEdit) -> dict[str, str]:
    return {s.rel(uri): apply_edits(s.text(s.rel(uri)), list(edits), s.encoding) for uri, edits in edit.changes.items()}


async def rename(s, rel, needle, offset, new_name):
    return await s.client.text_document_rename_async(lsp.RenameParams(
        text_document=s.doc(rel), position=s.pos(rel, needle, offset), new_name=new_name))


async def prepare(s, rel, needle, offset=0):
    return await s.client.text_document_prepare_rename_async(lsp.PrepareRenameParams(
        text_document=s.doc(rel), position=s.pos(rel, needle, offset)))


# ----------------------------------------------------------------------------- rename


async def test_prepare_rename(shared):
    r = await prepare(shared, PLAY, "kickBall", 3)
    assert (r.range, r.placeholder) == (shared.rng(PLAY, "kickBall"), "kickBall")
    r = await prepare(shared, TEAM, "takeOff")
    assert (r.range, r.placeholder) == (shared.rng(TEAM, "takeOff"), "takeOff")
    r = await prepare(shared, ENT, 'after("greeted")', 9)  # the id without its quotes, in UTF-16
    assert r.placeholder == "greeted"
    assert r.range == lsp.Range(start=lsp.Position(line=7, character=23), end=lsp.Position(line=7, character=30))
    # nothing renameable: a keyword, a robot, Python code
    assert await prepare(shared, PLAY, "compositeTask") is None
    assert await prepare(shared, TEAM, "robot drone", 7) is None
    assert await prepare(shared, TURTLE, "math.hypot", 6) is None


async def test_rename_action_across_robot_and_task_files(shared):
    edit = await rename(shared, PLAY, "kickBall", 2, "shoot")
    changes = {shared.rel(u): sorted((e.range.start.line, e.range.start.character, e.range.end.character, e.new_text)
                                     for e in es) for u, es in edit.changes.items()}
    assert changes == {TEAM: [(14, 17, 25, "shoot")], TURTLE: [(18, 14, 22, "shoot")], PLAY: [(8, 2, 10, "shoot")]}
    texts = applied(shared, edit)
    assert "simpleAction shoot():" in texts[TEAM] and "\t\tshoot(after(\"1\")):" in texts[PLAY]
    assert check(shared, texts) == BASELINE  # nothing broken, nothing new


async def test_rename_from_the_declaration_renames_every_implementation(shared):
    edit = await rename(shared, TURTLE, "goTo", 1, "moveTo")
    assert sorted((shared.rel(u), len(es)) for u, es in edit.changes.items()) == [(TEAM, 2), (TURTLE, 1), (ENT, 2), (PLAY, 2)]
    texts = applied(shared, edit)
    assert texts[ENT].count("moveTo(lat,lng") == 2 and "goTo" not in texts[ENT]
    assert check(shared, texts) == BASELINE


async def test_rename_an_id_and_its_after_uses(shared):
    edit = await rename(shared, PLAY, 'after("1")', 7, "goal reached")
    assert list(edit.changes) == [shared.uri(PLAY)]
    texts = applied(shared, edit)
    assert 'jumpToGoal(id="goal reached"):' in texts[PLAY] and 'kickBall(after("goal reached")):' in texts[PLAY]
    assert check(shared, texts) == BASELINE
    # on the line after the non-ASCII string: UTF-16 columns must be right for the edit to land
    edit = await rename(shared, ENT, 'id="greeted"', 6, "hi")
    texts = applied(shared, edit)
    assert 'id="hi"):' in texts[ENT] and 'after("hi")' in texts[ENT] and "greeted" not in texts[ENT]
    assert check(shared, texts) == BASELINE


async def test_rename_rejects_invalid_names(shared):
    with pytest.raises(JsonRpcException, match="not a valid simple action name"):
        await rename(shared, PLAY, "kickBall", 1, "2fast")
    with pytest.raises(JsonRpcException, match="cannot contain quotes"):
        await rename(shared, PLAY, 'id="1"', 4, 'say "hi"')
    assert await rename(shared, PLAY, "compositeTask", 2, "x") is None  # nothing there to rename
    # a robot that implements kickBall already has goTo: the rename would make two of them
    with pytest.raises(JsonRpcException, match="already has a simple action 'goTo'"):
        await rename(shared, PLAY, "kickBall", 1, "goTo")


# ----------------------------------------------------------------------------- code actions


async def actions_for(s, rel, diag):
    return await s.client.text_document_code_action_async(lsp.CodeActionParams(
        text_document=s.doc(rel), range=diag.range,
        context=lsp.CodeActionContext(diagnostics=[diag])))


async def test_code_actions_for_an_unknown_action(shared):
    diag = next(d for d in await shared.diagnostics(ENT) if d.code == "TDL102")
    actions = await actions_for(shared, ENT, diag)
    assert [a.title for a in actions] == [
        "Change to 'kickBall'",
        "Create simpleAction 'kikBall' in robot rover",
        "Create simpleAction 'kikBall' in robot drone",
        "Create simpleAction 'kikBall' in robot turtlebot",
    ]
    assert all(a.kind == lsp.CodeActionKind.QuickFix for a in actions)
    assert actions[0].is_preferred is True
    # did you mean: the reference is replaced, the error is gone
    texts = applied(shared, actions[0].edit)
    assert "\t\tkickBall():" in texts[ENT]
    assert check(shared, texts) == {**BASELINE, ENT: []}
    # a stub in each robot: it parses as a simple action of that robot, indented like its neighbours
    # (with the stub in rover or turtlebot, three tasks have only two robots between them: TDL108)
    for action, robot, rel, member, body, after in [
            (actions[1], "rover", TEAM, "    ", "        ", {ENT: [("TDL108", 0, 14)], TEAM: [("TDL301", 20, 17)]}),
            (actions[2], "drone", TEAM, "    ", "        ", {ENT: []}),
            (actions[3], "turtlebot", TURTLE, "\t", "\t\t", {ENT: [("TDL108", 0, 14)]})]:
        texts = applied(shared, action.edit)
        assert list(texts) == [rel]
        old_lines = shared.text(rel).split("\n")
        new_lines = texts[rel].split("\n")
        assert len(new_lines) == len(old_lines) + 3  # a blank line, the header, the body
        at = new_lines.index(f"{member}simpleAction kikBall():")
        assert new_lines[at - 1:at + 2] == ["", f"{member}simpleAction kikBall():", f"{body}pass"], action.title
        assert check(shared, texts) == {**BASELINE, **after}, action.title
        ws = Workspace()
        ws.set_document(rel, texts[rel])
        owner = next(r for r in ws.document(rel).robots if r.name == robot)
        stub = owner.action("kikBall")
        assert stub is not None and stub.code.dedented == "pass"
        assert [a.name for r in ws.document(rel).robots for a in r.simple_actions].count("kikBall") == 1


async def test_no_code_actions_without_data_or_for_other_codes(shared):
    diag = next(d for d in await shared.diagnostics(TEAM))  # TDL301
    assert list(await actions_for(shared, TEAM, diag)) == []
    bare = lsp.Diagnostic(range=shared.rng(ENT, "kikBall"), message="x", code="TDL102")  # the client dropped data
    assert list(await actions_for(shared, ENT, bare)) == []
