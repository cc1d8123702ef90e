"""Go to definition, references, hover, signature help: queries on the shared, unedited workspace."""

from __future__ import annotations

import pytest
from lsprotocol import types as lsp

pytestmark = pytest.mark.asyncio(loop_scope="module")

PLAY, ENT, TEAM, TURTLE = "tasks/play.tdl", "tasks/entertain.tdl", "robots/team.tdl", "robots/turtlebot.tdl"


async def definition(s, rel, needle, offset=0, nth=0):
    locs = await s.client.text_document_definition_async(lsp.DefinitionParams(
        text_document=s.doc(rel), position=s.pos(rel, needle, offset, nth)))
    return [s.where(loc) for loc in locs or []]


async def references(s, rel, needle, offset=0, nth=0, decl=False):
    locs = await s.client.text_document_references_async(lsp.ReferenceParams(
        text_document=s.doc(rel), position=s.pos(rel, needle, offset, nth),
        context=lsp.ReferenceContext(include_declaration=decl)))
    return [s.where(loc) for loc in locs or []]


async def hover(s, rel, needle, offset=0, nth=0):
    return await s.client.text_document_hover_async(lsp.HoverParams(
        text_document=s.doc(rel), position=s.pos(rel, needle, offset, nth)))


# ----------------------------------------------------------------------------- definition


async def test_definition_one_location_per_implementing_robot(shared):
    expected = [(TEAM, 1, 17, 1, 21), (TEAM, 11, 17, 11, 21), (TURTLE, 10, 14, 10, 18)]
    assert await definition(shared, PLAY, "goTo") == expected  # rover, drone, turtlebot
    assert await definition(shared, PLAY, "goTo", 4) == expected  # cursor right after the name
    assert await definition(shared, PLAY, "kickBall", 3) == [(TEAM, 14, 17, 14, 25), (TURTLE, 18, 14, 18, 22)]
    assert await definition(shared, ENT, "print_") == [(TEAM, 7, 17, 7, 23)]


async def test_definition_of_after_is_the_id(shared):
    assert await definition(shared, PLAY, 'after("1")', 7) == [(PLAY, 4, 17, 4, 18)]
    assert await definition(shared, PLAY, 'id="1"', 4) == [(PLAY, 4, 17, 4, 18)]
    # after the non-ASCII string: UTF-16 columns (𝄞 is two units)
    assert await definition(shared, ENT, 'after("greeted")', 10) == [(ENT, 6, 42, 6, 49)]


async def test_definition_in_a_robot_file_and_nowhere(shared):
    assert await definition(shared, TURTLE, "kickBall", 2) == [(TURTLE, 18, 14, 18, 22)]
    assert await definition(shared, ENT, "kikBall") == []  # nobody implements it
    assert await definition(shared, PLAY, "task defend_goal", 1) == []  # a keyword
    # inside Python code: Python's own definitions (jedi; tests/lsp/test_python_code.py)
    locs = await shared.client.text_document_definition_async(lsp.DefinitionParams(
        text_document=shared.doc(TURTLE), position=shared.pos(TURTLE, "math.hypot", 6)))
    assert [loc.uri.rsplit("/", 1)[-1] for loc in locs] == ["math.pyi"]
    assert await definition(shared, PLAY, "# Fußball") == []  # a comment


# ----------------------------------------------------------------------------- references


async def test_references_of_an_action_across_files(shared):
    refs = [(PLAY, 3, 2, 3, 6), (PLAY, 7, 2, 7, 6), (ENT, 2, 2, 2, 6), (ENT, 7, 2, 7, 6)]
    got = await references(shared, PLAY, "goTo", nth=1)
    assert sorted(got) == sorted(refs)
    decls = [(TEAM, 1, 17, 1, 21), (TEAM, 11, 17, 11, 21), (TURTLE, 10, 14, 10, 18)]
    got = await references(shared, TURTLE, "goTo", decl=True)  # from the declaration side
    assert got[:3] == decls and sorted(got[3:]) == sorted(refs)


async def test_references_of_an_id(shared):
    assert await references(shared, PLAY, 'id="1"', 4) == [(PLAY, 8, 18, 8, 19)]
    assert await references(shared, PLAY, 'after("1")', 7, decl=True) == [(PLAY, 4, 17, 4, 18), (PLAY, 8, 18, 8, 19)]
    assert await references(shared, TURTLE, "speed = ") == []


