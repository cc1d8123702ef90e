"""The parser: the thesis's spelling and its relaxations reach the model exactly; ranges are exact;
every syntax error of a file is reported."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tdl_core import LineIndex, Workspace, parse_document
from tdl_core.checks import all_code_blocks, check_document

DATA = Path(__file__).resolve().parent / "data"


def text_of(text: str, rng) -> str:
    index = LineIndex(text)
    return text[index.offset(rng.start):index.offset(rng.end)]


def doc_of(path: Path):
    text = path.read_text(encoding="utf-8")
    return parse_document(path.name, text), text


def test_relaxed_spelling_reaches_the_model():
    doc, text = doc_of(DATA / "syntax" / "relaxations.tdl")
    assert [d.code for d in doc.diagnostics] == []
    assert [r.name for r in doc.robots] == ["tabbed", "spaced", "third"]
    tabbed = doc.robots[0]
    assert [(t.name, t.topic) for t in tabbed.published_data] == [("lat", "lat"), ("lng", "lng")]
    assert tabbed.setup.dedented.split("\n") == ["import math", "", "SCALE = 2"]
    assert [a.signature for a in tabbed.simple_actions] == ["goTo(lat, lng)", "say(text)"]
    go = tabbed.simple_actions[0]
    assert go.code.dedented.split("\n") == ["if lat:", "\tprint(math.hypot(lat, lng) * SCALE)", "", "", "return None"]
    custom, provided = tabbed.ros_nodes
    assert custom.is_custom and custom.name == "odometry" and custom.code.dedented == "while False:\n\tpass"
    assert (provided.package, provided.executable, provided.node_name, provided.arguments) == \
        ("move_base", "move_base", "move_base_node", "--ros-args")
    assert provided.parameters.language == "yaml"
    assert provided.parameters.dedented == "robot_radius: 0.3\nlocal_costmap:\n  width: 40.0"

    (ct,) = doc.composite_tasks
    assert ct.name == "relaxed" and [p.name for p in ct.parameters] == ["lat", "lng"]
    refs = {t.name: t.actions for t in ct.tasks}
    first, second, third = refs["first"], refs["second"], refs["third"]
    assert first[0].positional == ("lat", "lng") and first[0].argument_count == 2
    assert (first[1].args, first[1].id) == (("hello",), "hi")
    assert (second[1].args, second[1].after) == (("single quotes",), ("hi",))
    assert (second[2].args, second[2].sync) == (("bare value",), 1)
    assert (third[0].args, third[0].sync) == (("42",), 1)


def test_thesis_listing_is_read_as_printed():
    doc, text = doc_of(DATA / "syntax" / "thesis_listing.tdl")
    (ct,) = doc.composite_tasks
    assert ct.name == "do_a_penalty_shoot"
    defend, shoot = ct.tasks
    assert [a.name for a in defend.actions] == ["goTo", "locate", "moveTo", "faceObject"]
    assert defend.actions[3].args == ("ball",) and defend.actions[3].id == "defender_ready"
    assert shoot.actions[3].args == ("Ball", "Goal")  # aimAt(args="Ball", "Goal")
    kick = shoot.actions[4]
    assert kick.args == ("ball",) and kick.after == ("defender_ready",)


def all_ranges_exact(doc, text):
    """Every name range covers the name, every string range the quoted string."""
    for r in doc.robots:
        assert text_of(text, r.name_range) == r.name
        assert text_of(text, r.range).startswith("robot")
        for t in r.published_data:
            assert text_of(text, t.name_range) == t.name
            assert text_of(text, t.topic_range)[1:-1] == t.topic
        for a in r.simple_actions:
            assert text_of(text, a.name_range) == a.name
            assert text_of(text, a.range).startswith("simpleAction")
            header = text_of(text, a.header_range)
            assert header.startswith("simpleAction") and header.endswith(":"), header
            assert header.replace(" ", "").endswith(f"{a.name}({','.join(p.name for p in a.parameters)}):") or \
                header.replace(" ", "").endswith(f"{a.name}({','.join(p.name for p in a.parameters)},):"), header
            for p in a.parameters:
                assert text_of(text, p.range) == p.name
        for n in r.ros_nodes:
            assert text_of(text, n.name_range) == n.name
            if not n.is_custom:
                assert text_of(text, n.node_name_range)[1:-1] == n.node_name
    for c in doc.composite_tasks:
        assert text_of(text, c.name_range) == c.name
        for t in c.tasks:
            assert text_of(text, t.name_range) == t.name
            for a in t.actions:
                assert text_of(text, a.name_range) == a.name
                whole = text_of(text, a.range)
                assert whole.startswith(a.name) and whole.rstrip().endswith(":") and "\n" not in whole, whole
                args = text_of(text, a.args_range)
                assert args.startswith("(") and args.endswith(")"), args
                if a.id is not None:
                    assert text_of(text, a.id_range)[1:-1] == a.id
                if a.sync is not None:
                    assert text_of(text, a.sync_range).replace(" ", "") == f"sync({a.sync})"
                for value, rng in zip(a.after, a.after_ranges):
                    assert text_of(text, rng)[1:-1] == value
                for value, rng in zip(a.positional, a.positional_ranges):
                    assert text_of(text, rng) == value
                for rng in a.arg_ranges:
                    assert text_of(text, rng)[0] in "\"'0123456789-."
            # a task's range ends with its last reference, not on the next line
            assert text_of(text, t.range).rstrip().endswith(":")
            assert t.range.end == t.actions[-1].range.end


def code_blocks_map_back(doc, text):
    """Line i of a block's dedented text is source line first_line + i without its first stripped[i]
    characters (and trailing whitespace)."""
    lines = text.split("\n")
    for block in all_code_blocks(doc):
        dedented = block.dedented.split("\n")
        assert len(dedented) == len(block.stripped)
        for i, line in enumerate(dedented):
            source = lines[block.first_line + i].rstrip("\r")
            if line:
                assert source[block.stripped[i]:].rstrip() == line
            else:
                assert not source.strip()


@pytest.mark.parametrize("name", ["syntax/relaxations.tdl", "syntax/thesis_listing.tdl",
                                  "checks/cycles.tdl", "checks/yaml_errors.tdl", "checks/python_errors.tdl"])
def test_ranges_are_exact(name):
    doc, text = doc_of(DATA / name)
    all_ranges_exact(doc, text)
    code_blocks_map_back(doc, text)


def test_ranges_are_exact_in_the_thesis_files(compat_dir):
    for path in sorted(compat_dir.glob("*.tdl")):
        doc, text = doc_of(path)
        all_ranges_exact(doc, text)
        code_blocks_map_back(doc, text)


def test_every_syntax_error_is_reported_once():
    blocks = [
        "robot r{i}:\n    simpleAction a{i}(x y):\n        pass\n",
        "robot s{i}\n    simpleAction b{i}():\n        pass\n",
        "compositeTask c{i}():\n    task t():\n        a0(args=\"x\"\n",
    ]
    text = "".join(blocks[i % 3].format(i=i) for i in range(9))
    doc = parse_document("many.tdl", text)
    errors = [d for d in doc.diagnostics if d.code == "TDL001"]
    assert len(errors) == 9
    assert sorted({d.range.start.line for d in errors}) == sorted(
        n for n, line in enumerate(text.split("\n")) if "x y" in line or line.startswith("robot s")
        or "a0(" in line)
    # the members that did parse are still in the model
    assert sorted(r.name for r in doc.robots) == sorted([f"r{i}" for i in (0, 3, 6)] + [f"s{i}" for i in (1, 4, 7)])
    assert all(len(r.simple_actions) == 1 for r in doc.robots if r.name.startswith("s"))


def test_syntax_error_messages_say_what_was_expected():
    cases = {
        "robot r\n    setup:\n        pass\n": "expected ':'",
        "robot r:\n    simpleAction go(:\n        pass\n": "expected ')', a name",
        "compositeTask c():\n    task t():\n        go(sync(\"1\")):\n": "unexpected string \"1\"; expected an integer",
        "compositeTask c():\n    task t():\n        go(sync(1):\n": "expected ')'",
        "compositeTask c():\n    task t():\n        go(args=\"x):\n": "unterminated string",
        "compositeTask c():\n    task t():\n        go(id=1):\n": "expected a string",
        "robt r:\n    setup:\n        pass\n": "expected 'compositeTask', 'robot'",
    }
    for text, words in cases.items():
        (d,) = [d for d in parse_document("m.tdl", text).diagnostics if d.code == "TDL001"]
        assert words in d.message, (text, d.message)


def test_crlf_line_endings_parse_like_lf():
    lf = (DATA / "syntax" / "relaxations.tdl").read_text(encoding="utf-8")
    crlf = lf.replace("\n", "\r\n")
    a, b = parse_document("f.tdl", lf), parse_document("f.tdl", crlf)
    assert b.diagnostics == ()
    assert a.composite_tasks == b.composite_tasks
    # Robots are equal except for the verbatim text of their code blocks, which keeps its '\r's.
    assert [c.text.replace("\n", "\r\n") for c in all_code_blocks(a)] == [c.text for c in all_code_blocks(b)]
    unverbatim = lambda doc: [dataclasses.replace(c, text="") for c in all_code_blocks(doc)]  # noqa: E731
    assert unverbatim(a) == unverbatim(b)
    strip = lambda doc: [dataclasses.replace(r, setup=None, simple_actions=tuple(  # noqa: E731
        dataclasses.replace(x, code=None) for x in r.simple_actions), ros_nodes=tuple(
        dataclasses.replace(n, code=None, parameters=None) for n in r.ros_nodes)) for r in doc.robots]
    assert strip(a) == strip(b)
    broken = crlf.replace("print(text)", "print(text")
    from tdl_core.checks import check_document
    (py,) = check_document(parse_document("f.tdl", broken))
    line = broken.split("\r\n")[py.range.start.line]
    assert line[py.range.start.column] == "(" and "print(text" in line


def test_tabs_and_spaces_give_the_same_model():
    tabs = "robot r:\n\tsimpleAction go(x):\n\t\tif x:\n\t\t\treturn 1\n\t\treturn 2\n"
    spaces = tabs.replace("\t", "    ")
    a, b = parse_document("t.tdl", tabs), parse_document("s.tdl", spaces)
    assert a.diagnostics == b.diagnostics == ()
    ga, gb = a.robots[0].simple_actions[0], b.robots[0].simple_actions[0]
    assert ga.signature == gb.signature == "go(x)"
    assert ga.code.dedented == "if x:\n\treturn 1\nreturn 2"
    assert gb.code.dedented == "if x:\n    return 1\nreturn 2"


def test_a_code_block_ends_where_its_indentation_does():
    text = "robot r:\n    setup:\n        x = 1\n    # comment\n        y = 2\n    simpleAction go():\n        pass\n"
    doc = parse_document("c.tdl", text)
    assert doc.diagnostics == ()
    assert doc.robots[0].setup.dedented == "x = 1\n# comment\ny = 2"  # the comment stays Python's
    assert check_document(doc) == []  # and does not shift the code (no "unexpected indent")
    assert [a.name for a in doc.robots[0].simple_actions] == ["go"]


@pytest.mark.parametrize("text", ["", "\n\n", "   \n\t\n", "# only a comment\n", "\ufeff", "\x00", "robot",
                                  "robot r:", ":", "(((((", "\t\t\t\tx", "robot r:\n" + "\t" * 200 + "x\n",
                                  "compositeTask c():\n\ttask t():\n\t\t" + "a(" * 300 + "\n"])
def test_odd_inputs_never_raise(text):
    ws = Workspace()
    ws.set_document("odd.tdl", text)
    for d in ws.all_diagnostics():
        assert d.range.start <= d.range.end
        assert d.range.end.line <= text.count("\n")


def test_empty_document_has_no_diagnostics():
    assert parse_document("e.tdl", "").diagnostics == ()
    assert parse_document("e.tdl", "# nothing yet\n\n").diagnostics == ()
