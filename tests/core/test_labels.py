"""Labelled blocks (the language server's large documents): the incremental parser places each
top-level block at a label (Document.line_map). Converted to its text's lines, a labelled document
must be exactly what a whole-file parse gives; a line break must leave the blocks after it the same
objects; a block that outgrows its room moves the blocks after it within theirs."""

from __future__ import annotations

import os
import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdl_core import parse_document
from tdl_core.incremental import LABEL_ROOM, IncrementalParser, at_text_lines
from tdl_core.text import LineMap, Position, Range

from test_incremental import SAMPLE, same, sources


def _robots(n: int, broken: bool = False) -> str:
    colon = "" if broken else ":"
    return "".join(f"robot r{i}:\n    simpleAction go(){colon}\n        pass\n    simpleAction ok{i}(x):\n"
                   f"        return x\n" for i in range(n))


def _sorted_ranges(doc) -> bool:
    starts = [r.range.start for r in doc.robots] + [c.range.start for c in doc.composite_tasks]
    return [r.range.start for r in doc.robots] == sorted(r.range.start for r in doc.robots) and len(set(starts)) == len(starts)


def test_a_labelled_document_is_its_whole_parse_at_its_text_lines() -> None:
    text = _robots(30, broken=True) + SAMPLE
    doc = IncrementalParser(labelled_above=0).parse("f.tdl", text)
    assert isinstance(doc.line_map, LineMap)
    assert doc.robots[5].range.start.line == 5 * 5 + 5 * LABEL_ROOM  # block 5: its text line + 5 blocks' room
    assert doc.line_map.real(doc.robots[5].range.start.line) == 25
    same(at_text_lines(doc), parse_document("f.tdl", text))
    assert at_text_lines(doc).line_map is None


def test_small_documents_are_not_labelled() -> None:
    p = IncrementalParser(labelled_above=2000)
    doc = p.parse("f.tdl", _robots(30))
    assert doc.line_map is None and at_text_lines(doc) is doc
    assert IncrementalParser().parse("f.tdl", _robots(30)).line_map is None  # (tdl check, tdl build: never)


def test_a_line_break_leaves_the_blocks_after_it_the_same_objects() -> None:
    p = IncrementalParser(labelled_above=0)
    text = _robots(40, broken=True)
    before = p.parse("f.tdl", text)
    lines = text.split("\n")
    lines[7] = lines[7] + "\n"  # a line break in robot r1
    text = "\n".join(lines)
    after = p.parse("f.tdl", text)
    assert all(a is b for a, b in zip(before.robots[2:], after.robots[2:]))
    assert all(a is b for a, b in zip(before.diagnostics[2:], after.diagnostics[2:]))
    assert after.robots[1] is not before.robots[1]
    assert p.moves == {}  # nothing moved: no consumer has anything to move
    same(at_text_lines(after), parse_document("f.tdl", text))
    # the text lines of the blocks after it moved by one; their model lines did not
    assert after.line_map.real(after.robots[2].range.start.line) == before.line_map.real(before.robots[2].range.start.line) + 1


def test_a_block_that_outgrows_its_room_moves_the_next_ones_within_theirs() -> None:
    p = IncrementalParser(labelled_above=0)
    text = _robots(64)
    first = p.parse("f.tdl", text)
    for k in range(3 * LABEL_ROOM):  # line after line in robot r1's first action
        lines = text.split("\n")
        lines[7] = lines[7] + "\n        y = 1"
        text = "\n".join(lines)
        doc = p.parse("f.tdl", text)
        same(at_text_lines(doc), parse_document("f.tdl", text))
        assert _sorted_ranges(doc)
    # the robots that had to move are a few after r1, not all 62 after it
    kept = sum(a is b for a, b in zip(first.robots[2:], doc.robots[2:]))
    assert 40 <= kept < 62


def test_a_document_that_shrinks_below_half_the_threshold_is_read_at_its_text_lines() -> None:
    p = IncrementalParser(labelled_above=10)
    text = _robots(12)
    assert p.parse("f.tdl", text).line_map is not None
    cut = text.index("robot r4:")
    assert p.parse("f.tdl", text[:cut]).line_map is None  # 4 blocks <= 10 // 2
    same(p.parse("f.tdl", text[:cut]), parse_document("f.tdl", text[:cut]))


