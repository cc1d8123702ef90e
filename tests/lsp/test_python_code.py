"""Python inside code blocks, end to end: completion, hover, signature help and go-to-definition from
jedi on the virtual module, and TDL204 warnings from pyflakes, at their .tdl positions; the project
file decides which files the server indexes."""

from __future__ import annotations

import pytest
from lsprotocol import types as lsp

ROBOT = '''robot rover:
    PublishedData:
        lat: "lat"
    setup:
        import math
        from collections import OrderedDict
        speeds = OrderedDict()
        def clamp(v, limit):
            """Keep v within [-limit, limit]."""
            return max(-limit, min(limit, v))
    simpleAction drive(speed, seconds):
        v = clamp(speed, 2.0) * math.cos(0)
        tdl.sleep(seconds)
        logger.info("driving %s" % v)
        helper(v)
    simpleAction helper(x):
        return x
    rosNode gps():
        while tdl.ok():
            tdl.publish("lat", robot_name)
'''
TASKS = "compositeTask C():\n    task t():\n        drive(args=(1, 2)):\n        helper(args=(1)):\n"


@pytest.fixture
def project(tmp_path):
    root = tmp_path / "proj"
    (root / "fixtures").mkdir(parents=True)
    (root / "rover.tdl").write_text(ROBOT, encoding="utf-8")
    (root / "tasks.tdl").write_text(TASKS, encoding="utf-8")
    (root / "fixtures" / "broken.tdl").write_text("robot\n", encoding="utf-8")
    (root / "tdl.toml").write_text('exclude = ["fixtures"]\n', encoding="utf-8")
    return root


async def _complete(s, rel, needle, offset=None, trigger=None):
    pos = s.pos(rel, needle, len(needle) if offset is None else offset)
    ctx = lsp.CompletionContext(trigger_kind=lsp.CompletionTriggerKind.TriggerCharacter, trigger_character=trigger) \
        if trigger else lsp.CompletionContext(trigger_kind=lsp.CompletionTriggerKind.Invoked)
    return await s.client.text_document_completion_async(lsp.CompletionParams(
        text_document=s.doc(rel), position=pos, context=ctx))


async def test_the_project_file_decides_what_is_indexed(start_session, project):
    s = await start_session(root=project)
    await s.published_for("tasks.tdl")
    published = {s.rel(p.uri) for p in s.client.published}
    assert published == {"rover.tdl", "tasks.tdl"}  # fixtures/broken.tdl is excluded, as in tdl check


async def test_a_changed_project_file_changes_the_workspace(start_session, project):
    s = await start_session(root=project)
    await s.published_for("tasks.tdl")
    assert not [p for p in s.client.published if s.rel(p.uri) == "fixtures/broken.tdl"]
    uri = s.write("tdl.toml", "exclude = []\n")
    s.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        changes=[lsp.FileEvent(uri=uri, type=lsp.FileChangeType.Changed)]))
    broken = await s.published_for("fixtures/broken.tdl")
    assert broken.diagnostics  # now part of the workspace, as for tdl check
    uri = s.write("tdl.toml", 'exclude = ["fixtures"]\n')
    s.client.workspace_did_change_watched_files(lsp.DidChangeWatchedFilesParams(
        changes=[lsp.FileEvent(uri=uri, type=lsp.FileChangeType.Changed)]))
    await s.diagnostics("fixtures/broken.tdl", until=lambda ds: ds == [])  # dropped: its diagnostics cleared


