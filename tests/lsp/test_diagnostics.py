"""Diagnostics end to end: indexing on initialize, live push diagnostics with versions, cross-file
effects, file operations and watched files, pull diagnostics, position encodings."""

from __future__ import annotations

import asyncio

import pytest
from lsprotocol import types as lsp

from lsp_helpers import summary, units

# The fixture workspace as it is on disk: one unknown action, one unused action.
BASELINE = {
    "robots/turtlebot.tdl": [],
    "robots/team.tdl": [("TDL301", 17, 17)],
    "tasks/play.tdl": [],
    "tasks/entertain.tdl": [("TDL102", 10, 2)],
}

JUMP_ACTION = '\tsimpleAction jumpToGoal():\n\t\tprint("jump")\n\n'


async def test_indexing_publishes_every_file_not_opened(session):
    for rel, expected in BASELINE.items():
        params = await session.published_for(rel)
        assert summary(params.diagnostics) == expected, rel
        assert params.version is None  # from disk, not from an editor
    d = (await session.published_for("tasks/entertain.tdl")).diagnostics[0]
    assert d.message == "no robot implements simple action 'kikBall'; did you mean 'kickBall'?"
    assert d.severity == lsp.DiagnosticSeverity.Error and d.source == "tdl"
    assert d.range == lsp.Range(start=lsp.Position(line=10, character=2), end=lsp.Position(line=10, character=9))
    assert d.data == {"name": "kikBall", "suggestions": ["kickBall"], "arguments": []}
    hint = (await session.published_for("robots/team.tdl")).diagnostics[0]
    assert hint.severity == lsp.DiagnosticSeverity.Hint and list(hint.tags) == [lsp.DiagnosticTag.Unnecessary]
    assert any(m.message == "tdl-lsp: indexed 4 .tdl file(s)" for m in session.client.log_messages)


async def test_watchers_registered_only_when_the_client_can(start_session):
    s = await start_session()
    await s.published_for("tasks/play.tdl")
    assert [(r.method, r.register_options["watchers"][0]["globPattern"]) for r in s.client.registrations] == [
        (lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES, "**/*.tdl")]
    # no dynamic registration, and a root URI without workspace folders: indexed all the same
    s2 = await start_session(watch=False, folders=False)
    assert summary((await s2.published_for("tasks/entertain.tdl")).diagnostics) == [("TDL102", 10, 2)]
    assert s2.client.registrations == []


async def test_did_open_publishes_for_that_version_even_if_unchanged(session):
    await session.published_for("tasks/play.tdl")
    session.open("tasks/play.tdl")
    assert await session.diagnostics("tasks/play.tdl", version=1) == []
    session.close("tasks/play.tdl")
    # an unsaved editor text replaces the disk text
    text = session.path("tasks/play.tdl").read_text().replace("kickBall", "kickBal")
    session.open("tasks/play.tdl", text)
    diags = await session.diagnostics("tasks/play.tdl", version=1, until=bool)
    assert summary(diags) == [("TDL102", 8, 2)]
    assert diags[0].message == "no robot implements simple action 'kickBal'; did you mean 'kickBall'?"


async def test_incremental_edits_each_version_published(session):
    rel = "tasks/play.tdl"
    session.open(rel)
    await session.diagnostics(rel, version=1)
    v = session.replace(rel, "kickBall", "kickBal")  # a deletion inside a name
    assert v == 2
    assert summary(await session.diagnostics(rel, version=2)) == [("TDL102", 8, 2)]
    at = session.pos(rel, "kickBal", 7)
    v = session.edit(rel, lsp.Range(start=at, end=at), "l")  # an insertion
    assert summary(await session.diagnostics(rel, version=v)) == []
    # a multi-line insertion: a new task whose action nobody implements, with a dangling after()
    at = session.pos(rel, "\ttask shot_ball")
    v = session.edit(rel, lsp.Range(start=at, end=at), '\ttask idle():\n\t\twait(after("2")):\n\n')
    assert summary(await session.diagnostics(rel, version=v)) == [("TDL102", 7, 2), ("TDL104", 7, 13)]
    # a deletion across lines removes it again
    start = session.pos(rel, "\ttask idle")
    end = session.pos(rel, "\ttask shot_ball")
    v = session.edit(rel, lsp.Range(start=start, end=end), "")
    assert summary(await session.diagnostics(rel, version=v)) == []
    assert session.text(rel) == session.path(rel).read_text()


