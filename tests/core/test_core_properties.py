"""Property tests: random edits of real files never make the core raise, and every position it
returns (diagnostics, related places, model ranges) lies inside the edited document."""

from __future__ import annotations

import os
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdl_core import LineIndex, Position, Workspace, parse_document
from tdl_core.checks import all_code_blocks
from tdl_core.parser import normalize_line_breaks

HERE = Path(__file__).resolve().parent
COMPAT = HERE.parents[1] / ".." / "shared" / "compat" / "original-tdl"
EXAMPLES = int(os.environ.get("TDL_HYPOTHESIS_EXAMPLES", "200"))


def _sources() -> list[tuple[str, str]]:
    """The thesis's files when ../shared is there, and always some of our own data files."""
    files = sorted(COMPAT.glob("*.tdl")) if COMPAT.is_dir() else []
    files += [HERE / "data" / "syntax" / "relaxations.tdl", HERE / "data" / "syntax" / "thesis_listing.tdl",
              HERE / "data" / "checks" / "yaml_errors.tdl", HERE / "data" / "checks" / "cycles.tdl"]
    return [(f.name, f.read_text(encoding="utf-8")) for f in files]


SOURCES = _sources()
TASKS = next((t for n, t in SOURCES if n == "tasks.tdl"), SOURCES[-1][1])
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("TDL_HYPOTHESIS_RANDOM"),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Characters that matter to TDL, Python or YAML, and some that matter to nobody.
ALPHABET = st.sampled_from(list(":()\"',=#\t \n\r\\{}[]-~/_.@$;") + ["a", "Z", "0", "9", "é", "\u00a0",
                                                                      "\ufeff", "\x00", "𝔸", "robot ",
                                                                      "task ", "simpleAction ", "sync(",
                                                                      "after(", "id=", "args=", "\t\t"])


def _inside(index: LineIndex, pos: Position) -> bool:
    if not (0 <= pos.line < index.line_count):
        return False
    return 0 <= pos.column <= index.line_end(pos.line) - index.line_starts[pos.line]


def _check_range(index: LineIndex, rng, what) -> None:
    assert _inside(index, rng.start) and _inside(index, rng.end), (what, rng)
    assert rng.start <= rng.end, (what, rng)


def check_invariants(name: str, text: str) -> None:
    ws = Workspace()
    ws.set_document(name, text)
    ws.set_document("other/tasks.tdl", TASKS)  # cross-file checks run against the edited file too
    text = normalize_line_breaks(text)  # a lone '\r' ends a line (the positions count it)
    index = LineIndex(text)
    for d in ws.diagnostics(name)[name]:
        _check_range(index, d.range, d)
        assert d.code and d.message
        for r in d.related:
            if r.file == name:
                _check_range(index, r.range, r)
    doc = ws.document(name)
    for robot in doc.robots:
        _check_range(index, robot.range, robot.name)
        assert text[index.offset(robot.name_range.start):index.offset(robot.name_range.end)] == robot.name
        for a in robot.simple_actions:
            for rng in (a.range, a.name_range, a.header_range):
                _check_range(index, rng, a.name)
            assert text[index.offset(a.name_range.start):index.offset(a.name_range.end)] == a.name
        for t in robot.published_data:
            _check_range(index, t.topic_range, t)
        for n in robot.ros_nodes:
            _check_range(index, n.range, n.name)
    for ct in doc.composite_tasks:
        _check_range(index, ct.range, ct.name)
        assert text[index.offset(ct.name_range.start):index.offset(ct.name_range.end)] == ct.name
        for task, ref in ct.refs():
            for rng in (task.range, ref.range, ref.name_range, ref.args_range, *ref.after_ranges,
                        *ref.arg_ranges, *ref.positional_ranges):
                _check_range(index, rng, ref.name)
            assert text[index.offset(ref.name_range.start):index.offset(ref.name_range.end)] == ref.name
    lines = text.split("\n")
    for block in all_code_blocks(doc):
        _check_range(index, block.range, block.language)
        for i, line in enumerate(block.dedented.split("\n")):
            if line:
                assert lines[block.first_line + i].rstrip("\r")[block.stripped[i]:].rstrip() == line
    # deterministic: the same text parses to the same model and diagnostics
    again = parse_document(name, text)
    assert again.robots == doc.robots and again.composite_tasks == doc.composite_tasks
    assert sorted(map(repr, again.diagnostics)) == sorted(map(repr, doc.diagnostics))


char_edit = st.tuples(st.sampled_from(["insert", "delete", "replace"]), st.integers(min_value=0),
                      st.integers(min_value=1, max_value=8), ALPHABET)


@SETTINGS
@given(which=st.integers(min_value=0, max_value=len(SOURCES) - 1), edits=st.lists(char_edit, min_size=1, max_size=6))
def test_character_edits(which, edits):
    name, text = SOURCES[which]
    for kind, pos, length, chars in edits:
        pos = pos % (len(text) + 1)
        if kind == "insert":
            text = text[:pos] + chars + text[pos:]
        elif kind == "delete":
            text = text[:pos] + text[pos + length:]
        else:
            text = text[:pos] + chars + text[pos + len(chars):]
    check_invariants(name, text)


line_edit = st.tuples(st.sampled_from(["delete", "duplicate", "move", "swap", "blank", "truncate"]),
                      st.integers(min_value=0), st.integers(min_value=0))