async def test_completion_hover_signature_definition_in_code(start_session, project):
    s = await start_session(root=project)
    s.open("rover.tdl")
    await s.diagnostics("rover.tdl", version=1)
    s.replace("rover.tdl", "tdl.sleep(seconds)", "tdl.sleep(seconds); tdl.")
    # `tdl.` completes the action contract's members, from the stub; the edit replaces what was typed
    result = await _complete(s, "rover.tdl", "; tdl.", trigger=".")
    labels = [i.label for i in result.items]
    for member in ("sleep", "ok", "cancelled", "publish", "pose", "wait_for_pose", "data", "check"):
        assert member in labels
    item = next(i for i in result.items if i.label == "sleep")
    assert item.text_edit.range.start == s.pos("rover.tdl", "; tdl.", 6)
    # a partly typed name: the text edit covers it
    result = await _complete(s, "rover.tdl", "logger.in")
    info = next(i for i in result.items if i.label == "info")
    assert info.text_edit.range.start == s.pos("rover.tdl", "logger.in", 7)
    # setup's globals and the action's parameters are known in the action
    result = await _complete(s, "rover.tdl", "clamp(speed", offset=2)
    assert "clamp" in [i.label for i in result.items]
    result = await _complete(s, "rover.tdl", "clamp(spe")
    assert "speed" in [i.label for i in result.items]
    # a space typed in code completes nothing (only '.' triggers in Python)
    result = await _complete(s, "rover.tdl", "v = ", trigger=" ")
    assert not result.items
    # hover: the stub's documentation
    hover = await s.client.text_document_hover_async(lsp.HoverParams(
        text_document=s.doc("rover.tdl"), position=s.pos("rover.tdl", "tdl.sleep", 5)))
    assert "returning early if cancelled" in hover.contents.value
    hover = await s.client.text_document_hover_async(lsp.HoverParams(
        text_document=s.doc("rover.tdl"), position=s.pos("rover.tdl", "clamp(speed", 1)))
    assert "Keep v within" in hover.contents.value
    # signature help inside a call
    sig = await s.client.text_document_signature_help_async(lsp.SignatureHelpParams(
        text_document=s.doc("rover.tdl"), position=s.pos("rover.tdl", "clamp(speed, ", 13)))
    assert sig.signatures[0].label.startswith("clamp(v, limit)") and sig.active_parameter == 1
    # go to definition: a setup global, another action, an import
    for needle, target in (("clamp(speed", "def clamp"), ("helper(v)", "helper(x)")):
        locs = await s.client.text_document_definition_async(lsp.DefinitionParams(
            text_document=s.doc("rover.tdl"), position=s.pos("rover.tdl", needle, 1)))
        assert [s.where(loc)[:3] for loc in locs] == [("rover.tdl", *_start(s, target))], needle
    locs = await s.client.text_document_definition_async(lsp.DefinitionParams(
        text_document=s.doc("rover.tdl"), position=s.pos("rover.tdl", "tdl.ok", 1)))
    assert locs and locs[0].uri.endswith("tdl_contract.pyi")
    # outside code blocks, the TDL features answer as before
    hover = await s.client.text_document_hover_async(lsp.HoverParams(
        text_document=s.doc("rover.tdl"), position=s.pos("rover.tdl", "drive", 1)))
    assert "simpleAction drive(speed, seconds)" in hover.contents.value


def _start(s, needle):
    p = s.pos("rover.tdl", needle)
    word = needle.split("(")[0].split()[-1]
    return p.line, p.character + needle.index(word)


async def test_python_warnings_at_their_tdl_lines(start_session, project):
    s = await start_session(root=project)
    s.open("rover.tdl")
    diags = await s.diagnostics("rover.tdl", version=1)
    assert [d for d in diags if d.code == "TDL204"] == []  # the clean robot has none
    s.replace("rover.tdl", "tdl.sleep(seconds)", "tdl.slep(seconds)")
    v = s.replace("rover.tdl", "helper(v)", "helpr(v)")
    diags = await s.diagnostics("rover.tdl", version=v, until=lambda ds: len([d for d in ds if d.code == "TDL204"]) == 2)
    got = sorted((d.range.start.line, d.range.start.character, d.range.end.character, d.message)
                 for d in diags if d.code == "TDL204")
    slep, helpr = s.pos("rover.tdl", "slep"), s.pos("rover.tdl", "helpr")
    assert got == sorted([
        (slep.line, slep.character, slep.character + 4, "Python: 'tdl' has no member 'slep'; did you mean 'sleep'?"),
        (helpr.line, helpr.character, helpr.character + 5, "Python: undefined name 'helpr'"),
    ])
    assert all(d.severity == lsp.DiagnosticSeverity.Warning for d in diags if d.code == "TDL204")
    # a rosNode is a module of its own: setup's names are not defined there
    v = s.replace("rover.tdl", 'tdl.publish("lat", robot_name)', 'tdl.publish("lat", speeds)')
    diags = await s.diagnostics("rover.tdl", version=v, until=lambda ds: any("'speeds'" in d.message for d in ds))
    # closing the document drops its Python warnings (they are for open documents)
    s.close("rover.tdl")
    await s.diagnostics("rover.tdl", until=lambda ds: not any(d.code == "TDL204" for d in ds))
