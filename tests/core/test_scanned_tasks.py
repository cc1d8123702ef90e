"""The parser's speed paths that bypass lark change nothing. Composite tasks of the regular task-file
shape are read without lark (parser._Builder._scan_composites): the model and diagnostics are exactly
those of the token-by-token grammar (parser._FAST_REFS off), on documents mixing robots and composite
tasks with random indentation, blank and comment lines, line endings and damaged lines. Well-formed
simple actions lifted out of lark's text (layout.skeleton's lift_base) give the model of a parse that
reads every line (parser._SKELETON off). dedent's fast path is its line-by-line one."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdl_core import parse_document
from tdl_core import parser as tdl_parser

from test_fast_paths import WS, header, option, ref_line

EXAMPLES = int(os.environ.get("TDL_HYPOTHESIS_EXAMPLES", "200"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("TDL_HYPOTHESIS_RANDOM"),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

INDENTS = st.sampled_from(["", " ", "  ", "    ", "\t", "\t\t", "        ", "  \t", "\f    ", "   "])
CLEAN_REF = st.sampled_from(['goTo(lat, lng):', 'pick("a", id="x"):', 'scan(sync(1), after("x")):  # c',
                             'wait():', 'go( args = ( "a" , 2 ) ) :'])


@st.composite
def mixed_file(draw) -> str:
    unit = draw(st.sampled_from(["    ", "\t", "  "]))
    base = draw(st.sampled_from(["", "", "", "  "]))
    out = []
    for _ in range(draw(st.integers(1, 4))):
        if draw(st.integers(0, 3)) == 0:
            out += [base + "robot r:", base + unit + "simpleAction goTo(lat, lng):", base + unit * 2 + "pass"]
        else:
            out.append(base + draw(st.one_of(st.just("compositeTask c(lat, lng):"), header("compositeTask"))))
            task_indent = draw(st.one_of(st.just(base + unit), INDENTS))
            for _ in range(draw(st.integers(1, 3))):
                out.append(task_indent + draw(st.one_of(st.just("task t():"), header("task"))))
                ref_indent = draw(st.one_of(st.just(task_indent + unit), INDENTS))
                for _ in range(draw(st.integers(0, 3))):
                    indent = draw(st.one_of(st.just(ref_indent), st.just(ref_indent), INDENTS))
                    out.append(indent + draw(st.one_of(CLEAN_REF, ref_line())))
                    if draw(st.integers(0, 5)) == 0:
                        out.append(draw(st.sampled_from(["", "   ", "# note", indent + "# note", "\t"])))
        if draw(st.booleans()):
            out.append("")
    newline = draw(st.sampled_from(["\n", "\r\n"]))
    return newline.join(out) + draw(st.sampled_from(["\n", "", newline + "# end", newline + "   "]))


def _both(text: str):
    fast = parse_document("t.tdl", text)
    tdl_parser._FAST_REFS = False
    try:
        slow = parse_document("t.tdl", text)
    finally:
        tdl_parser._FAST_REFS = True
    return fast, slow


@SETTINGS
@given(text=mixed_file())
def test_scanned_composite_tasks_change_nothing(text):
    fast, slow = _both(text)
    assert fast.composite_tasks == slow.composite_tasks
    assert fast.robots == slow.robots
    assert fast.diagnostics == slow.diagnostics


def test_a_task_file_is_read_without_lark(monkeypatch):
    """The test above compares two different readers: a regular task file never reaches lark."""
    text = ('# tasks\ncompositeTask c(lat, lng):\n    task t():\n        goTo(lat, lng, id="a"):\n\n'
            '        scan():  # x\n    task u():\n\t\tpick("b", after("a")):\n')
    calls = []
    real = tdl_parser._parse_fragment
    monkeypatch.setattr(tdl_parser, "_parse_fragment", lambda *a, **k: calls.append(a) or real(*a, **k))
    doc = parse_document("t.tdl", text)
    assert calls == [] and not doc.diagnostics
    (c,) = doc.composite_tasks
    assert [t.name for t in c.tasks] == ["t", "u"] and [len(t.actions) for t in c.tasks] == [2, 1]
    assert (c.range.start.line, c.range.end.line, c.range.end.column) == (1, 7, 24)
    fast, slow = _both(text)
    assert fast == slow


def test_an_irregular_block_goes_to_lark(monkeypatch):
    """A reference indented unlike its task's others: lark reads that file (and reports the layout)."""
    text = "compositeTask c():\n    task t():\n        goTo():\n          pick():\n"
    fast, slow = _both(text)
    assert fast == slow and [d.code for d in fast.diagnostics] == ["TDL002"]


