"""The Workspace's incremental parser must give exactly what a whole-file parse gives."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdl_core import parse_document
from tdl_core.incremental import IncrementalParser

COMPAT = Path(__file__).resolve().parents[2] / ".." / "shared" / "compat" / "original-tdl"
HERE = Path(__file__).resolve().parent

SAMPLE = """robot a:
\tsimpleAction goTo(lat,lng):
\t\tprint(lat, lng)

robot b:
\tsimpleAction kick():
\t\tpass

compositeTask Play(lat,lng):
\ttask one():
\t\tgoTo(lat,lng):
\t\tkick(id="k"):
\ttask two():
\t\tkick(after("k")):
"""


def sources() -> list[tuple[str, str]]:
    files = sorted(COMPAT.glob("*.tdl")) if COMPAT.is_dir() else []
    return [("sample.tdl", SAMPLE)] + [(f.name, f.read_text()) for f in files]


def same(a, b) -> None:
    assert a.robots == b.robots
    assert a.composite_tasks == b.composite_tasks
    assert sorted(a.diagnostics, key=repr) == sorted(b.diagnostics, key=repr)


@pytest.mark.parametrize("name,text", sources(), ids=lambda v: v if isinstance(v, str) and v.endswith(".tdl") else "")
def test_cold_parse_equals_whole_parse(name: str, text: str) -> None:
    same(IncrementalParser().parse(name, text), parse_document(name, text))


def test_blocks_moved_down_are_shifted_not_reparsed() -> None:
    p = IncrementalParser()
    p.parse("s.tdl", SAMPLE)
    misses = p.misses
    edited = "# a comment\n\n" + SAMPLE
    doc = p.parse("s.tdl", edited)
    assert p.misses == misses  # every block came from the cache
    same(doc, parse_document("s.tdl", edited))
    assert doc.robots[0].name_range.start.line == 2


edit = st.tuples(st.integers(min_value=0), st.integers(min_value=0, max_value=6),
                 st.sampled_from(["", "x", "\n", "\t", "  ", ":", "(", '"', "robot z:\n", "\ttask t():\n"]))


@settings(max_examples=int(__import__("os").environ.get("TDL_HYPOTHESIS_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(which=st.integers(min_value=0, max_value=100), edits=st.lists(edit, min_size=1, max_size=3))
def test_warm_parse_after_edits_equals_whole_parse(which: int, edits) -> None:
    name, text = sources()[which % len(sources())]
    p = IncrementalParser()
    p.parse(name, text)
    for pos, delete, insert in edits:
        pos = pos % (len(text) + 1)
        text = text[:pos] + insert + text[pos + delete:]
        same(p.parse(name, text), parse_document(name, text))


def test_an_edit_inside_one_simple_action_reparses_only_that_action() -> None:
    p = IncrementalParser()
    p.parse("s.tdl", SAMPLE)
    p.parse("s.tdl", SAMPLE + "\n")  # first edit: members are read one by one from now on
    before = p.member_parses
    edited = SAMPLE.replace("print(lat, lng)", "print(lng, lat)")
    doc = p.parse("s.tdl", edited)
    assert p.member_parses == before + 1
    same(doc, parse_document("s.tdl", edited))
    assert "print(lng, lat)" in doc.robots[0].simple_actions[0].code.text


def test_block_starts_after_an_edit_equal_a_whole_scan() -> None:
    """The block starts of an edited text, from the previous text's (the edited lines scanned again,
    the rest kept or shifted), are those a scan of the whole text finds."""
    import random

    from tdl_core.incremental import _top_level_starts, _top_level_starts_after_edit

    rng = random.Random(13)
    base = (SAMPLE.replace("\t", "    ") + "\n# c\n\n  robot x:\n\trobot y:\n" + SAMPLE
            + "robot r:\n    simpleAction go()\n        pass\n")
    alphabet = ["\n", " ", "\t", "#", "r", "robot z:\n", "compositeTask Q():\n", "\n\n", ":", "x", "\r\n", "\f"]
    bases = [base, "not an item\n" + base]  # (a first line that is a block by being first, not by its content)
    text, used, first = base, 0, 0
    for trial in range(2000):
        old = text if trial % 40 else bases[trial // 40 % 2]
        starts = _top_level_starts(old)
        if starts is None:
            text = base
            continue
        text = old
        for _ in range(rng.randint(1, 2)):
            i = rng.randint(0, len(text)) if rng.random() < 0.8 else rng.randint(0, 12)  # (the first line, often)
            j = min(len(text), i + rng.choice([0, 0, 1, 2, 5, 30]))
            text = text[:i] + "".join(rng.choice(alphabet) for _ in range(rng.choice([0, 1, 1, 2, 4]))) + text[j:]
        got = _top_level_starts_after_edit(old, starts, text)
        if got is not None:
            used += 1
            first += text[:12] != old[:12]
            assert got == _top_level_starts(text), (old, text)
    assert used > 1000 and first > 100  # the edited scan was the one compared, mostly; edits of the first line too


def _shift_sources() -> list[str]:
    import sys

    sys.path.insert(0, str(HERE.parent))
    from fuzz import hostile

    root = HERE.parents[1]
    files = sorted(root.glob("examples/**/*.tdl")) + sorted((HERE / "data").glob("**/*.tdl"))
    texts = [text for _, text in sources()] + [f.read_text(encoding="utf-8") for f in files]
    texts += [hostile.valid_file(3, 4), hostile.error_in_every_robot(5), hostile.robots_and_tasks(6),
              hostile.robots_with_setup(4), SAMPLE.replace("goTo(lat,lng):\n", "goTo(lat,lng\n")]
    return texts


def test_fast_shift_equals_shift() -> None:
    """incremental._fast_shift (blocks moved by a line break: every block after it) makes what the
    generic _shift and _shift_diag make, on every kind of model object, including action references
    whose ranges were never read: they stay unread in the original, and the copy's are the originals'
    shifted (also when shifted twice)."""
    from tdl_core import model
    from tdl_core.incremental import _fast_shift, _shift, _shift_diag

    def unread(ref) -> bool:
        try:
            return model._LAZY_SLOT.__get__(ref, type(ref)) is not None
        except AttributeError:
            return False

    compared = lazy = 0
    for text in _shift_sources():
        for dl in (1, -1, 7):
            fresh = parse_document("f.tdl", text)
            refs = [a for c in fresh.composite_tasks for _, a in c.refs()]
            was_unread = [unread(a) for a in refs]
            fast = [_fast_shift(x, dl) for x in fresh.robots + fresh.composite_tasks]
            twice = [_fast_shift(_fast_shift(x, dl), 3) for x in fresh.composite_tasks]
            diags = [_fast_shift(d, dl) for d in fresh.diagnostics]
            assert [unread(a) for a in refs] == was_unread  # nothing read in the original
            lazy += sum(was_unread)
            other = parse_document("f.tdl", text)
            assert fast == [_shift(x, dl) for x in other.robots + other.composite_tasks]
            assert twice == [_shift(x, dl + 3) for x in other.composite_tasks]
            assert diags == [_shift_diag(d, dl) for d in other.diagnostics]
            assert [type(x) for x in fast] == [type(x) for x in other.robots + other.composite_tasks]
            compared += len(fast) + len(diags)
    assert compared > 100 and lazy > 10


def test_a_line_break_above_many_blocks_shifts_them_cheaply() -> None:
    """A line typed above every block moves them all: the shifted copies are made slot by slot, not
    through dataclasses.replace (a third of the calls or fewer)."""
    import sys

    from tdl_core import incremental

    sys.path.insert(0, str(HERE.parent))
    from fuzz import hostile

    text = hostile.error_in_every_robot(200) + hostile.robots_and_tasks(20)
    calls = {}
    for how in ("fast", "generic"):
        p = IncrementalParser()
        p.parse("f.tdl", text)
        count = 0

        def profile(frame, event, arg):
            nonlocal count
            if event in ("call", "c_call"):
                count += 1

        saved = incremental._fast_shift, incremental._shift_value, incremental._lazy_moved_robot
        if how == "generic":
            incremental._fast_shift = lambda obj, dl: (incremental._shift_diag(obj, dl) if isinstance(obj, incremental.Diagnostic)
                                                       else incremental._shift(obj, dl))
            incremental._lazy_moved_robot = incremental._shift
        try:
            edited = text.replace("\n", "\n\n", 2)  # a line after the first robot's header and a blank line
            sys.setprofile(profile)
            doc = p.parse("f.tdl", edited)
            # (a moved robot is made when first read: read them all, and all their simple actions)
            made = [(r.range, [a.range for a in r.simple_actions]) for r in doc.robots]
        finally:
            sys.setprofile(None)
            incremental._fast_shift, incremental._shift_value, incremental._lazy_moved_robot = saved
        assert made
        same(doc, parse_document("f.tdl", edited))
        calls[how] = count
    assert calls["fast"] * 3 < calls["generic"]


def test_moved_robots_are_made_when_first_read_and_never_chain() -> None:
    """After a line break above them, the robots that moved hold only their name and file until read
    (then they are what a whole parse makes); moving a robot not read yet moves its origin further."""
    from tdl_core.model import _LAZY_SLOT, Robot

    def lazy_of(r):
        try:
            return _LAZY_SLOT.__get__(r, Robot)
        except AttributeError:  # (made whole: never lazy)
            return None

    text = "".join(f"robot r{i}:\n    simpleAction go{i}(a, b):\n        return a\n" for i in range(50))
    p = IncrementalParser()
    p.parse("f.tdl", text)
    for n in range(1, 4):
        text = text.replace("robot r1:", "\nrobot r1:", 1)
        doc = p.parse("f.tdl", text)
        moved = doc.robots[1:]
        lazies = [lazy_of(r) for r in moved]
        assert all(lz is not None for lz in lazies)
        assert all(type(lz[1][0]) is Robot and lazy_of(lz[1][0]) is None for lz in lazies)
        assert {lz[1][1] for lz in lazies} == {n}  # moved n lines from the robots of the first parse
    same(doc, parse_document("f.tdl", text))
    assert all(lazy_of(r) is None for r in doc.robots)  # read: made


def test_a_keystroke_shifts_the_block_starts_in_lists_of_ints() -> None:
    """Typing a character in one block moves the offsets of every block after it: they are kept as a
    list of ints (what the garbage collector traverses cheaply, and never again once collected), not
    as a (line, offset) tuple per block (~60k tuples for the collection after every keystroke in a
    5 MB document: ~5 ms); the block lines stay the same list when no line was added or removed."""
    import sys

    sys.path.insert(0, str(HERE.parent))
    from fuzz import hostile

    text = hostile.error_in_every_robot(300)
    p = IncrementalParser()
    p.parse("f.tdl", text)
    before = p._last["f.tdl"].starts
    at = text.index("ok150")
    edited = text[:at] + "z" + text[at:]
    doc = p.parse("f.tdl", edited)
    same(doc, parse_document("f.tdl", edited))
    after = p._last["f.tdl"].starts
    assert type(after.offsets) is list and {type(x) for x in after.offsets} == {int}
    assert type(after.lines) is list and after.lines == before.lines
    assert after.offsets[:150] == before.offsets[:150] and after.offsets[151:] == [x + 1 for x in before.offsets[151:]]
