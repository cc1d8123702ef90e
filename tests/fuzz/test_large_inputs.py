"""Issue 13 item 2: work grows linearly with the input, and the shortcuts that make big hostile inputs
cheap change nothing.

No wall time is asserted: each test counts work (Python function calls, lark parses, the bytes lark
reads, peak traced memory) for an input of N and of 4N robots and fails when it grows more than about
4x. bench/bench_hostile.py measures the time and memory of the 5 MB inputs themselves.
"""

from __future__ import annotations

import gc
import io
import random
import sys
import tracemalloc

import pytest

from tdl_core import Workspace, parser
from tdl_core.diagnostics import Diagnostic, Severity
from tdl_core.model import CodeBlock, Document, Robot, SimpleAction
from tdl_core.text import Position, Range
from tdl_lsp import python_code
from tdl_lsp.state import ServerState

from . import hostile, targets

GROWTH = 4.6  # what 4x the input may cost at most (a quadratic step would show as 16x)


def _check(text: str) -> str:
    """What `tdl check --format json` does with one file's text, in process."""
    from tdl_cli import check

    ws = Workspace()
    ws.set_document("/tmp/big.tdl", text)
    diags = ws.all_diagnostics()
    out = io.StringIO()
    check.report(ws, [], diags, "json", out)
    return out.getvalue()


def _calls(fn, *args) -> int:
    """Python and C function calls made by fn(*args)."""
    count = 0

    def profile(frame, event, arg):
        nonlocal count
        if event in ("call", "c_call"):
            count += 1

    sys.setprofile(profile)
    try:
        fn(*args)
    finally:
        sys.setprofile(None)
    return count


def _peak(fn, *args) -> int:
    gc.collect()
    tracemalloc.start()
    try:
        fn(*args)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


INPUTS = {
    "an error in every robot": lambda n: hostile.error_in_every_robot(n),
    "valid": lambda n: hostile.valid_file(n, 5),
    "robots and tasks (TDL108)": lambda n: hostile.robots_and_tasks(n),
    "parameters": lambda n: hostile.many_parameters(n * 20),
    "duplicate parameters": lambda n: hostile.many_parameters(n * 20, distinct=False),
    "robots with setup:": lambda n: hostile.robots_with_setup(n),
}


@pytest.mark.parametrize("name", INPUTS)
def test_tdl_check_work_grows_linearly(name):
    make = INPUTS[name]
    _check(make(10))  # parser tables, caches
    small, big = make(100), make(400)
    calls = _calls(_check, big) / _calls(_check, small)
    memory = _peak(_check, big) / _peak(_check, small)
    assert calls < GROWTH, f"{name}: 4x the input made {calls:.1f}x the calls"
    assert memory < GROWTH, f"{name}: 4x the input took {memory:.1f}x the peak memory"


def _lark_work(text: str) -> tuple[int, int]:
    """(lark parses, characters lark read) while parsing `text`."""
    seen = [0, 0]
    real = parser._parse_fragment

    def counting(fragment, *args, **kwargs):
        seen[0] += 1
        seen[1] += len(fragment)
        return real(fragment, *args, **kwargs)

    parser._parse_fragment = counting
    try:
        parser.parse_document("f.tdl", text)
    finally:
        parser._parse_fragment = real
    return seen[0], seen[1]


def test_error_recovery_parses_each_robot_once():
    """A robot whose first action lacks its ':' needs at most one parse (of the whole block, which fails:
    none when the missing ':' says so, _Builder._fails_for_sure); its header, the well-formed action
    and the repeated broken one need no parse of their own. Before: four parses per robot."""
    parses, chars = _lark_work(hostile.error_in_every_robot(400))
    assert parses <= 400 + 2  # (+ the whole-file attempt)
    parser._RECOVERY_SHORTCUTS = False
    try:
        parses_before, _ = _lark_work(hostile.error_in_every_robot(400))
    finally:
        parser._RECOVERY_SHORTCUTS = True
    assert parses_before >= 4 * 400


def _both(text: str) -> tuple[Document, Document]:
    a = parser.parse_document("f.tdl", text)
    parser._RECOVERY_SHORTCUTS = False
    try:
        b = parser.parse_document("f.tdl", text)
    finally:
        parser._RECOVERY_SHORTCUTS = True
    return a, b


