"""A line indented with tabs under lines indented with spaces (or the reverse) gets an error that
says so, wherever the mix makes the parse or Python go wrong."""

from __future__ import annotations

import pytest

from tdl_core import Workspace

CASES = [
    # (text, line, whether another TDL002 is there too)
    ("robot r:\n  simpleAction a():\n    pass\n\tsimpleAction b():\n\t\tpass\n", 3, False),  # tab under 2 spaces
    ("robot r:\n\tsimpleAction a():\n\t\tpass\n  simpleAction b():\n    pass\n", 3, True),  # 2 spaces under tabs
    ("compositeTask C():\n    task t():\n        a():\n\tb():\n", 3, False),
]


def _diags(text):
    ws = Workspace()
    ws.set_document("m.tdl", text)
    return ws.all_diagnostics()


@pytest.mark.parametrize("text,line,other", CASES)
def test_the_mix_is_named(text, line, other):
    diags = _diags(text)
    said = [d for d in diags if d.code == "TDL002" and "indented with" in d.message and d.range.start.line == line]
    assert len(said) == 1 and said[0].is_error, [(d.code, d.range.start.line, d.message) for d in diags]
    kind = "tabs" if "\t" in text.split("\n")[line] else "spaces"
    assert f"this line is indented with {kind}" in said[0].message
    if other:  # the parser's own TDL002 carries the explanation, not a second one
        assert said[0].message.startswith("unindent does not match")


def test_a_consistent_file_or_an_equal_width_gets_nothing():
    assert _diags("robot r:\n\tsimpleAction a():\n\t\tpass\n") == []
    # four spaces and a tab are the same width: accepted, nothing to say
    assert [d for d in _diags("robot r:\n    simpleAction a():\n        pass\n\tsimpleAction b():\n\t\tpass\n")
            if d.is_error] == []
    # an error on a line whose indentation matches the lines above: no talk of tabs
    diags = _diags("robot r:\n    simpleAction a():\n        pass(\n")
    assert diags and not any("indented with" in d.message for d in diags)


def test_a_second_setup_is_reported_not_lost():
    """The model keeps one setup: per robot; a second one (whose code would replace the first) is TDL101,
    before and after an edit (the incremental parse goes through the same check)."""
    text = "robot r:\n    setup:\n        x = 1\n    simpleAction a():\n        pass\n    setup:\n        y = 2\n"
    ws = Workspace()
    for version in (text, text.replace("y = 2", "y = 3")):
        ws.set_document("s.tdl", version)
        [d] = [d for d in ws.all_diagnostics() if d.code == "TDL101"]
        assert d.range.start.line == 5 and "second setup:" in d.message
        assert d.related[0].range.start.line == 1
    # `setup:` inside Python (a string, say) is not a header
    ws.set_document("s.tdl", "robot r:\n    setup:\n        x = '''\n        setup:\n        '''\n")
    assert [d for d in ws.all_diagnostics() if d.code == "TDL101"] == []