def test_line_map_conversions() -> None:
    m = LineMap([2, 20, 40], [2, 5, 9])
    assert [m.real(n) for n in (0, 1, 2, 3, 20, 22, 40, 45)] == [0, 1, 2, 3, 5, 7, 9, 14]
    assert [m.model(n) for n in (0, 1, 2, 4, 5, 8, 9, 14)] == [0, 1, 2, 4, 20, 23, 40, 45]
    assert all(m.model(m.real(n)) == n for n in (0, 2, 3, 20, 21, 40, 41))
    r = Range(Position(20, 1), Position(22, 3))
    assert m.real_range(r) == Range(Position(5, 1), Position(7, 3))
    assert m.model_range(m.real_range(r)) == r


def _random_edits(text: str, rnd: random.Random, n: int):
    for k in range(n):
        lines = text.split("\n")
        i = rnd.randrange(0, len(lines))
        c = rnd.random()
        if c < 0.4:
            at = rnd.randrange(len(lines[i]) + 1)
            lines[i] = lines[i][:at] + "\n" + lines[i][at:]
        elif c < 0.55:
            del lines[i]
        elif c < 0.75:
            at = rnd.randrange(len(lines[i]) + 1)
            lines[i] = lines[i][:at] + rnd.choice("z(:\" \t") + lines[i][at:]
        elif c < 0.9:
            lines[i:i] = ["robot n%d:" % k, "    simpleAction go():", "        pass"]
        else:
            lines[i:i + 3] = []
        text = "\n".join(lines)
        yield text


@pytest.mark.parametrize("seed", range(4))
def test_random_edits_of_a_labelled_document(seed: int) -> None:
    rnd = random.Random(seed)
    text = _robots(40, broken=seed % 2 == 0) + SAMPLE
    p = IncrementalParser(labelled_above=0)
    p.parse("f.tdl", text)
    labelled = 0
    for text in _random_edits(text, rnd, 60):
        doc = p.parse("f.tdl", text)
        same(at_text_lines(doc), parse_document("f.tdl", text))
        labelled += doc.line_map is not None
        assert _sorted_ranges(doc)
    assert labelled >= 50  # (an edit that breaks the first block's header makes it one indented item: unlabelled)


edit = st.tuples(st.integers(min_value=0), st.integers(min_value=0, max_value=6),
                 st.sampled_from(["", "x", "\n", "\n\n", "\t", "  ", ":", "(", '"', "robot z:\n", "\ttask t():\n"]))


@settings(max_examples=int(os.environ.get("TDL_HYPOTHESIS_EXAMPLES", "60")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(which=st.integers(min_value=0, max_value=100), edits=st.lists(edit, min_size=1, max_size=4))
def test_labelled_parse_after_edits_of_real_files(which: int, edits) -> None:
    name, text = sources()[which % len(sources())]
    p = IncrementalParser(labelled_above=0)
    same(at_text_lines(p.parse(name, text)), parse_document(name, text))
    for pos, delete, insert in edits:
        pos = pos % (len(text) + 1)
        text = text[:pos] + insert + text[pos + delete:]
        same(at_text_lines(p.parse(name, text)), parse_document(name, text))


def test_typing_line_after_line_in_one_block_moves_few_blocks_per_line() -> None:
    """The block being typed in gets half the room a window holds, so the windows double: over 150
    lines typed in one robot, the robots placed again (new objects, which every cache reads again)
    are O(1) per line, not one window's worth per line, and never all the robots after it."""
    p = IncrementalParser(labelled_above=0)
    text = _robots(200)
    doc = p.parse("f.tdl", text)
    lines = text.split("\n")
    at, placed, widest = 7, 0, 0
    for k in range(150):
        lines.insert(at + 1, f"        y = {k}")
        at += 1
        text = "\n".join(lines)
        before, doc = doc, p.parse("f.tdl", text)
        moved = sum(a is not b for a, b in zip(before.robots[2:], doc.robots[2:]))
        placed += moved
        widest = max(widest, moved)
        if k % 10 == 0:
            same(at_text_lines(doc), parse_document("f.tdl", text))
    same(at_text_lines(doc), parse_document("f.tdl", text))
    assert placed <= 3 * 150 and widest < 198, (placed, widest)