EDGES = [
    hostile.error_in_every_robot(30),
    # a body whose last line ends in a vertical tab (lark's fragment is str.rstrip()ed)
    "robot r:\n    simpleAction a()\n        x\n    simpleAction b(p, q):\n        y = 1\x0b\n",
    # a last body line of whitespace only, a comment line last, CRLF, tabs
    "robot r:\n    simpleAction a()\n    simpleAction b():\n        y\n        \x0b\x0b\n",
    "robot r:\n    simpleAction a(\n    simpleAction b():\n        y\n        # done\n",
    "robot r:\r\n\tsimpleAction a()\r\n\tsimpleAction b( p ,q, ):  # c\r\n\t\ty \r\n",
    # headers the shortcut must leave to lark
    "robot r:   # c\n    simpleAction a()\n    simpleAction b():\n        y\n",
    "robot r-x:\n    simpleAction a()\n    simpleAction b():\n        y\n",
    "robot r:\nsimpleAction a()\n    simpleAction b():\n        y\n",
    "robot r\n    simpleAction a():\n        y\n    simpleAction b()\n",
    "  robot r:\n    simpleAction a():\n        y\n    bad line\n",
    "robot r:\n    simpleAction a()\f:\n        y\n    simpleAction b():\n        y\n      z\n",
]


@pytest.mark.parametrize("text", EDGES)
def test_recovery_shortcuts_change_nothing_on_edge_cases(text):
    a, b = _both(text)
    assert a == b and a.diagnostics == b.diagnostics


def test_recovery_shortcuts_change_nothing_on_mutated_files():
    rng = random.Random(1313)
    seeds = targets.seed_texts()
    for _ in range(60):
        text = targets.mutate(rng.choice(seeds), rng, rng.randrange(1, 40))
        a, b = _both(text)
        assert a == b and a.diagnostics == b.diagnostics, text


def test_recovery_shortcuts_change_nothing_when_action_headers_lose_their_colon():
    """The shape `_Builder._fails_for_sure` skips the whole-block parse for, among random damage."""
    rng = random.Random(1314)
    seeds = targets.seed_texts()
    for _ in range(40):
        lines = rng.choice(seeds).split("\n")
        found = [k for k, line in enumerate(lines) if "simpleAction" in line and ":" in line]
        for k in rng.sample(found, min(len(found), rng.randrange(1, 4))):
            lines[k] = lines[k].replace(":", "", 1) if rng.random() < 0.7 else lines[k].rstrip(":") + "  # x:"
        text = "\n".join(lines)
        if rng.random() < 0.5:
            text = targets.mutate(text, rng, rng.randrange(1, 10))
        a, b = _both(text)
        assert a == b and a.diagnostics == b.diagnostics, text


# ----------------------------------------------------------------------------- the language server


def test_lint_budget_finishes_with_what_an_unbudgeted_lint_finds(monkeypatch):
    """A large document's TDL204 warnings come a budget at a time (LINT_BUDGET_S per call), and
    when none is pending any more they are those of one unbudgeted lint; a block that moved keeps its
    warnings, shifted."""
    robots = "".join(f"robot r{i}:\n    simpleAction a{i}(x):\n        import os\n        return y{i}\n"
                     for i in range(40))
    doc = parser.parse_document("file:///a.tdl", robots)
    python_code._LINTED.clear()
    full = python_code.lint_document(doc)
    assert len(full) == 80  # an unused import and an undefined name per action
    monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 10)
    monkeypatch.setattr(python_code, "LINT_BUDGET_S", 0.0)  # one block per call
    python_code._LINTED.clear()
    python_code.lint_source.cache_clear()
    rounds, got = 0, python_code.lint_document(doc)
    while python_code.lint_pending([doc.file]):
        rounds += 1
        got = python_code.lint_document(doc)
    assert rounds >= 39 and got == full
    monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 10**9)
    moved = parser.parse_document("file:///a.tdl", "\n\n" + robots)
    python_code.lint_source.cache_clear()
    calls = _calls(python_code.lint_document, moved)
    shifted = python_code.lint_document(moved)
    assert [(d.message, d.range.start.line - 2, d.range.start.column) for d in shifted] == \
        [(d.message, d.range.start.line, d.range.start.column) for d in full]
    assert calls < _calls(lambda: (python_code._LINTED.clear(), python_code.lint_document(moved))) / 5