async def test_several_changes_in_one_notification_apply_in_order(session):
    rel = "tasks/play.tdl"
    session.open(rel)
    await session.diagnostics(rel, version=1)
    # both ranges refer to the text as left by the change before: insert "X" then delete it + "k"
    p = session.pos(rel, "kickBall")
    p1 = lsp.Position(line=p.line, character=p.character + 1)
    session.client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        text_document=lsp.VersionedTextDocumentIdentifier(uri=session.uri(rel), version=2),
        content_changes=[
            lsp.TextDocumentContentChangePartial(range=lsp.Range(start=p, end=p), text="X"),
            lsp.TextDocumentContentChangePartial(range=lsp.Range(start=p, end=p1), text="Q"),
        ]))
    diags = await session.diagnostics(rel, version=2, until=bool)
    assert [d.message for d in diags] == ["no robot implements simple action 'QkickBall'; did you mean 'kickBall'?"]
    # a whole-document change is accepted as well
    session.client.text_document_did_change(lsp.DidChangeTextDocumentParams(
        text_document=lsp.VersionedTextDocumentIdentifier(uri=session.uri(rel), version=3),
        content_changes=[lsp.TextDocumentContentChangeWholeDocument(text=session.path(rel).read_text())]))
    assert await session.diagnostics(rel, version=3) == []


async def test_deleting_an_action_in_a_robot_file_changes_the_task_file(session):
    robot, tasks = "robots/turtlebot.tdl", "tasks/play.tdl"
    assert summary((await session.published_for(tasks)).diagnostics) == []
    session.open(robot)
    await session.diagnostics(robot, version=1)
    v = session.replace(robot, JUMP_ACTION, "")
    assert await session.diagnostics(robot, version=v) == []
    # play.tdl is not open: it is published with no version, from the workspace index
    diags = await session.diagnostics(tasks, until=bool)
    assert summary(diags) == [("TDL102", 4, 2)]
    assert "'jumpToGoal'" in diags[0].message
    assert (await session.published_for(tasks)).version is None
    # jumpToGoal(id="1") is still there as a reference: only the implementation is missing
    at = session.pos(robot, "\tsimpleAction kickBall")
    v = session.edit(robot, lsp.Range(start=at, end=at), JUMP_ACTION)
    await session.diagnostics(robot, version=v)
    assert await session.diagnostics(tasks, until=lambda ds: ds == []) == []


async def test_renaming_an_action_in_the_robot_file_flags_both_tasks(session):
    # 'goTo' has three implementations; renaming the robot's own is no error, removing all is.
    for rel in ("robots/turtlebot.tdl", "robots/team.tdl"):
        session.open(rel)
    session.replace("robots/turtlebot.tdl", "goTo(lat,lng)", "goToXY(lat,lng)")
    session.replace("robots/team.tdl", "goTo(lat,lng)", "goToXY(lat,lng)")
    v = session.replace("robots/team.tdl", "goTo(lat,lng)", "goToXY(lat,lng)")
    # drone's goTo, the last implementation, is gone: every reference is unknown now
    await session.diagnostics("robots/team.tdl", version=v)
    play = await session.diagnostics("tasks/play.tdl", until=lambda ds: len(ds) == 2)
    assert summary(play) == [("TDL102", 3, 2), ("TDL102", 7, 2)]
    assert "did you mean 'goToXY'?" in play[0].message
    entertain = await session.diagnostics("tasks/entertain.tdl", until=lambda ds: len(ds) == 3)
    assert summary(entertain) == [("TDL102", 2, 2), ("TDL102", 7, 2), ("TDL102", 10, 2)]


async def test_did_close_falls_back_to_the_disk_text(session):
    rel = "tasks/play.tdl"
    session.open(rel)
    v = session.replace(rel, "kickBall", "kickBal")
    assert summary(await session.diagnostics(rel, version=v)) == [("TDL102", 8, 2)]
    session.close(rel)  # unsaved change discarded: the disk text is the truth again
    assert await session.diagnostics(rel, until=lambda ds: ds == []) == []
    assert session.client.published[-1].uri == session.uri(rel)
    assert session.client.published[-1].version is None


