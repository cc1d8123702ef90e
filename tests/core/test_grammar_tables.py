"""The LALR tables shipped beside tdl.lark (tdl_core/tdl-*.tables, written by
`python -m tdl_core.grammar_tables`): they are the tables lark builds from the grammar as it is, a
fresh process parses with them without building any, and a file that does not match is not used."""

from __future__ import annotations

import io
import pickle
import subprocess
import sys
from pathlib import Path

import lark
import pytest

from tdl_core import grammar_tables, parser

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("cut", grammar_tables.VARIANTS)
def test_the_shipped_tables_are_made_from_this_grammar(cut):
    tables = grammar_tables.shipped(cut)
    assert tables is not None, f"{parser.tables_name(cut)} is missing: run python -m tdl_core.grammar_tables"
    assert tables["format"] == parser.TABLES_FORMAT
    assert tables["grammar"] == parser.grammar_key(parser._grammar(True, cut)), \
        "tdl.lark changed since the tables were written: run python -m tdl_core.grammar_tables"


@pytest.mark.parametrize("cut", grammar_tables.VARIANTS)
def test_the_shipped_tables_are_the_ones_lark_builds(cut):
    tables = grammar_tables.shipped(cut)
    if tables["lark"] != lark.__version__:
        pytest.skip(f"tables written by lark {tables['lark']}, this is lark {lark.__version__}: they are not "
                    f"used (the grammar is built); run python -m tdl_core.grammar_tables")
    assert grammar_tables.canonical(tables) == grammar_tables.canonical(grammar_tables.build_tables(cut))


def test_the_comparison_tells_two_grammars_apart():
    fast, cut = (grammar_tables.canonical(grammar_tables.shipped(c)) for c in (False, True))
    assert fast["data"]["parser"]["parser"] != cut["data"]["parser"]["parser"]
    assert fast["data"]["parser"]["parser"] == grammar_tables.canonical(grammar_tables.shipped(False))["data"]["parser"]["parser"]


def test_the_canonical_form_does_not_depend_on_the_numbering():
    tables = grammar_tables.shipped(False)
    table = tables["data"]["parser"]["parser"]
    shift = {s: s + 1000 for s in table["states"]}  # every state renumbered
    renamed = {**table, "states": {shift[s]: {t: (k, shift[a] if k == 0 else a) for t, (k, a) in acts.items()}
                                   for s, acts in table["states"].items()},
               "start_states": {k: shift[v] for k, v in table["start_states"].items()},
               "end_states": {k: shift[v] for k, v in table["end_states"].items()}}
    other = {**tables, "data": {**tables["data"], "parser": {**tables["data"]["parser"], "parser": renamed}}}
    assert grammar_tables.canonical(other) == grammar_tables.canonical(tables)
    one_state = next(iter(table["states"]))
    acts = dict(table["states"][one_state])
    acts.pop(next(iter(acts)))  # one action fewer: another automaton
    changed = {**table, "states": {**table["states"], one_state: acts}}
    other = {**tables, "data": {**tables["data"], "parser": {**tables["data"]["parser"], "parser": changed}}}
    assert grammar_tables.canonical(other) != grammar_tables.canonical(tables)


def test_the_check_command_agrees():
    assert grammar_tables.main(["--check"]) == 0


def test_tables_of_another_grammar_or_lark_are_not_used(monkeypatch):
    grammar = parser._grammar(True, False)
    assert parser._shipped_tables(grammar, False) is not None
    assert parser._shipped_tables(grammar + "\n// edited\n", False) is None
    monkeypatch.setattr(lark, "__version__", "0.0.0")
    assert parser._shipped_tables(grammar, False) is None


def test_a_table_file_may_hold_no_class():
    with pytest.raises(pickle.UnpicklingError):
        parser._PlainUnpickler(io.BytesIO(pickle.dumps(Path("x")))).load()
    assert parser._PlainUnpickler(io.BytesIO(pickle.dumps({1: [("a", 2.5)]}))).load() == {1: [("a", 2.5)]}


TEXTS = [
    "robot r:\n    simpleAction go(x):\n        pass\n",
    "robot r:\n    simpleAction go(x):\n        pass\n\ncompositeTask c(lat):\n    task t():\n"
    "        go(lat, id=\"a\", sync(1)):\n        go(2, after(\"a\")):\n",
    "robot r:\n    simpleAction go(x:\n        pass\n    rosNode n:\n        pass\n",  # a syntax error
    "compositeTask c():\n    task t():\n        go(,):\n",
]


@pytest.mark.parametrize("cut", grammar_tables.VARIANTS)
def test_loaded_and_built_parsers_read_alike(cut, monkeypatch):
    loaded, post = parser._build_parser.__wrapped__(True, cut)
    monkeypatch.setattr(parser, "_TABLES", False)
    built, post2 = parser._build_parser.__wrapped__(True, cut)
    assert loaded.source_path == "<deserialized>" and built.source_path != "<deserialized>"
    for text in TEXTS:
        for start in ("start",):
            out = []
            for lk, pl in ((loaded, post), (built, post2)):
                pl.base = 0
                try:
                    out.append(lk.parse(text, start=start))
                except lark.exceptions.UnexpectedInput as e:
                    out.append((type(e).__name__, e.pos_in_stream, sorted(getattr(e, "expected", None) or [])))
            assert out[0] == out[1]


SCRIPT = """
import sys
sys.path.insert(0, {repo!r})
import lark.lark
from tdl_core import parse_document
def build(*args, **kwargs):
    raise AssertionError("the grammar was built")
lark.lark.load_grammar = build
doc = parse_document("r.tdl", "robot r:\\n    simpleAction go():\\n        pass\\n")
assert [a.name for a in doc.robots[0].simple_actions] == ["go"] and not doc.diagnostics
doc = parse_document("r.tdl", "robot r:\\n    simpleAction go(:\\n        pass\\n    simpleAction ok():\\n        pass\\n")
assert [a.name for a in doc.robots[0].simple_actions] == ["ok"] and [d.code for d in doc.diagnostics] == ["TDL001"]
"""


def test_a_fresh_process_parses_without_building_the_grammar():
    proc = subprocess.run([sys.executable, "-c", SCRIPT.format(repo=str(REPO))], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_the_tables_are_package_data():
    import fnmatch
    import tomllib

    data = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    globs = data["tool"]["setuptools"]["package-data"]["tdl_core"]
    for cut in grammar_tables.VARIANTS:
        assert any(fnmatch.fnmatch(parser.tables_name(cut), g) for g in globs), globs