def test_each_lint_round_lints_the_next_blocks_and_reads_no_robot_beyond(monkeypatch):
    """A round of a large document's pending lint (the server's: lint_more on the same document) goes
    on where the last one stopped, one budget's worth of blocks at a time, and stops reading robots
    when its budget is spent: N robots' blocks take about N rounds of about the same work each, not a
    pass over every robot per round (a 60k-robot document's round cost ~0.2 s), nor rounds that lint
    nothing (they went through the edit lint, which only counts versions)."""
    monkeypatch.setattr(python_code, "LINT_BUDGETED_BLOCKS", 10)
    monkeypatch.setattr(python_code, "LINT_BUDGET_S", 0.0)  # one block per round
    reads = [0]  # robots a round looks into (each one's names are looked up once)
    known_names = python_code.known_names

    def counted(robot, kind):
        reads[0] += 1
        return known_names(robot, kind)

    monkeypatch.setattr(python_code, "known_names", counted)
    for n in (40, 160):
        doc = parser.parse_document("file:///r.tdl", "".join(
            f"robot r{i}:\n    simpleAction a{i}(x):\n        return y{i}\n" for i in range(n)))
        python_code._LINTED.clear()
        python_code.lint_source.cache_clear()
        first = python_code.lint_document(doc)
        assert len(first) == 1 and python_code.lint_pending([doc.file])
        rounds, reads[0] = 0, 0
        while python_code.lint_pending([doc.file]):
            rounds += 1
            assert rounds <= n
            python_code.lint_more(doc)
        assert rounds == n - 1  # one block each (the first call linted one)
        assert reads[0] <= 4 * rounds  # the robots it lints and stops at (3 a round), not all the others
        assert len(python_code.lint_document(doc)) == n  # an undefined name per action


def test_a_publish_converts_only_the_diagnostics_that_changed():
    s = ServerState()
    uri = "file:///tmp/e.tdl"
    s.set_text(uri, hostile.error_in_every_robot(50))
    first = s.changed_diagnostics(force=[uri])[uri]
    text = s.text(uri).replace("robot r7:", "robot r7x:")
    s.set_text(uri, text)
    again = s.changed_diagnostics(force=[uri])[uri]
    assert len(again) == len(first) == 50
    reused = sum(1 for a, b in zip(first, again) if a is b)
    assert reused >= 45  # the robots not edited: the same objects, not converted again
    fresh = ServerState()
    fresh.set_text(uri, text)
    assert again == fresh.changed_diagnostics(force=[uri])[uri]


def test_a_keystroke_rechecks_only_the_robot_typed_in(monkeypatch):
    """With checks.remember_robot_checks (the language server), a robot object the incremental
    parser hands out again is not checked again; the diagnostics equal a fresh workspace's."""
    from tdl_core import checks

    monkeypatch.setattr(checks, "_ROBOT_CHECKS", {})
    text = "".join(f"robot r{i}:\n    setup:\n        import os\n    simpleAction go(a, a):\n        x = (\n"
                   f"    simpleAction go():\n        pass\n" for i in range(30))
    ws = Workspace()
    ws.set_document("a.tdl", text)
    checked = []
    real = checks._check_robot
    monkeypatch.setattr(checks, "_check_robot", lambda doc, robot, f: checked.append(robot.name) or real(doc, robot, f))
    edited = text.replace("robot r7:\n    setup:\n        import os", "robot r7:\n    setup:\n        import sys")
    ws.set_document("a.tdl", edited)
    assert checked == ["r7"]
    monkeypatch.setattr(checks, "_ROBOT_CHECKS", None)
    fresh = Workspace()
    fresh.set_document("a.tdl", edited)
    assert ws.all_diagnostics() == fresh.all_diagnostics()
    assert len([d for d in fresh.all_diagnostics() if d.code == "TDL101"]) == 60  # parameter, action twice