async def test_watched_files_create_change_delete(session):
    await session.published_for("tasks/entertain.tdl")
    uri = session.write("robots/kicker.tdl", "robot kicker:\n\tsimpleAction kikBall():\n\t\tpass\n")
    session.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        changes=[lsp.FileEvent(uri=uri, type=lsp.FileChangeType.Created)]))
    assert await session.diagnostics("tasks/entertain.tdl", until=lambda ds: ds == []) == []
    assert await session.diagnostics("robots/kicker.tdl") == []
    # changed on disk: the action is renamed, so the task's reference is unknown again
    session.write("robots/kicker.tdl", "robot kicker:\n\tsimpleAction kickIt():\n\t\tpass\n")
    session.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        changes=[lsp.FileEvent(uri=uri, type=lsp.FileChangeType.Changed)]))
    assert summary(await session.diagnostics("robots/kicker.tdl", until=bool)) == [("TDL301", 1, 14)]
    assert summary(await session.diagnostics("tasks/entertain.tdl", until=bool)) == [("TDL102", 10, 2)]
    # deleted: its diagnostics are cleared; a non-.tdl change is ignored
    session.path("robots/kicker.tdl").unlink()
    session.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(changes=[
        lsp.FileEvent(uri=uri, type=lsp.FileChangeType.Deleted),
        lsp.FileEvent(uri=session.uri("notes.txt"), type=lsp.FileChangeType.Created)]))
    assert await session.diagnostics("robots/kicker.tdl", until=lambda ds: ds == []) == []
    refs = await session.client.text_document_references_async(lsp.ReferenceParams(
        text_document=session.doc("tasks/entertain.tdl"), position=session.pos("tasks/entertain.tdl", "kikBall"),
        context=lsp.ReferenceContext(include_declaration=True)))
    assert [r.uri for r in refs] == [session.uri("tasks/entertain.tdl")]  # no declaration any more


async def test_watched_change_of_an_open_file_keeps_the_editor_text(session):
    rel = "tasks/play.tdl"
    session.open(rel)
    v = session.replace(rel, "kickBall", "kickBal")
    await session.diagnostics(rel, version=v)
    session.write(rel, session.path(rel).read_text().replace("goTo", "goFar"))
    session.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        changes=[lsp.FileEvent(uri=session.uri(rel), type=lsp.FileChangeType.Changed)]))
    # a later edit re-checks: still the editor's text (one error), not the disk's (goFar twice)
    v = session.replace(rel, "defend_goal", "defend")
    assert summary(await session.diagnostics(rel, version=v)) == [("TDL102", 8, 2)]


async def test_rename_file_moves_diagnostics_and_definitions(session):
    old, new = "robots/team.tdl", "robots/crew.tdl"
    await session.published_for(old)
    session.path(old).rename(session.path(new))
    session.client.workspace_did_rename_files(lsp.RenameFilesParams(
        files=[lsp.FileRename(old_uri=session.uri(old), new_uri=session.uri(new))]))
    assert summary(await session.diagnostics(new)) == [("TDL301", 17, 17)]
    assert await session.diagnostics(old, until=lambda ds: ds == []) == []
    locs = await session.client.text_document_definition_async(lsp.DefinitionParams(
        text_document=session.doc("tasks/play.tdl"), position=session.pos("tasks/play.tdl", "kickBall")))
    assert sorted(loc.uri for loc in locs) == sorted([session.uri("robots/turtlebot.tdl"), session.uri(new)])
    # renamed to something that is not a .tdl file: its robots leave the workspace
    session.path(new).rename(session.path("robots/crew.txt"))
    session.client.workspace_did_rename_files(lsp.RenameFilesParams(
        files=[lsp.FileRename(old_uri=session.uri(new), new_uri=session.uri("robots/crew.txt"))]))
    ent = await session.diagnostics("tasks/entertain.tdl", until=lambda ds: len(ds) == 2)
    assert summary(ent) == [("TDL102", 6, 2), ("TDL102", 10, 2)]  # print_ was rover's only
    assert await session.diagnostics(new, until=lambda ds: ds == []) == []


