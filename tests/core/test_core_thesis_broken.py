"""A deliberately broken copy of the thesis project (data/projects/thesis_broken): every problem the
issue lists is reported with the right code at the right line and column.

The expectations below were written from the edited files themselves (the line numbers by grep, the
columns by counting: a tab is one column), not copied from the tool's output.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tdl_core import Severity, load_workspace

PROJECT = Path(__file__).resolve().parent / "data" / "projects" / "thesis_broken"

# (file, 1-based line, 1-based column, code, severity, a word the message must contain)
EXPECTED = [
    ("youbot.tdl", 160, 33, "TDL001", "error", "expected ':'"),          # simpleAction moveForward(_time)
    ("rover.tdl", 52, 3, "TDL002", "error", "unindent"),                 # two spaces among tabs
    ("rover.tdl", 1, 8, "TDL101", "error", "robot 'rover'"),             # pc.tdl renamed to rover
    ("rover.tdl", 97, 15, "TDL101", "error", "moveForward"),             # simple action twice
    ("pc.tdl", 36, 10, "TDL101", "error", "odometry_source"),            # ROS node twice
    ("tasks.tdl", 24, 15, "TDL101", "error", "Play_Ball"),               # composite task twice
    ("tasks.tdl", 27, 7, "TDL101", "error", "defend_goal"),              # task twice
    ("tasks.tdl", 9, 3, "TDL102", "error", "did you mean 'jumpToBall'"),
    ("tasks.tdl", 17, 11, "TDL103", "error", "2 argument"),              # turnLeft(args=("360", "90"))
    ("tasks.tdl", 10, 18, "TDL104", "error", "after('2')"),
    ("tasks.tdl", 40, 29, "TDL105", "error", "'spin'"),
    ("tasks.tdl", 32, 3, "TDL106", "error", "Deadlock"),
    ("tasks.tdl", 43, 7, "TDL107", "error", "needs_two_robots"),
    ("tasks.tdl", 47, 15, "TDL108", "warning", "3 robots"),
    ("tasks.tdl", 57, 17, "TDL109", "warning", "single member"),
    ("tasks.tdl", 60, 26, "TDL109", "error", "twice in task 'two'"),
    ("youbot.tdl", 45, 41, "TDL201", "error", "invalid syntax"),         # ... orientation.w = = 1
    ("rover.tdl", 41, 11, "TDL201", "error", "never closed"),            # pi.write(24, 1
    ("youbot.tdl", 355, 22, "TDL202", "error", "mapping values"),        # static_map: false: true
    ("rover.tdl", 4, 8, "TDL203", "error", "/rover//lat"),
    ("youbot.tdl", 345, 35, "TDL203", "error", "gmapping-node"),
    ("turtlebot.tdl", 160, 15, "TDL301", "hint", "moveForward"),
]


@pytest.fixture(scope="module")
def diagnostics():
    ws, errors = load_workspace([str(PROJECT)])
    assert errors == []
    return [(Path(d.file).name, d.range.start.line + 1, d.range.start.column + 1, d.code, d.severity.value,
             d.message, d) for d in ws.all_diagnostics()]


@pytest.mark.parametrize("file,line,column,code,severity,words", EXPECTED,
                         ids=[f"{e[3]}-{e[0]}:{e[1]}" for e in EXPECTED])
def test_problem_is_reported_at_its_place(diagnostics, file, line, column, code, severity, words):
    here = [d for d in diagnostics if d[0] == file and d[1] == line and d[3] == code]
    assert here, f"no {code} on {file}:{line}; there: {[d[:4] for d in diagnostics if d[0] == file]}"
    f, l, c, _, sev, message, _d = here[0]
    assert (c, sev) == (column, severity), message
    assert words in message


def test_every_code_of_the_issue_is_exercised():
    codes = {e[3] for e in EXPECTED}
    assert codes == {"TDL001", "TDL002", "TDL101", "TDL102", "TDL103", "TDL104", "TDL105", "TDL106",
                     "TDL107", "TDL108", "TDL109", "TDL201", "TDL202", "TDL203", "TDL301"}


def test_nothing_unexpected_beyond_unused_hints(diagnostics):
    """Besides the planted problems only TDL301 hints (actions no task uses) may appear."""
    planted = {(e[0], e[1], e[3]) for e in EXPECTED}
    extra = [d[:6] for d in diagnostics if (d[0], d[1], d[3]) not in planted and d[3] != "TDL301"]
    assert extra == []


def test_errors_in_one_block_do_not_hide_others(diagnostics):
    """youbot.tdl has a syntax error (TDL001) in one simple action, and a Python error, a YAML error
    and a bad node name in other blocks of the same robot: all four are found."""
    youbot = {d[3] for d in diagnostics if d[0] == "youbot.tdl" and d[4] == "error"}
    assert youbot == {"TDL001", "TDL201", "TDL202", "TDL203"}


def test_cycle_lists_its_members(diagnostics):
    cycle = next(d[6] for d in diagnostics if d[3] == "TDL106")
    assert 'turnLeft(id="a")' in cycle.message and 'turnRight(id="b")' in cycle.message
    assert [r.range.start.line + 1 for r in cycle.related] == [34]


def test_unknown_action_carries_quick_fix_data(diagnostics):
    d = next(d[6] for d in diagnostics if d[3] == "TDL102")
    assert d.data["name"] == "jumpToBal"
    assert d.data["suggestions"][0] == "jumpToBall"
    assert d.severity is Severity.ERROR