_BODIES = ["pass", "return x", "return y + x", "import os\nreturn z", "go()\nreturn go", "def go():\n    pass",
           "x = 1", "for i in range(3):\n    q = i", "return _tdl_action_", "tdl.nosuch()", "logger.inf('a')",
           "global go\ngo = 1", "try:\n    pass\nexcept E as e:\n    pass", "lambda: go", "del x\nreturn x",
           "return node", "print(tdl, node, logger)", "import go", "class go:\n    pass", "go = go"]


def test_an_action_linted_under_one_name_warns_as_under_its_own(monkeypatch):
    """An action whose body does not name it is linted as a function of one name (python_code._LINT_NAME),
    so that one body is one lint whatever its action is called: the same warnings, at the same places,
    as when each is linted under its own name (bodies that name it, or the other actions, or the contract,
    or shadow them)."""
    from tdl_core import parser as core_parser

    rnd = random.Random(11)
    texts = []
    for _ in range(60):
        acts = []
        for k in range(rnd.randint(1, 4)):
            name = rnd.choice(["go", "node", "tdl", "logger", "x", "_tdl_action_", f"a{k}", "def_", "run"])
            params = ", ".join(rnd.sample(["x", "y", "go", "_tdl_action_"], rnd.randint(0, 2)))
            body = "\n".join("        " + ln for ln in rnd.choice(_BODIES).split("\n"))
            acts.append(f"    simpleAction {name}({params}):\n{body}\n")
        setup = "    setup:\n        import math\n        w = 2\n" if rnd.random() < 0.3 else ""
        texts.append(f"robot r:\n{setup}{''.join(acts)}")
    linted = 0
    for text in texts:
        doc = core_parser.parse_document("file:///l.tdl", text)
        got = {}
        for one_name in (True, False):
            monkeypatch.setattr(python_code, "_LINT_ONE_NAME", one_name)
            python_code.lint_source.cache_clear()
            python_code._LINTED.clear()
            got[one_name] = python_code.lint_document(doc)
        assert got[True] == got[False], text
        linted += len(got[True])
    assert linted > 30  # warnings were compared, not only empty lists
    monkeypatch.setattr(python_code, "_LINT_ONE_NAME", True)
    doc = core_parser.parse_document("file:///l.tdl", "".join(
        f"robot r{i}:\n    simpleAction ok{i}():\n        pass\n" for i in range(50)))
    python_code.lint_source.cache_clear()
    python_code._LINTED.clear()
    python_code.lint_document(doc)
    assert python_code.lint_source.cache_info().misses == 1  # 50 stubs, one lint


def test_a_publish_makes_no_collection_but_its_settle(monkeypatch):
    """tdl-lsp's publish keeps the collector paused until its settle: a large document's first publish
    freezes its model without any collection (one set off by the first allocation after re-enabling
    traversed all of it, ~0.7 s for 5 MB, and settle then collected all again, ~1.3 s), and a keystroke's
    publish makes one collection, settle's own (an automatic one came first: ~50 ms more)."""
    import asyncio

    from tdl_lsp import server as S

    monkeypatch.setattr(S, "SETTLE_COLLECT_MAX", 20_000)  # (a document of 2000 robots is "large" here)
    collections = []

    def callback(phase, info):
        if phase == "start":
            collections.append(info["generation"])

    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    gc.callbacks.append(callback)
    try:
        ls = S.TdlServer()
        sent = []

        class Writer:
            def write(self, data: bytes) -> None:
                sent.append(data)

        ls.protocol.set_writer(Writer())
        uri = "file:///tmp/big-publish.tdl"
        text = hostile.error_in_every_robot(2000)
        ls.state.open.add(uri)
        ls.state.set_text(uri, text, lazy=True)
        ls._dirty_versions[uri] = 1
        gc.collect()
        gc.freeze()
        collections.clear()
        ls.publish()
        assert len(sent) == 1 and gc.isenabled()
        assert collections == [], collections  # frozen as it is
        for v in (2, 3):
            at = text.index(f"ok{400 * v}")
            text = text[:at] + "z" + text[at:]
            ls.state.set_text(uri, text, lazy=True)
            ls._dirty_versions[uri] = v
            collections.clear()
            ls.publish()
            assert collections == [2], collections  # settle's
        assert len(sent) == 3
    finally:
        gc.callbacks.remove(callback)
        gc.unfreeze()
        asyncio.set_event_loop(None)
        loop.close()
