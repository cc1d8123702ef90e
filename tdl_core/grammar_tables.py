"""The LALR tables shipped beside tdl.lark (tdl_core/tdl-fast.tables, tdl-cut.tables), so that no process
builds them (lark takes ~190 ms of CPU for the two; loading them takes ~10 ms).

    python -m tdl_core.grammar_tables          # rewrite them after a change to tdl.lark or to lark
    python -m tdl_core.grammar_tables --check  # exit 1 when they are missing or stale

Each file is a pickle of plain data (dicts, lists, tuples, strings, numbers; the parser refuses
anything else): lark's own serialisation of the parser (`Lark.memo_serialize`, as its cache file
holds it), keyed by `parser.grammar_key` of the grammar text and options and by lark's version. A
file that does not match is not used: the parser builds the tables as before. `canonical` gives a
form of the tables that does not depend on how lark happened to number states and tokens (it varies
with the string hash seed), for the test that the shipped tables are the ones lark builds.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import lark as _lark
from lark.grammar import Rule
from lark.lark import _LOAD_ALLOWED_OPTIONS
from lark.lexer import TerminalDef

from . import layout, parser

HERE = Path(__file__).resolve().parent
VARIANTS = (False, True)  # cut_actions of the two fast-reference parsers the core uses


def build_tables(cut_actions: bool) -> dict:
    """The tables lark builds now from tdl.lark for this variant, as the shipped file holds them."""
    grammar = parser._grammar(True, cut_actions)
    built = _lark.Lark(grammar, postlex=layout.TdlIndenter(), propagate_positions=parser._positioned,
                       **parser._LARK_OPTIONS)
    data, memo = built.memo_serialize([TerminalDef, Rule])
    data["options"] = {k: v for k, v in data["options"].items() if k not in _LOAD_ALLOWED_OPTIONS}
    return {"format": parser.TABLES_FORMAT, "lark": _lark.__version__, "grammar": parser.grammar_key(grammar),
            "data": data, "memo": memo}


def canonical(tables: dict) -> dict:
    """`tables` with the LALR automaton renumbered breadth-first from its start states (start symbols,
    then tokens, in name order) and token numbers replaced by names: two tables are equal in this
    form exactly when they are the same automaton."""
    data = dict(tables["data"])
    front = dict(data["parser"])
    table = front["parser"]
    names, states = table["tokens"], table["states"]
    number: dict = {}
    queue = [table["start_states"][s] for s in sorted(table["start_states"])]
    for s in queue:
        number.setdefault(s, len(number))
    i = 0
    while i < len(queue):
        actions = states[queue[i]]
        for token in sorted(actions, key=lambda t: names[t]):
            kind, arg = actions[token]
            if kind == 0 and arg not in number:
                number[arg] = len(number)
                queue.append(arg)
        i += 1
    def state(s):  # a state no start reaches keeps its own number (only a broken table has one)
        return number.get(s, ("unreachable", s))

    renumbered = {}
    for s, actions in states.items():
        renumbered[state(s)] = sorted(
            (names[t], kind, state(arg) if kind == 0 else repr(arg)) for t, (kind, arg) in actions.items())
    front["parser"] = {"states": renumbered,
                       "start_states": {k: number[v] for k, v in table["start_states"].items()},
                       "end_states": {k: number[v] for k, v in table["end_states"].items()}}
    data["parser"] = front
    return {**tables, "data": data}


def shipped(cut_actions: bool) -> dict | None:
    path = HERE / parser.tables_name(cut_actions)
    try:
        return parser._PlainUnpickler(path.open("rb")).load()
    except (OSError, pickle.UnpicklingError, EOFError):
        return None


def write() -> list[Path]:
    out = []
    for cut in VARIANTS:
        path = HERE / parser.tables_name(cut)
        path.write_bytes(pickle.dumps(build_tables(cut), protocol=4))
        out.append(path)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when a shipped file is missing or stale")
    args = ap.parse_args(argv)
    if args.check:
        stale = [parser.tables_name(cut) for cut in VARIANTS
                 if parser._shipped_tables(parser._grammar(True, cut), cut) is None]
        for name in stale:
            print(f"{name}: missing or stale; run python -m tdl_core.grammar_tables", file=sys.stderr)
        return 1 if stale else 0
    for path in write():
        print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