async def test_rename_of_an_open_file_keeps_its_editor_text(session):
    old, new = "tasks/play.tdl", "tasks/match.tdl"
    session.open(old)
    v = session.replace(old, "kickBall", "kickBal")
    await session.diagnostics(old, version=v)
    session.path(old).rename(session.path(new))
    session.client.workspace_did_rename_files(lsp.RenameFilesParams(
        files=[lsp.FileRename(old_uri=session.uri(old), new_uri=session.uri(new))]))
    assert summary(await session.diagnostics(new, until=bool)) == [("TDL102", 8, 2)]  # unsaved text kept


async def test_file_operations_create_and_delete(session):
    await session.published_for("tasks/entertain.tdl")
    uri = session.write("tasks/extra.tdl", "compositeTask Lift(lat,lng):\n\ttask up():\n\t\ttakeOff():\n")
    session.client.workspace_did_create_files(lsp.CreateFilesParams(files=[lsp.FileCreate(uri=uri)]))
    # takeOff is used now: team.tdl's hint goes away
    assert await session.diagnostics("robots/team.tdl", until=lambda ds: ds == []) == []
    assert await session.diagnostics("tasks/extra.tdl") == []
    session.path("tasks/extra.tdl").unlink()
    session.client.workspace_did_delete_files(lsp.DeleteFilesParams(files=[lsp.FileDelete(uri=uri)]))
    assert summary(await session.diagnostics("robots/team.tdl", until=bool)) == [("TDL301", 17, 17)]


async def test_related_information_points_across_files(session):
    uri = session.write("robots/dup.tdl", "robot rover:\n\tsimpleAction spin():\n\t\tpass\n")
    session.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        changes=[lsp.FileEvent(uri=uri, type=lsp.FileChangeType.Created)]))
    diags = await session.diagnostics("robots/dup.tdl", until=lambda ds: any(d.code == "TDL101" for d in ds))
    dup = next(d for d in diags if d.code == "TDL101")
    assert dup.message == "robot 'rover' is defined more than once"
    assert [(r.location.uri, r.location.range.start.line, r.location.range.start.character, r.message)
            for r in dup.related_information] == [(session.uri("robots/team.tdl"), 0, 6, "first definition")]


# ----------------------------------------------------------------------------- pull diagnostics


async def test_pull_diagnostics(start_session):
    s = await start_session(pull=True)
    assert s.result.capabilities.diagnostic_provider.inter_file_dependencies is True
    # not opened, still known from the index
    report = await s.client.text_document_diagnostic_async(
        lsp.DocumentDiagnosticParams(text_document=s.doc("tasks/entertain.tdl")))
    assert report.kind == "full"
    assert summary(report.items) == [("TDL102", 10, 2)]
    for rel, expected in BASELINE.items():
        assert summary(await s.diagnostics(rel)) == expected, rel
    # edits are seen by the very next pull (messages are handled in order): no waiting
    s.open("robots/turtlebot.tdl")
    refreshes = s.client.diagnostic_refresh_count
    s.replace("robots/turtlebot.tdl", JUMP_ACTION, "")
    report = await s.client.text_document_diagnostic_async(
        lsp.DocumentDiagnosticParams(text_document=s.doc("tasks/play.tdl")))
    assert summary(report.items) == [("TDL102", 4, 2)]
    # the server asks the client to pull again (workspace/diagnostic/refresh) and never pushes
    for _ in range(200):
        if s.client.diagnostic_refresh_count > refreshes:
            break
        await asyncio.sleep(0.01)
    assert s.client.diagnostic_refresh_count > refreshes
    assert s.client.published == []
    # unknown documents: an empty report, not an error
    report = await s.client.text_document_diagnostic_async(
        lsp.DocumentDiagnosticParams(text_document=s.doc("nowhere.tdl")))
    assert list(report.items) == []


# ----------------------------------------------------------------------------- position encodings

GREET = 'print_(args=("grüß 𝄞 dich", "ok"), id="greeted"):'
GREET_BAD = 'print_(args=("grüß 𝄞 dich", "ok"), id="greeted", after("nobody")):'


