"""Robots of the regular shape are read from the text's lines (parser._Builder._scan_robot, no
layout.split_lines, no lark but one parse per distinct broken action header): the model and the
diagnostics are exactly those of the general path (parser._ROBOT_FILES off: the whole-file parse
when the document is valid, the error recovery when it is not), on random documents of robots and
composite tasks with broken action headers, damaged, misindented, commented and odd lines."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdl_core import parse_document
from tdl_core import parser as tdl_parser

from test_fast_paths import _damaged

EXAMPLES = int(os.environ.get("TDL_HYPOTHESIS_EXAMPLES", "200"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("TDL_HYPOTHESIS_RANDOM"),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

CLEAN_ROBOT_HEADS = st.sampled_from(["robot r:", "robot r1:", "robot  r_2 :", "robot r:   "])
ROBOT_HEADS = st.one_of(CLEAN_ROBOT_HEADS, st.sampled_from(["robot task:", "robot r: # c", "robot r", "robot r-x:",
                                                            "robot r:x", "robot setup:"]))
GOOD_ACTIONS = st.sampled_from(["simpleAction go():", "simpleAction go(a, b):", "simpleAction  g ( a ,b, ) :",
                                "simpleAction go():  # c", "simpleAction task(x):", "simpleAction go(id):",
                                "simpleAction go():  "])
BROKEN_ACTIONS = st.sampled_from(["simpleAction go()", "simpleAction go(a, b)", "simpleAction go()  # x:",
                                  "simpleAction go(1)", "simpleAction go(a b)", "simpleAction go(a,,b)",
                                  "simpleAction go(a\u00e9)", "simpleAction go( )  ", "simpleAction go(a):x",
                                  'simpleAction go("s")', "simpleAction go() # c", "simpleAction 9go()",
                                  "simpleAction go(a, b", "simpleAction go(task)"])
PUBLISHED_HEADS = st.sampled_from(["PublishedData:", "PublishedData:", "PublishedData :", "PublishedData: # c",
                                   "PublishedData", "PublishedData:  "])
CLEAN_TOPICS = st.sampled_from(['lat: "lat"', "lng: 'lng'", 'x : "a b"  ', 'v: "\u00e9"', 'u:"u"'])
TOPICS = st.one_of(CLEAN_TOPICS, st.sampled_from(['task: "t"', 'y: "a" # c', 'z: "a\\"b"', "w: 1"]))
SETUP_HEADS = st.sampled_from(["setup:", "setup :", "setup: # c", "setup"])
CODE = st.sampled_from(["pass", "x = 1  # c", "return x", "# comment", "", "   ", "y", "if x:", "    pass",
                        "z = '\u00e9'", "s = \"a\"", "pass  "])
OTHER_MEMBERS = st.sampled_from(["rosNode n():", 'rosNode pkg("exe", "node"):', "Parameters:", "task t():",
                                 "bogus line", "simpleAction"])
COMPOSITES = st.sampled_from([["compositeTask c(lat, lng):", "    task t():", "        go(lat, lng):"],
                              ["compositeTask d():", "  task u():", "    go():", "    go(id=\"x\"):"],
                              ["compositeTask e()", "    task t():", "        go():"]])
ODD = st.sampled_from(["\t", "\x0b", "\xa0", "\f", "\r", "\x85", "\u2028", "\x1c"])


@st.composite
def robot_file(draw) -> str:
    unit = draw(st.sampled_from(["    ", "  ", " "]))
    base = draw(st.sampled_from(["", "", "", " ", "  "]))
    noisy = draw(st.integers(0, 3)) == 0  # then some lines are damaged or misplaced

    def line(text: str) -> str:
        return _damaged(draw, text) if noisy and draw(st.integers(0, 3)) == 0 else text

    def indent(usual: str) -> str:
        return draw(st.sampled_from([usual, usual, usual, "", usual + " ", usual[:-1]])) if noisy else usual

    heads, topics = (ROBOT_HEADS, TOPICS) if noisy else (CLEAN_ROBOT_HEADS, CLEAN_TOPICS)
    out = draw(st.sampled_from([[], [], ["# robots"], ["", "  # c"]]))
    for _ in range(draw(st.integers(1, 4))):
        if draw(st.integers(0, 4)) == 0:
            out += [base + ln for ln in draw(COMPOSITES)]
            continue
        out.append(indent(base) + line(draw(heads)))
        member = base + unit
        for _ in range(draw(st.integers(0 if noisy else 1, 4))):
            kind = draw(st.integers(0, 9 if noisy else 8))
            body = member + draw(st.sampled_from([unit, unit * 2, unit, " "]))
            if kind <= 5:
                out.append(indent(member) + line(draw(GOOD_ACTIONS if kind <= 2 else BROKEN_ACTIONS)))
                out += [(indent(body) if draw(st.booleans()) else body) + draw(CODE)
                        for _ in range(draw(st.integers(0 if noisy or kind > 2 else 1, 3)))]
            elif kind <= 7:
                out.append(indent(member) + line(draw(PUBLISHED_HEADS)))
                out += [indent(body) + line(draw(topics)) for _ in range(draw(st.integers(0 if noisy else 1, 3)))]
            elif kind == 8:
                out.append(indent(member) + line(draw(SETUP_HEADS)))
                out += [body + draw(CODE) for _ in range(draw(st.integers(0 if noisy else 1, 2)))]
            else:
                out.append(indent(member) + draw(OTHER_MEMBERS))
                out.append(body + "pass")
            if draw(st.integers(0, 5)) == 0:
                out.append(draw(st.sampled_from(["", "   ", "# note", member + "# note"])))
    text = "\n".join(out) + draw(st.sampled_from(["\n", "", "\n# end", "\n   ", "\n\n"]))
    if noisy and draw(st.booleans()):  # a character the scanner leaves to the general path
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(ODD) + text[at:]
    return text


def _general(text: str):
    tdl_parser._ROBOT_FILES = False
    try:
        return parse_document("r.tdl", text)
    finally:
        tdl_parser._ROBOT_FILES = True


def _same(a, b) -> None:
    assert a == b
    assert a.diagnostics == b.diagnostics


@SETTINGS
@given(text=robot_file())
def test_robots_read_from_their_lines_are_the_ones_the_general_path_reads(text):
    _same(parse_document("r.tdl", text), _general(text))


def _scans(text: str) -> bool:
    builder = tdl_parser._Builder("r.tdl", text)
    return builder._scan_task_file() is not None


def test_the_robot_scan_is_taken_for_valid_and_broken_robots(monkeypatch):
    valid = ('robot r:\n    PublishedData:\n        lat: "lat"\n    setup:\n        import math\n'
             '    simpleAction go(a, b):\n        pass\n\n    # c\n    simpleAction stop():\n        x = 1  # y\n'
             'compositeTask c():\n    task t():\n        go(1, 2):\n')
    broken = valid.replace("simpleAction go(a, b):", "simpleAction go(a, b)").replace("stop():", "stop()  # z")
    for text in (valid, broken):
        assert _scans(text)
        _same(parse_document("r.tdl", text), _general(text))
    assert not parse_document("r.tdl", valid).diagnostics
    assert [d.message for d in parse_document("r.tdl", broken).diagnostics] == ["unexpected end of line; expected ':'"] * 2
    # and neither split_lines nor lark reads a valid one (a broken header: lark reads that line's member)
    from tdl_core import layout

    monkeypatch.setattr(layout, "split_lines", lambda text: 1 / 0)
    monkeypatch.setattr(tdl_parser, "_parse_fragment", lambda *a, **k: 1 / 0)
    doc = parse_document("r.tdl", valid)
    assert [a.name for a in doc.robots[0].simple_actions] == ["go", "stop"]
    assert doc.robots[0].setup.text == "        import math"


def test_what_the_robot_scan_leaves_to_the_general_path():
    for text in ("robot r:\n    rosNode n():\n        pass\n",  # another member
                 "robot r:\n    simpleAction go():\n",  # an empty block
                 "robot r:\n    simpleAction go():\n  x\n",  # a line indented less than the members
                 "robot r:\n    PublishedData:\n        lat: \"lat\"  # c\n",  # a comment after a topic
                 "robot r:\n\tsimpleAction go():\n\t\tpass\n",  # a tab
                 "robot r:\n    simpleAction go():\n        pass\x0b\n",  # a vertical tab
                 "robot task:\n    simpleAction go():\n        pass\n"):  # a keyword for a name
        assert not _scans(text), text
        _same(parse_document("r.tdl", text), _general(text))