CODE_CHARS = st.sampled_from(["    ", "\t", " ", "x", "#", "\n", "\n", "\r", "\f", "\v", "\x1c", "\xa0", "\u2003", "é", ""])


@SETTINGS
@given(raw=st.lists(CODE_CHARS, max_size=30).map("".join))
def test_dedent_fast_path_is_the_line_by_line_one(raw):
    assert tdl_parser.dedent(raw) == tdl_parser._dedent_lines(raw)
    indented = "\n".join("\t" + ln for ln in raw.split("\n"))
    assert tdl_parser.dedent(indented) == tdl_parser._dedent_lines(indented)


def _skeleton_both(text: str):
    cut = parse_document("r.tdl", text)
    tdl_parser._SKELETON = False
    try:
        whole = parse_document("r.tdl", text)
    finally:
        tdl_parser._SKELETON = True
    return cut, whole


def test_lifted_actions_keep_their_model():
    """layout.skeleton lifts well-formed simple actions out of lark's text (the parser builds them):
    the robot, its actions in order and its range are those of a parse that reads every line."""
    from tdl_core import layout

    text = ("robot r:\n    simpleAction a(x, y):\n        return x\n    setup:\n        import os\n"
            "    simpleAction b():  # note\n        pass\n\n# c\n        pass  \n"
            "robot s:\n\tsimpleAction only():\n\t\tpass\n\tsimpleAction two():\n\t\tpass\n"
            "robot t:\n    simpleAction x():\n        pass\n  simpleAction y():\n        pass\n")
    lines = layout.split_lines(text)
    _, _, cut, lifted = layout.skeleton(text, lines, True, 0)
    assert lifted == {0: [1, 5], 10: [13]}  # s keeps its first action for the grammar; t is irregular
    fast, slow = _skeleton_both(text)
    assert fast == slow
    assert [a.name for a in fast.robots[0].simple_actions] == ["a", "b"]
    assert fast.robots[0].range.end == fast.robots[0].simple_actions[-1].range.end
    for edit in range(len(text)):
        for damaged in [text[:edit] + text[edit + 1:]] + [text[:edit] + c + text[edit:] for c in " \tx:\n"]:
            fast, slow = _skeleton_both(damaged)
            assert fast == slow, repr(damaged)


def test_an_edited_workspace_equals_a_fresh_one(tmp_path):
    """The keystroke shortcuts of tdl_core.workspace (an index updated from the previous version's,
    a task file's reference lists spliced, composite-task and TDL301 results reused) give the index
    and the diagnostics of a Workspace that reads the same texts afresh, edit after edit: typing,
    deleting, line breaks, renames, in robot files and in the task file."""
    import random
    import re
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from synthetic import make_workspace

    from tdl_core import Workspace

    texts = {p.name: p.read_text(encoding="utf-8") for p in make_workspace(tmp_path, 5, 6, 16, 3)}
    ws = Workspace()
    for name, text in texts.items():
        ws.set_document(name, text)
    ws.all_diagnostics()

    def shape(w):
        index = w._index
        return ({k: [(r.file, r.composite.range, r.task.name, r.ref.range) for r in v] for k, v in index.refs.items()},
                {k: [(r.name, a.range) for r, a in v] for k, v in index.impls.items()},
                {k: sorted(v) for k, v in index.capability.items()}, w.all_diagnostics())

    rng = random.Random(12)
    for _ in range(120):
        name = "tasks.tdl" if rng.random() < 0.5 else rng.choice(sorted(texts))
        text = texts[name]
        names = list(re.finditer(r"simpleAction (\w+)|^\s+(\w+)\(", text, re.M))
        if rng.random() < 0.2 and names:
            m = rng.choice(names)
            g = 1 if m.group(1) else 2
            text = text[:m.end(g)] + rng.choice("XY") + text[m.end(g):]
        else:
            pos = rng.randrange(len(text))
            text = text[:pos] + rng.choice(["x", "", "\n", "(", '"', " "]) + text[pos + rng.randint(0, 1):]
        texts[name] = text
        ws.set_document(name, text)
        fresh = Workspace()
        for n, t in texts.items():
            fresh.set_document(n, t)
        assert shape(ws) == shape(fresh)