async def test_document_highlights(shared):
    async def marks(rel, needle, offset=0, nth=0):
        got = await shared.client.text_document_document_highlight_async(lsp.DocumentHighlightParams(
            text_document=shared.doc(rel), position=shared.pos(rel, needle, offset, nth)))
        return sorted((h.range.start.line, h.range.start.character, h.range.end.character, h.kind) for h in got)

    R, W = lsp.DocumentHighlightKind.Read, lsp.DocumentHighlightKind.Write
    # an id and the after() that waits for it, in this file only; the id is where it is written
    assert await marks(PLAY, 'after("1")', 7) == [(4, 17, 18, W), (8, 18, 19, R)]
    # a reference: its other uses in this task file (the robot files are other documents)
    assert await marks(PLAY, "goTo", nth=1) == [(3, 2, 6, R), (7, 2, 6, R)]
    # two robots of one file implement goTo: both definitions are highlighted as written
    assert await marks(TEAM, "goTo") == [(1, 17, 21, W), (11, 17, 21, W)]
    assert await marks(TURTLE, "speed = ") == []


# ----------------------------------------------------------------------------- hover


async def test_hover_on_a_reference(shared):
    h = await hover(shared, PLAY, "goTo", 1)
    assert h.contents.kind == lsp.MarkupKind.Markdown
    assert h.contents.value == ("```tdl\nsimpleAction goTo(lat, lng)\n```\n\n"
                                "Implemented by: `rover`, `drone`, `turtlebot`\n\n"
                                "Task `defend_goal` can be performed by: `turtlebot`")
    assert h.range == shared.rng(PLAY, "goTo")
    h = await hover(shared, ENT, "turnLeft", 2)
    assert h.contents.value == ("```tdl\nsimpleAction turnLeft(_degrees)\nsimpleAction turnLeft(degrees)\n```\n\n"
                                "Implemented by: `rover`, `turtlebot`\n\n"
                                "Task `spin_left` can be performed by: `rover`, `turtlebot`")
    h = await hover(shared, ENT, "kikBall")
    assert h.contents.value == "No robot implements `kikBall`.\n\nTask `show_off` can be performed by: no robot"


async def test_hover_on_task_composite_robot_action_and_id(shared):
    h = await hover(shared, PLAY, "shot_ball")
    assert h.contents.value == "Task `shot_ball` can be performed by: `drone`, `turtlebot`"
    h = await hover(shared, PLAY, "Play_Ball")
    assert h.contents.value == ("Composite task `Play_Ball`: 2 task(s), needs 2 robot(s) at once\n"
                                "- `defend_goal`: turtlebot\n- `shot_ball`: drone, turtlebot")
    h = await hover(shared, TURTLE, "kickBall")
    assert h.contents.value == ("```tdl\nsimpleAction kickBall()\n```\n\n"
                                "Robot `turtlebot`; referenced 1 time(s) in tasks. Also implemented by: drone.")
    h = await hover(shared, TEAM, "drone")
    assert h.contents.value == ("Robot `drone`: 3 simple action(s), 0 ROS node(s)\n\n"
                                "`goTo(lat, lng)`, `kickBall()`, `takeOff()`")
    h = await hover(shared, ENT, 'id="greeted"', 5)
    assert h.contents.value == "id `greeted`: `print_`; waited for by 1 action(s)"
    assert h.range == lsp.Range(start=lsp.Position(line=6, character=42), end=lsp.Position(line=6, character=49))
    assert await hover(shared, TURTLE, "import math") is None
    assert await hover(shared, PLAY, "\n\n", 1) is None  # the blank line


# ----------------------------------------------------------------------------- signature help


async def signature(s, rel, needle, offset):
    return await s.client.text_document_signature_help_async(lsp.SignatureHelpParams(
        text_document=s.doc(rel), position=s.pos(rel, needle, offset)))


async def test_signature_help_inside_args(shared):
    h = await signature(shared, ENT, 'turnLeft(args=("360', len('turnLeft(args=("3'))
    assert [s.label for s in h.signatures] == ["turnLeft(degrees)", "turnLeft(_degrees)"]
    assert [[p.label for p in s.parameters] for s in h.signatures] == [["degrees"], ["_degrees"]]
    assert [s.documentation for s in h.signatures] == ["implemented by rover", "implemented by turtlebot"]
    assert (h.active_signature, h.active_parameter) == (0, 0)
    # second argument, after a string holding non-ASCII text (the column is in UTF-16 units)
    h = await signature(shared, ENT, 'print_(args=("grüß 𝄞 dich", "ok")', len('print_(args=("grüß 𝄞 dich", "o'))
    assert [s.label for s in h.signatures] == ["print_(arg1, arg2)"]
    assert h.active_parameter == 1
    # positional arguments
    h = await signature(shared, PLAY, "goTo(lat,lng)", len("goTo(lat,l"))
    assert [s.label for s in h.signatures] == ["goTo(lat, lng)"] and h.active_parameter == 1
    h = await signature(shared, PLAY, "goTo(lat,lng)", len("goTo("))
    assert h.active_parameter == 0


async def test_no_signature_help_outside_a_call(shared):
    assert await signature(shared, PLAY, "goTo(lat,lng)", 2) is None  # in the name
    assert await signature(shared, PLAY, "task defend_goal():", 17) is None  # a task header
    assert await signature(shared, ENT, "kikBall()", 8) is None  # nobody implements it
