"""The parser's speed paths change nothing: a task line lexed as one REF_LINE token (a header line as
one SA_LINE, TASK_LINE or COMPOSITE_LINE token) gives exactly the model and diagnostics of the same
line lexed token by token (tdl_core.parser._FAST_REFS off), on random lines built from the pieces the
grammar knows, with random damage."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdl_core import parse_document
from tdl_core import parser as tdl_parser

EXAMPLES = int(os.environ.get("TDL_HYPOTHESIS_EXAMPLES", "200"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("TDL_HYPOTHESIS_RANDOM"),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

WS = st.sampled_from(["", "", "", " ", "  ", "\t", " \t", "\f", "\r"])
NAMES = st.sampled_from(["goTo", "a", "_x9", "id", "sync", "after", "args", "task", "robot", "idx", "syncs",
                         "args2", "é", "9a", "compositeTask", "simpleAction"])
STRINGS = st.sampled_from(['"A"', "'b'", '""', '"a\\"b"', "'it\\'s'", '"#"', '")"', '"a', '"\\', "'x\"'",
                           '"tab\there"', '"é"'])
NUMBERS = st.sampled_from(["1", "-1", "0", "01", "1.5", "-.5", "1.", ".", "-", "1.2.3", "1e5", "٣",
                           "12345678901234567", "123456789012345678901"])
VALUES = st.one_of(STRINGS, NUMBERS)


@st.composite
def option(draw) -> str:
    w = lambda: draw(WS)  # noqa: E731
    kind = draw(st.integers(0, 6))
    if kind == 0:
        return f"id{w()}={w()}{draw(STRINGS)}"
    if kind == 1:
        return f"sync{w()}({w()}{draw(NUMBERS)}{w()})"
    if kind == 2:
        items = draw(st.lists(STRINGS, min_size=0, max_size=3))
        return f"after{w()}({w()}{(w() + ',' + w()).join(items)}{draw(st.sampled_from(['', ',']))}{w()})"
    if kind == 3:
        items = draw(st.lists(VALUES, min_size=0, max_size=3))
        return f"args{w()}={w()}({w()}{(w() + ',' + w()).join(items)}{draw(st.sampled_from(['', ',']))}{w()})"
    if kind == 4:
        return f"args{w()}={w()}{draw(VALUES)}"
    if kind == 5:
        return draw(VALUES)
    return draw(NAMES)


@st.composite
def ref_line(draw) -> str:
    w = lambda: draw(WS)  # noqa: E731
    opts = draw(st.lists(option(), max_size=4))
    sep = draw(st.sampled_from([",", ", ", " ,", ",\t", ""]))
    trail = draw(st.sampled_from(["", ",", " , "]))
    tail = draw(st.sampled_from(["", "", " # note", "#", " x", "  ", ":"]))
    line = f"{draw(NAMES)}{w()}({w()}{sep.join(opts)}{trail if opts else ''}{w()}){w()}:{tail}"
    return _damaged(draw, line)  # random damage: a character dropped or doubled


def _damaged(draw, line: str) -> str:
    damage = draw(st.integers(-1, len(line) - 1))
    if damage >= 0 and draw(st.booleans()):
        line = line[:damage] + line[damage + 1:] if draw(st.booleans()) else line[:damage] + line[damage] + line[damage:]
    return line


@st.composite
def header(draw, keyword: str) -> str:
    w = lambda: draw(WS)  # noqa: E731
    params = draw(st.lists(NAMES, max_size=3))
    sep = draw(st.sampled_from([",", ", ", " ,", ",\t", ""]))
    trail = draw(st.sampled_from(["", ",", " , "])) if params else ""
    tail = draw(st.sampled_from(["", "", " # note", " x", "  ", ":"]))
    space = draw(st.sampled_from([" ", " ", "\t", "", "  ", "\f"]))
    return _damaged(draw, f"{keyword}{space}{draw(NAMES)}{w()}({w()}{sep.join(params)}{trail}{w()}){w()}:{tail}")


@st.composite
def task_file(draw) -> str:
    indent = draw(st.sampled_from(["    ", "\t", "  "]))
    out = ["robot r:"]
    for _ in range(draw(st.integers(1, 3))):
        out += [indent + draw(header("simpleAction")), f"{indent * 2}pass"]
        if draw(st.booleans()):
            out.append(f"{indent * 2}return 1")
    out += ["", draw(header("compositeTask"))]
    for t in range(draw(st.integers(1, 3))):
        out.append(indent + draw(header("task")))
        for line in draw(st.lists(ref_line(), min_size=1, max_size=4)):
            out.append(indent * 2 + line)
        if draw(st.booleans()):
            out.append("")
    return "\n".join(out) + draw(st.sampled_from(["\n", "", "\r\n"]))


def _both(text: str):
    fast = parse_document("t.tdl", text)
    tdl_parser._FAST_REFS = False
    try:
        slow = parse_document("t.tdl", text)
    finally:
        tdl_parser._FAST_REFS = True
    return fast, slow


@SETTINGS
@given(text=task_file())
def test_one_token_references_change_nothing(text):
    fast, slow = _both(text)
    assert fast.composite_tasks == slow.composite_tasks
    assert fast.robots == slow.robots
    assert fast.diagnostics == slow.diagnostics


def test_the_fast_path_is_taken_and_can_differ():
    """The test above compares two different parsers: the fast one lexes a reference as one token."""
    lark, post = tdl_parser._build_parser(True)
    post.base = 0
    tree = lark.parse('compositeTask c():\n    task t():\n        goTo(lat, lng, id="a", sync(1)):\n', start="start")
    ref = next(tree.find_data("action_ref"))
    assert [t.type for t in ref.children] == ["REF_LINE"]
    slow, post = tdl_parser._build_parser(False)
    post.base = 0
    ref = next(slow.parse('compositeTask c():\n    task t():\n        goTo(lat):\n', start="start").find_data("action_ref"))
    assert ref.children[0].type == "NAME"


def test_a_reference_read_both_ways():
    text = ('robot r:\n    simpleAction goTo(lat, lng):\n        pass\n\ncompositeTask c(lat, lng):\n'
            '    task t():\n        goTo(lat, lng, id="x", sync(2), after("y", \'z\',), args=("a\\"b", -1.5, 3,)):  # c\n'
            '        goTo( args = "q" , 7 ):\n')
    fast, slow = _both(text)
    assert fast.composite_tasks == slow.composite_tasks and fast.diagnostics == slow.diagnostics
    ref = fast.composite_tasks[0].tasks[0].actions[0]
    assert (ref.id, ref.sync, ref.after, ref.args, ref.positional) == ("x", 2, ("y", "z"), ('a"b', "-1.5", "3"),
                                                                       ("lat", "lng"))


def _skeleton_both(text: str):
    cut = parse_document("r.tdl", text)
    tdl_parser._SKELETON = False
    try:
        whole = parse_document("r.tdl", text)
    finally:
        tdl_parser._SKELETON = True
    return cut, whole


def test_actions_cut_whole_by_the_skeleton_keep_their_ranges():
    """layout.skeleton blanks a simple action's whole block (SA_SKIP): the action, its code and the
    robot (whose last member it is, at the end of the file) keep the ranges a full parse gives."""
    text = ("robot r:\n\tsimpleAction a(x):\n\t\tif x:\n\t\t\tprint(x)  \n\n# note\n\t\treturn 1\n"
            "\tsimpleAction b():\n\t\tpass\t")
    cut, whole = _skeleton_both(text)
    assert cut.robots == whole.robots and cut.diagnostics == whole.diagnostics
    a, b = cut.robots[0].simple_actions
    assert (a.range.end.line, a.range.end.column) == (6, 10) and a.code.first_line == 2
    assert cut.robots[0].range.end == b.range.end and (b.range.end.line, b.range.end.column) == (8, 6)


def test_a_users_cut_mark_is_no_code_block():
    """The mark the skeleton writes (\\x01 in place of the ':') typed by a user is a syntax error."""
    text = "robot r:\n    simpleAction a()\x01\n        pass\n"
    cut, whole = _skeleton_both(text)
    assert cut.robots == whole.robots and cut.diagnostics == whole.diagnostics
    assert [d.code for d in cut.diagnostics] == ["TDL001"]


def test_a_repeated_code_block_is_dedented_once(monkeypatch):
    """The code blocks of a document are dedented once per text (parser._DEDENTED: a large file repeats
    its bodies), read by the line scanner or by the general path alike, with what dedent gives."""
    calls = []
    dedent = tdl_parser.dedent
    monkeypatch.setattr(tdl_parser, "dedent", lambda text: calls.append(text) or dedent(text))
    body = "        x = 1\n        return x\n"
    for text in ("".join(f"robot r{i}:\n    simpleAction a{i}():\n{body}" for i in range(50)),
                 "".join(f"robot r{i}:\n\tsimpleAction a{i}():\n\t\tpass\n" for i in range(50))):  # (tabs: the general path)
        tdl_parser._DEDENTED.clear()
        calls.clear()
        doc = parse_document("f.tdl", text)
        codes = [a.code for r in doc.robots for a in r.simple_actions]
        assert len(codes) == 50 and len(set(calls)) == len(calls) <= 2, calls
        assert all((c.dedented, c.stripped) == dedent(c.text) for c in codes)