@pytest.mark.parametrize("encoding", ["utf-16", "utf-8", "utf-32"])
async def test_columns_in_the_negotiated_encoding(start_session, encoding):
    s = await start_session(encodings=[encoding] if encoding != "utf-16" else None)
    assert s.encoding == encoding
    rel = "tasks/entertain.tdl"
    s.open(rel, s.path(rel).read_text().replace(GREET, GREET_BAD))
    diags = await s.diagnostics(rel, version=1)
    bad = next(d for d in diags if d.code == "TDL104")
    line = GREET_BAD
    cp = line.index('"nobody"')
    expected_start = units("\t\t" + line[:cp], encoding)
    assert bad.range.start == lsp.Position(line=6, character=expected_start)
    assert bad.range.end == lsp.Position(line=6, character=expected_start + len('"nobody"'))
    # the same numbers, written out: ü and ß are 2 bytes in UTF-8, 𝄞 is 2 UTF-16 units and 4 bytes
    assert expected_start == {"utf-32": 2 + cp, "utf-16": 3 + cp, "utf-8": 7 + cp}[encoding]
    # and positions the client sends are read in that encoding too: definition from the id's use
    locs = await s.client.text_document_definition_async(lsp.DefinitionParams(
        text_document=s.doc(rel), position=s.pos(rel, 'after("greeted")', 8)))
    assert [(loc.range.start.line, loc.range.start.character) for loc in locs] == [
        (6, units('\t\tprint_(args=("grüß 𝄞 dich", "ok"), id="', encoding))]
    hover = await s.client.text_document_hover_async(lsp.HoverParams(
        text_document=s.doc(rel), position=s.pos(rel, 'id="greeted"', 5)))
    assert hover.contents.value.startswith("id `greeted`")


async def test_client_offering_several_encodings_gets_its_first_choice(start_session):
    s = await start_session(encodings=["utf-8", "utf-16"])
    assert s.encoding == "utf-8"


async def test_workspace_folders_added_and_removed(session, tmp_path):
    extra = tmp_path / "extra"
    extra.mkdir()
    (extra / "kicker.tdl").write_text("robot kicker:\n\tsimpleAction kikBall():\n\t\tpass\n", encoding="utf-8")
    await session.published_for("tasks/entertain.tdl")
    folder = lsp.WorkspaceFolder(uri=extra.as_uri(), name="extra")
    session.client.workspace_did_change_workspace_folders(lsp.DidChangeWorkspaceFoldersParams(
        event=lsp.WorkspaceFoldersChangeEvent(added=[folder], removed=[])))
    assert await session.diagnostics("tasks/entertain.tdl", until=lambda ds: ds == []) == []
    locs = await session.client.text_document_definition_async(lsp.DefinitionParams(
        text_document=session.doc("tasks/entertain.tdl"), position=session.pos("tasks/entertain.tdl", "kikBall")))
    assert [loc.uri for loc in locs] == [(extra / "kicker.tdl").as_uri()]
    session.client.workspace_did_change_workspace_folders(lsp.DidChangeWorkspaceFoldersParams(
        event=lsp.WorkspaceFoldersChangeEvent(added=[], removed=[folder])))
    assert summary(await session.diagnostics("tasks/entertain.tdl", until=bool)) == [("TDL102", 10, 2)]
    kicker = [p for p in session.client.published if p.uri == (extra / "kicker.tdl").as_uri()]
    assert list(kicker[-1].diagnostics) == []  # its diagnostics were cleared when it left


async def test_workspace_pull_diagnostics_cover_files_not_open(start_session):
    s = await start_session(pull=True)
    assert s.result.capabilities.diagnostic_provider.workspace_diagnostics is True
    report = await s.client.workspace_diagnostic_async(lsp.WorkspaceDiagnosticParams(previous_result_ids=[]))
    by_file = {s.rel(item.uri): item for item in report.items}
    assert set(by_file) == set(BASELINE)  # every indexed file, none of them opened
    for rel, expected in BASELINE.items():
        assert by_file[rel].kind == "full"
        assert summary(by_file[rel].items) == expected, rel
    # asked again with the result ids: nothing changed, so every report is 'unchanged'
    previous = [lsp.PreviousResultId(uri=i.uri, value=i.result_id) for i in report.items]
    again = await s.client.workspace_diagnostic_async(lsp.WorkspaceDiagnosticParams(previous_result_ids=previous))
    assert {i.kind for i in again.items} == {"unchanged"}
    # an edit in a robot file changes the report of a task file that is not open
    s.open("robots/turtlebot.tdl")
    s.replace("robots/turtlebot.tdl", JUMP_ACTION, "")
    third = await s.client.workspace_diagnostic_async(lsp.WorkspaceDiagnosticParams(previous_result_ids=previous))
    changed = {s.rel(i.uri): i for i in third.items if i.kind == "full"}
    assert "tasks/play.tdl" in changed
    assert summary(changed["tasks/play.tdl"].items) == [("TDL102", 4, 2)]
    # and the document pull honours its previous result id too
    doc = await s.client.text_document_diagnostic_async(
        lsp.DocumentDiagnosticParams(text_document=s.doc("tasks/play.tdl"),
                                     previous_result_id=changed["tasks/play.tdl"].result_id))
    assert doc.kind == "unchanged"