def _unmade(ref, key: str) -> bool:
    """Whether the lazily made field `key` of `ref` is still unset."""
    return _slot(ref, key) is _UNSET


_UNSET = object()


def _slot(obj, key: str):
    try:
        return type(obj).__dict__[key].__get__(obj, type(obj))
    except AttributeError:
        return _UNSET


_REF_RE = tdl_parser._line_patterns()[2]


@st.composite
def undamaged_ref_line(draw) -> str:
    w = lambda: draw(WS)  # noqa: E731
    opts = draw(st.lists(option().filter(lambda o: _REF_RE.match(f"a({o}):") is not None), max_size=5))
    sep = draw(st.sampled_from([",", ", ", " ,", ",\t"]))
    return f"{draw(st.sampled_from(['goTo', 'a', '_x9']))}{w()}({w()}{sep.join(opts)}{w()}){w()}:"


@SETTINGS
@given(line=st.one_of(ref_line(), undamaged_ref_line()), line_number=st.integers(0, 5), column=st.integers(0, 9))
def test_a_reference_with_lazy_ranges_is_the_one_read_piece_by_piece(line, line_number, column):
    """parser._ref_at reads a REF_LINE token's name and values, and leaves its ranges to be made when
    first read (model._LazyRanges): the reference is the one parser._ref_at_pieces builds whole,
    whichever field is read first, and so are its copies, pickles and replacements."""
    import copy
    import dataclasses
    import pickle

    _, _, ref_re = tdl_parser._line_patterns()
    m = ref_re.match(line)
    if m is None:
        return
    value = m.group(1)
    eager = tdl_parser._ref_at_pieces(value, line_number, column)
    for first in ("range", "args_range", "arg_ranges", None):
        lazy = tdl_parser._ref_at(value, line_number, column)
        assert all(_unmade(lazy, k) for k in lazy._LAZY)  # the fast path was taken: nothing made yet
        assert (lazy.name, lazy.id, lazy.sync, lazy.after, lazy.args, lazy.positional) == \
               (eager.name, eager.id, eager.sync, eager.after, eager.args, eager.positional)
        assert all(_unmade(lazy, k) for k in lazy._LAZY)
        if first is not None:
            assert getattr(lazy, first) == getattr(eager, first)
        assert lazy == eager and hash(lazy) == hash(eager) and repr(lazy) == repr(eager)
        assert not any(_unmade(lazy, k) for k in lazy._LAZY)
    for make in (copy.copy, copy.deepcopy, lambda r: pickle.loads(pickle.dumps(r)), dataclasses.replace):
        assert make(tdl_parser._ref_at(value, line_number, column)) == eager


def test_a_lazy_reference_has_no_other_attributes():
    ref = tdl_parser._ref_at('go(lat, "a", id="x"):', 3, 4)
    assert not hasattr(ref, "nothing") and not hasattr(ref, "_LAZY_nothing")
    assert ref.range.end.column == 4 + len('go(lat, "a", id="x"):')
    assert not hasattr(ref, "nothing")


