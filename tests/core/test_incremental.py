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
    text, used = base, 0
    for trial in range(2000):
        old = text if trial % 40 else base
        starts = _top_level_starts(old)
        if starts is None:
            text = base
            continue
        text = old
        for _ in range(rng.randint(1, 2)):
            i = rng.randint(0, len(text))
            j = min(len(text), i + rng.choice([0, 0, 1, 2, 5, 30]))
            text = text[:i] + "".join(rng.choice(alphabet) for _ in range(rng.choice([0, 1, 1, 2, 4]))) + text[j:]
        got = _top_level_starts_after_edit(old, starts, text)
        if got is not None:
            used += 1
            assert got == _top_level_starts(text), (old, text)
    assert used > 1000  # the edited scan was the one compared, mostly