# ----------------------------------------------------------------------------- the diagnostics limit

MANY_ERRORS = "".join(f"robot broken{i}:\n    simpleAction go{i}()\n        pass\n" for i in range(8))


def _key(d: lsp.Diagnostic) -> tuple:
    r = d.range
    return (d.code, d.message, r.start.line, r.start.character, r.end.line, r.end.character)


async def _published(start_session, **kwargs) -> list[lsp.Diagnostic]:
    s = await start_session(**kwargs)
    s.open("robots/broken.tdl", MANY_ERRORS)
    return await s.diagnostics("robots/broken.tdl", version=1)


async def test_a_file_with_more_diagnostics_than_the_limit_gets_the_first_ones_and_a_count(start_session):
    everything = await _published(start_session, server_args=("--max-diagnostics", "0"))
    assert len(everything) == 16 and sorted({d.code for d in everything}) == ["TDL001", "TDL301"]
    for kwargs in ({"server_args": ("--max-diagnostics", "3")}, {"initialization_options": {"maxDiagnostics": 3}}):
        shown = await _published(start_session, **kwargs)
        assert [_key(d) for d in shown[:3]] == [_key(d) for d in everything[:3]], kwargs
        assert len(shown) == 4
        more = shown[3]
        assert more.code == "TDL003" and more.severity == lsp.DiagnosticSeverity.Information
        assert more.message.startswith("13 more diagnostics from here on are not shown") and "tdl check" in more.message
        assert more.range.start == more.range.end == everything[3].range.start


async def test_the_count_follows_the_edits_and_goes_away_under_the_limit(start_session):
    s = await start_session(server_args=("--max-diagnostics", "14"))
    s.open("robots/broken.tdl", MANY_ERRORS)
    shown = await s.diagnostics("robots/broken.tdl", version=1)
    assert len(shown) == 15 and shown[-1].code == "TDL003" and shown[-1].message.startswith("2 more ")
    v = s.replace("robots/broken.tdl", "simpleAction go7()", "simpleAction go7():")
    shown = await s.diagnostics("robots/broken.tdl", version=v)
    assert len(shown) == 15 and shown[-1].code == "TDL003" and shown[-1].message.startswith("1 more ")
    v = s.replace("robots/broken.tdl", "simpleAction go6()", "simpleAction go6():")
    shown = await s.diagnostics("robots/broken.tdl", version=v)
    assert len(shown) == 14 and "TDL003" not in {d.code for d in shown}


async def test_pull_reports_are_limited_too(start_session):
    s = await start_session(pull=True, initialization_options={"maxDiagnostics": 2})
    s.open("robots/broken.tdl", MANY_ERRORS)
    shown = await s.diagnostics("robots/broken.tdl", until=lambda ds: len(ds) == 3)
    assert shown[-1].code == "TDL003" and shown[-1].message.startswith("14 more ")


async def test_a_bad_limit_option_is_reported_and_the_default_kept(start_session):
    s = await start_session(initialization_options={"maxDiagnostics": "lots"})
    assert any("maxDiagnostics" in m.message for m in s.client.messages)
    s.open("robots/broken.tdl", MANY_ERRORS)
    assert len(await s.diagnostics("robots/broken.tdl", version=1)) == 16


def test_the_vs_code_setting_defaults_to_the_servers_limit():
    import json
    from pathlib import Path

    from tdl_lsp.state import MAX_DIAGNOSTICS

    pkg = json.loads((Path(__file__).resolve().parents[2] / "editors" / "vscode" / "package.json").read_text())
    prop = pkg["contributes"]["configuration"]["properties"]["tdl.server.maxDiagnostics"]
    assert prop["default"] == MAX_DIAGNOSTICS and prop["minimum"] == 0