LINE_PIECES = st.sampled_from(["robot r:", "  x", "\tsimpleAction a():", "#c", "", " ", "\f  y", "compositeTask c():",
                               "    task t():", "\t\t", "robt q:", "a b:", "z", "  \v", "\x1c", " \t # c", "é:"])


@SETTINGS
@given(lines=st.lists(LINE_PIECES, max_size=10))
def test_split_lines_shortcut_without_a_cr_is_the_general_loop(lines):
    from tdl_core import layout

    text = "\n".join(lines)
    assert layout.split_lines(text) == layout._split_lines(text, True)


@st.composite
def composite_with_dependencies(draw) -> str:
    ids = [f"x{i}" for i in range(5)]
    out = ["compositeTask c():"]
    for t in range(draw(st.integers(1, 3))):
        out.append(f"    task t{t}():")
        for _ in range(draw(st.integers(1, 3))):
            opts = []
            if draw(st.booleans()):
                opts.append(f'id="{draw(st.sampled_from(ids))}"')
            if draw(st.integers(0, 3)) == 0:
                opts.append(f"sync({draw(st.integers(1, 2))})")
            for _ in range(draw(st.integers(0, 2))):
                opts.append(f'after("{draw(st.sampled_from(ids))}")')
            out.append(f"        a({', '.join(opts)}):")
    return "\n".join(out) + "\n"


@SETTINGS
@given(text=composite_with_dependencies())
def test_the_quick_acyclic_answer_is_the_search(text):
    """checks._check_cycles answers the usual composite task (every edge forward) without its search:
    the same diagnostics as the search on random ids, syncs and afters (cycles among them)."""
    from tdl_core import checks

    (ct,) = parse_document("t.tdl", text).composite_tasks
    assert checks._check_cycles(ct) == checks._cycle_search(ct)


REF_PIECES = st.sampled_from(['"', "(", ")", ",", "=", ":", " ", "\t", "a", "x", "id", "sync", "after", "args", "1",
                              "-2.5", '"s"', '"a b"', "'q'", "\\", "\r", "é", "#"])


def _outcome(fn, value):
    try:
        return fn(value)
    except ValueError:  # (a sync group that is no integer: never in a REF_LINE token)
        return "ValueError"


@SETTINGS
@given(line=st.one_of(ref_line(), undamaged_ref_line(), st.lists(REF_PIECES, max_size=16).map("".join),
                      st.lists(REF_PIECES, max_size=12).map(lambda p: "go(" + "".join(p) + "):")))
def test_a_reference_read_between_its_strings_is_the_one_read_token_by_token(line):
    """parser._ref_values cuts a text at its double quotes and reads what lies between two strings
    once per text (parser._between): the values are those of the token-by-token reading, on REF_LINE
    tokens and on any other text alike."""
    _, _, ref_re = tdl_parser._line_patterns()
    m = ref_re.match(line)
    for value in ([m.group(1)] if m is not None else []) + [line]:
        assert _outcome(tdl_parser._ref_values.__wrapped__, value) == \
               _outcome(tdl_parser._ref_values_by_tokens, value)


def test_the_reading_between_strings_is_taken():
    value = 'go(lat, args=("a", 2), after("x", "y"), sync(3), id="i"):'
    tdl_parser._between.cache_clear()
    assert tdl_parser._ref_values.__wrapped__(value) == ("go", "i", 3, ("x", "y"), ("a", "2"), ("lat",))
    assert set(tdl_parser._BETWEEN) == {(0, 0, "go(lat, args=("), (1, 5, ", 2), after("), (1, 3, ", "),
                                        (1, 3, "), sync(3), id="), (2, 0, "):")}


PLAIN_REF = st.sampled_from(['goTo(lat, lng):', 'pick("a", id="x"):', 'scan(sync(1), after("x")):  # c', 'wait():',
                             'go( args = ( "a" , 2 ) ) :', 'go(args=("a", "b"), after("x", "y"), id="z"):',
                             'go("q, r", 3, -1.5, x):', 'go(id="")  :', "go(args='s'):", 'go(sync(12)):'])


