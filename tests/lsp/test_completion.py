"""Completion, on a workspace where nothing is open: every action offered comes from indexing the
robot files on disk. Each test types into a scratch document of its own (opened, then closed)."""

from __future__ import annotations

import itertools

import pytest
from lsprotocol import types as lsp

from lsp_helpers import units

pytestmark = pytest.mark.asyncio(loop_scope="module")

_n = itertools.count()
ACTIONS = ["goTo", "jumpToGoal", "kickBall", "print_", "takeOff", "turnLeft"]
TASK = "compositeTask Scratch(lat,lng):\n\ttask t():\n"


async def complete(s, marked: str, trigger: str | None = None) -> lsp.CompletionList:
    """Open `marked` (the cursor is '|') as a new document, ask for completion there, close it."""
    at = marked.index("|")
    text = marked[:at] + marked[at + 1:]
    rel = f"scratch/c{next(_n)}.tdl"
    s.open(rel, text)
    line = text.count("\n", 0, at)
    col = units(text[text.rfind("\n", 0, at) + 1:at], s.encoding)
    context = lsp.CompletionContext(trigger_kind=lsp.CompletionTriggerKind.TriggerCharacter, trigger_character=trigger) \
        if trigger else lsp.CompletionContext(trigger_kind=lsp.CompletionTriggerKind.Invoked)
    try:
        result = await s.client.text_document_completion_async(lsp.CompletionParams(
            text_document=s.doc(rel), position=lsp.Position(line=line, character=col), context=context))
    finally:
        s.close(rel)
    assert isinstance(result, lsp.CompletionList) and result.is_incomplete is False
    return result


def labels(result) -> list[str]:
    return [i.label for i in result.items]


async def test_action_names_from_every_robot_file(indexed):
    result = await complete(indexed, TASK + "\t\t|")
    assert labels(result) == ACTIONS
    items = {i.label: i for i in result.items}
    assert all(i.kind == lsp.CompletionItemKind.Function for i in result.items)
    # detail: the signatures; label details: parameters and the robots implementing it
    assert items["goTo"].detail == "goTo(lat, lng)"
    assert items["goTo"].label_details == lsp.CompletionItemLabelDetails(detail="(lat, lng)",
                                                                         description="drone, rover, turtlebot")
    assert items["turnLeft"].detail == "turnLeft(_degrees) | turnLeft(degrees)"
    assert items["turnLeft"].label_details.description == "rover, turtlebot"
    assert items["print_"].documentation.value == "Implemented by: `rover`"
    # snippets: (lat,lng) positionally, other parameters as args placeholders
    assert {k: (v.insert_text, v.insert_text_format) for k, v in items.items()} == {
        "goTo": ("goTo(lat,lng):", lsp.InsertTextFormat.Snippet),
        "jumpToGoal": ("jumpToGoal():", lsp.InsertTextFormat.Snippet),
        "kickBall": ("kickBall():", lsp.InsertTextFormat.Snippet),
        "print_": ('print_(args=("${1:arg1}", "${2:arg2}")):', lsp.InsertTextFormat.Snippet),
        "takeOff": ("takeOff():", lsp.InsertTextFormat.Snippet),
        "turnLeft": ('turnLeft(args=("${1:degrees}")):', lsp.InsertTextFormat.Snippet),
    }


async def test_actions_while_typing_a_name_and_after_other_refs(indexed):
    assert labels(await complete(indexed, TASK + "\t\tgoTo(lat,lng):\n\t\tki|")) == ACTIONS
    assert labels(await complete(indexed, TASK + "\t\tgoTo(lat,lng):\n\t\t|\n\ttask u():\n\t\ttakeOff():\n")) == ACTIONS
    # not after a complete reference, not in a task's own header
    assert labels(await complete(indexed, TASK + "\t\tgoTo(lat,lng): |", trigger=" ")) == []
    assert labels(await complete(indexed, "compositeTask S(lat,lng):\n\ttask sp|")) == []