@SETTINGS
@given(which=st.integers(min_value=0, max_value=len(SOURCES) - 1), edits=st.lists(line_edit, min_size=1, max_size=5))
def test_line_edits(which, edits):
    name, text = SOURCES[which]
    lines = text.split("\n")
    for kind, a, b in edits:
        if not lines:
            break
        i, j = a % len(lines), b % len(lines)
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(j, lines[i])
        elif kind == "move":
            lines.insert(j, lines.pop(i))
        elif kind == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "blank":
            lines.insert(i, " \t "[: b % 4])
        else:
            lines[i] = lines[i][: b % (len(lines[i]) + 1)]
    check_invariants(name, "\n".join(lines))


indent_edit = st.tuples(st.sampled_from(["add_tab", "add_spaces", "remove_one", "remove_all", "tabs_to_spaces",
                                         "spaces_to_tabs"]),
                        st.integers(min_value=0), st.integers(min_value=1, max_value=8))


@SETTINGS
@given(which=st.integers(min_value=0, max_value=len(SOURCES) - 1), edits=st.lists(indent_edit, min_size=1, max_size=6),
       whole_block=st.booleans())
def test_indentation_edits(which, edits, whole_block):
    name, text = SOURCES[which]
    lines = text.split("\n")
    for kind, a, n in edits:
        i = a % len(lines)
        targets = range(i, min(len(lines), i + (n if whole_block else 1)))
        for k in targets:
            ln = lines[k]
            if kind == "add_tab":
                ln = "\t" + ln
            elif kind == "add_spaces":
                ln = " " * n + ln
            elif kind == "remove_one":
                ln = ln[1:] if ln[:1] in (" ", "\t") else ln
            elif kind == "remove_all":
                ln = ln.lstrip(" \t")
            elif kind == "tabs_to_spaces":
                body = ln.lstrip("\t")
                ln = " " * (4 * (len(ln) - len(body))) + body
            else:
                body = ln.lstrip(" ")
                ln = "\t" * ((len(ln) - len(body)) // 4) + " " * ((len(ln) - len(body)) % 4) + body
            lines[k] = ln
    check_invariants(name, "\n".join(lines))


def test_the_invariants_can_fail():
    """The checker itself rejects a position outside the document (so the properties can fail)."""
    index = LineIndex("ab\ncd")
    assert _inside(index, Position(1, 2)) and not _inside(index, Position(1, 3))
    assert not _inside(index, Position(2, 0))


BROKEN_YOUBOT = HERE / "data" / "projects" / "thesis_broken" / "youbot.tdl"
# Typing `robot ` at the start of a line really starts a new robot, which then owns the members below
# it, and a `#` before a header comments it out, so that its body joins the block above (as in
# Python): both restructure the file rather than break one block, so this test leaves them out.
local_edit = st.tuples(st.sampled_from(["insert", "delete", "replace"]), st.integers(min_value=0),
                       st.integers(min_value=1, max_value=8), ALPHABET.filter(lambda c: c not in ("robot ", "#")))


@SETTINGS
@given(edits=st.lists(local_edit, min_size=1, max_size=6))
def test_edits_in_one_block_never_hide_diagnostics_of_others(edits):
    """thesis_broken/youbot.tdl has a Python error in goTo (line 45), a syntax error in the header of
    moveForward (line 160), a bad node name (345) and a YAML error (355). Random edits confined to
    the members between them (jumpToGoal, jumpToBall, kickBall: lines 57-159) never hide any of the
    four; the later ones only move down or up by the lines the edits added or removed."""
    text = BROKEN_YOUBOT.read_text(encoding="utf-8")
    index = LineIndex(text)
    lo, hi = index.line_starts[56], index.line_starts[159] - 1  # edit inside [lo, hi): keep the last '\n'
    middle = text[lo:hi]
    for kind, pos, length, chars in edits:
        pos = pos % (len(middle) + 1)
        if kind == "insert":
            middle = middle[:pos] + chars + middle[pos:]
        elif kind == "delete":
            middle = middle[:pos] + middle[pos + length:]
        else:
            middle = middle[:pos] + chars + middle[pos + len(chars):]
    edited = text[:lo] + middle + text[hi:]
    # (a lone '\r' is a line break too)
    shift = normalize_line_breaks(edited).count("\n") - normalize_line_breaks(text).count("\n")
    ws = Workspace()
    ws.set_document("youbot.tdl", edited)
    found = {(d.code, d.range.start.line + 1, d.range.start.column + 1) for d in ws.all_diagnostics()}
    assert ("TDL201", 45, 41) in found
    assert ("TDL001", 160 + shift, 33) in found
    assert ("TDL203", 345 + shift, 35) in found
    assert ("TDL202", 355 + shift, 22) in found


@SETTINGS
@given(which=st.integers(min_value=0, max_value=len(SOURCES) - 1), edits=st.lists(char_edit, min_size=0, max_size=4))
def test_blanking_code_blocks_changes_nothing(which, edits):
    """The parser's fast path (a whole-file parse that skips the inside of code blocks) gives exactly
    the model and diagnostics of a parse that reads every line, on real files and edits of them."""
    from tdl_core import parser as tdl_parser

    name, text = SOURCES[which]
    for kind, pos, length, chars in edits:
        pos = pos % (len(text) + 1)
        text = text[:pos] + chars + text[pos + (length if kind == "delete" else 0):]
    fast = parse_document(name, text)
    tdl_parser._SKELETON = False
    try:
        slow = parse_document(name, text)
    finally:
        tdl_parser._SKELETON = True
    assert fast.robots == slow.robots and fast.composite_tasks == slow.composite_tasks
    assert fast.diagnostics == slow.diagnostics