@st.composite
def plain_task_file(draw) -> str:
    """Mostly what `_Builder._scan_task_file` reads (spaces, LF), and now and then a line it does not."""
    unit = draw(st.sampled_from(["    ", "  ", " "]))
    base = draw(st.sampled_from(["", "", "", "  ", " "]))
    noisy = draw(st.integers(0, 3)) == 0  # then some lines are damaged, tabbed or misplaced
    out = draw(st.sampled_from([[], [], ["# tasks"], ["", "  # c"], ["robot r:"], ["  x"]]) if noisy else
               st.sampled_from([[], ["# tasks"], ["", "  # c"]]))
    for _ in range(draw(st.integers(1, 4))):
        out.append(base + (draw(header("compositeTask")) if noisy and draw(st.booleans()) else
                           draw(st.sampled_from(["compositeTask c(lat, lng):", "compositeTask d():",
                                                 "compositeTask e( a ,b , ) :"]))))
        task_indent = base + (draw(st.sampled_from([unit, unit * 2, "", " "])) if noisy else unit)
        for _ in range(draw(st.integers(0 if noisy else 1, 3))):
            out.append(task_indent + (draw(header("task")) if noisy and draw(st.booleans()) else
                                      draw(st.sampled_from(["task t():", "task u(a, b):"]))))
            ref_indent = task_indent + (draw(st.sampled_from([unit, unit * 2, "", " "])) if noisy else
                                        draw(st.sampled_from([unit, unit * 2])))
            for _ in range(draw(st.integers(0 if noisy else 1, 3))):
                indent = draw(st.one_of(st.just(ref_indent), INDENTS)) if noisy else ref_indent
                out.append(indent + draw(st.one_of(PLAIN_REF, ref_line(), undamaged_ref_line()) if noisy else PLAIN_REF))
                if draw(st.integers(0, 5)) == 0:
                    out.append(draw(st.sampled_from(["", "   ", "# note", indent + "# note"] + (["x"] if noisy else []))))
        if draw(st.booleans()):
            out.append("")
    return "\n".join(out) + draw(st.sampled_from(["\n", "", "\n# end", "\n   ", "\n\n"]))


def _general(text: str):
    tdl_parser._TASK_FILES = False
    try:
        return parse_document("t.tdl", text)
    finally:
        tdl_parser._TASK_FILES = True


@SETTINGS
@given(text=st.one_of(plain_task_file(), mixed_file()))
def test_a_task_file_read_from_its_lines_is_the_one_read_the_general_way(text):
    """parser._Builder._scan_task_file (no layout.split_lines, no lark) gives the document that the
    general path (split lines, `_scan_composites`, lark for what is left) makes, or leaves it to it."""
    fast, general = parse_document("t.tdl", text), _general(text)
    assert fast == general
    assert fast.diagnostics == general.diagnostics
    _, slow = _both(text)  # and the token-by-token grammar's
    assert fast == slow and fast.diagnostics == slow.diagnostics


def test_a_plain_task_file_is_read_without_split_lines(monkeypatch):
    from tdl_core import layout

    text = ('# tasks\n\ncompositeTask c(lat, lng):\n    task t():\n        goTo(lat, lng, id="a"):\n\n'
            '        scan():  # x\n    task u():\n        pick("b", after("a")):\ncompositeTask d():\n'
            '  task v():\n      goTo(1, 2):\n')
    general = _general(text)
    monkeypatch.setattr(layout, "split_lines", lambda text: 1 / 0)
    monkeypatch.setattr(tdl_parser, "_parse_fragment", lambda *a, **k: 1 / 0)
    doc = parse_document("t.tdl", text)
    assert doc == general and not doc.diagnostics and [c.name for c in doc.composite_tasks] == ["c", "d"]
    assert [len(t.actions) for c in doc.composite_tasks for t in c.tasks] == [2, 1, 1]