async def test_ids_inside_after(indexed):
    text = TASK + '\t\tgoTo(lat,lng, id="there"):\n\t\tkickBall(id="kicked"):\n\ttask u():\n\t\ttakeOff(after("|'
    result = await complete(indexed, text, trigger='"')
    assert labels(result) == ["there", "kicked"]
    assert [i.detail for i in result.items] == ['goTo(id="there")', 'kickBall(id="kicked")']
    assert all(i.kind == lsp.CompletionItemKind.Reference for i in result.items)
    # a second id in the same after(); only ids of this composite task, not the reference's own
    other = 'compositeTask Other(lat,lng):\n\ttask o():\n\t\tgoTo(lat,lng, id="elsewhere"):\n\n'
    text = other + TASK + '\t\tgoTo(lat,lng, id="a"):\n\t\ttakeOff(id="c"):\n\t\tkickBall(id="b", after("a", "|'
    assert labels(await complete(indexed, text, trigger='"')) == ["a", "c"]


async def test_reference_options_inside_parentheses(indexed):
    result = await complete(indexed, TASK + "\t\tkickBall(|", trigger="(")
    assert [(i.label, i.insert_text) for i in result.items] == [
        ("id=", 'id="${1}"'), ("after(", 'after("${1}")'), ("sync(", "sync(${1:1})"), ("args=(", 'args=("${1}")')]
    assert labels(await complete(indexed, TASK + '\t\tkickBall(id="k", |', trigger=" ")) == ["id=", "after(", "sync(", "args=("]
    # but nothing inside a string
    assert labels(await complete(indexed, TASK + '\t\tkickBall(id="|', trigger='"')) == []
    assert labels(await complete(indexed, TASK + '\t\tprint_(args=("a, |', trigger=",")) == []


async def test_block_headers_and_keywords_in_context(indexed):
    top = await complete(indexed, "|")
    assert labels(top) == ["robot", "compositeTask"]
    assert top.items[1].insert_text == "compositeTask ${1:Name}(lat,lng):\n\ttask ${2:name}():\n\t\t"
    assert labels(await complete(indexed, "compositeTask S(lat,lng):\n\t|")) == ["task"]
    robot = await complete(indexed, "robot r:\n\tsimpleAction a():\n\t\tpass\n\t|")
    assert labels(robot) == ["simpleAction", "rosNode (custom)", "rosNode (package)", "setup:", "PublishedData:"]
    assert robot.items[0].insert_text == "simpleAction ${1:name}(${2}):\n\t${3:pass}"
    assert robot.items[0].kind == lsp.CompletionItemKind.Snippet
    assert labels(await complete(indexed, 'robot r:\n\trosNode nav("a", "b"):\n\t\t|')) == ["Parameters:"]
    # second top-level item after a finished robot
    assert labels(await complete(indexed, "robot r:\n\tsimpleAction a():\n\t\tpass\n\n|")) == ["robot", "compositeTask"]


async def test_nothing_inside_python_yaml_or_comments(indexed):
    assert labels(await complete(indexed, "robot r:\n\tsimpleAction a():\n\t\tx = 1\n\t\t|")) == []
    assert labels(await complete(indexed, "robot r:\n\tsetup:\n\t\timport os\n\t\tif os:\n\t\t\t|")) == []
    assert labels(await complete(indexed, "robot r:\n\trosNode odo():\n\t\t|")) == []
    yaml = 'robot r:\n\trosNode nav("a", "b"):\n\t\tParameters:\n\t\t\ttask:\n\t\t\t\t|'
    assert labels(await complete(indexed, yaml)) == []
    assert labels(await complete(indexed, TASK + "\t\tgoTo(lat,lng):  # go |", trigger=" ")) == []


async def test_completion_sees_the_unsaved_text_of_an_open_robot_file(indexed):
    robot = "robots/team.tdl"
    indexed.open(robot)
    try:
        v = indexed.replace(robot, "takeOff", "liftOff")
        await indexed.diagnostics(robot, version=v)
        got = labels(await complete(indexed, TASK + "\t\t|"))
        assert "liftOff" in got and "takeOff" not in got
    finally:
        indexed.close(robot)
    await indexed.diagnostics(robot, until=lambda ds: any("takeOff" in d.message for d in ds))
    assert labels(await complete(indexed, TASK + "\t\t|")) == ACTIONS
