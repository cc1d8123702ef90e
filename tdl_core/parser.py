"""Parsing `.tdl` text into the model, with error recovery.

The whole file is parsed with the LALR grammar in `tdl.lark`. If that fails, the file is cut into its
indentation blocks and each block is parsed on its own (a robot's members one by one, a task's action
references line by line), so one syntax error never hides the rest of the file: every failing block
yields one precise diagnostic and everything that parses still reaches the model.
"""

from __future__ import annotations

import functools
import gc
import io
import pickle
import re
import threading
from functools import lru_cache
from typing import NamedTuple
from importlib import resources

from lark import Lark, Token, Tree
from lark.exceptions import LarkError, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from . import layout
from .diagnostics import Diagnostic, diag
from .model import (ActionRef, CodeBlock, CompositeTask, Document, Parameter, PublishedTopic, Robot,
                    RosNode, SimpleAction, Task, _LazyRanges)
from .text import LineIndex, Position, Range, indent_width, leading_whitespace

START_SYMBOLS = ["start", "robot_head_line", "robot_member", "published_head_line", "topic",
                 "composite_head_line", "task", "task_head_line", "action_ref"]

_LAYOUT_TOKENS = frozenset({"_NL", "_INDENT", "_DEDENT"})
MAX_SYNC_DIGITS = 18  # a sync group number fits a signed 64-bit integer


class _Positioned:
    """Which children give a tree its position: not the layout tokens, so that an element's range
    ends at its last real token and not at the next line's indentation. (A callable with a fixed
    repr: lark keys its table cache on the str() of every option, and a function's holds its address,
    which changes from process to process: the cache was written each time and never read.)"""

    __slots__ = ()

    def __call__(self, node) -> bool:
        return not (isinstance(node, Token) and node.type in _LAYOUT_TOKENS)

    def __repr__(self) -> str:
        return "tdl_core.parser._positioned"


_positioned = _Positioned()

_lock = threading.Lock()
_SKELETON = True  # parse code blocks' last lines only (layout.skeleton); False for tests
_FAST_REFS = True  # lex well-formed reference and header lines as one token each; False for tests
_TASK_FILES = True  # a task file of regular shape read line by line from its text (_Builder._scan_task_file); False for tests
_ROBOT_FILES = True  # robots of regular shape read line by line too (_Builder._scan_robot); False for tests
_RECOVERY_SHORTCUTS = True  # error recovery: no lark for what it would read without a doubt; False for tests
_FAST_ONLY = frozenset({"REF_LINE", "SA_LINE", "COMPOSITE_LINE", "TASK_LINE", "SA_SKIP"})  # never in a message
_CUT_ALTERNATIVE = re.compile(r"^[ \t]*\| SA_SKIP\b.*$", re.M)
_FAST_ALTERNATIVES = re.compile(r"^[ \t]*\| (?:REF_LINE|SA_LINE|COMPOSITE_LINE|TASK_LINE)\b.*$", re.M)


def _parser(cut_actions: bool = False) -> tuple[Lark, layout.TdlIndenter]:
    return _build_parser(_FAST_REFS, cut_actions and _FAST_REFS)


_GRAMMAR_CACHE: str | bool = False


def enable_grammar_cache(folder: str | None = None) -> str | None:
    """Let lark keep the LALR tables in a file between processes (loading them takes ~8 ms, building
    them 50-150 ms: a good part of a `tdl check` process, or of the server's start-up). The core writes
    nothing unless an edge calls this (the CLI and the language server do). The file goes into
    `folder`, by default $XDG_CACHE_HOME/tdl or ~/.cache/tdl, per user (lark's own default is a shared
    temporary folder); lark checks its hash of the grammar, its options and versions before use.
    Returns the file, or None when there is nowhere to put it."""
    global _GRAMMAR_CACHE
    import os

    if folder is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        folder = os.path.join(base, "tdl")
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
    except OSError:
        return None
    _GRAMMAR_CACHE = os.path.join(folder, "tdl-grammar")
    return _GRAMMAR_CACHE


_TABLES = True  # the LALR tables shipped as package data (tdl_core/tdl-*.tables); False for tests
_LARK_OPTIONS = {"parser": "lalr", "lexer": "contextual", "start": START_SYMBOLS, "maybe_placeholders": True}
TABLES_FORMAT = 1


def _grammar(fast_refs: bool, cut_actions: bool) -> str:
    """tdl.lark as the parser of these options reads it."""
    grammar = resources.files(__package__).joinpath("tdl.lark").read_text(encoding="utf-8")
    if not fast_refs:  # the grammar as it reads without the one-token lines
        grammar = _FAST_ALTERNATIVES.sub("", grammar)
    if not cut_actions:
        grammar = _CUT_ALTERNATIVE.sub("", grammar)
    return grammar


def grammar_key(grammar: str) -> str:
    """What a table file is valid for: the grammar's text and the options lark builds it with."""
    import hashlib

    return hashlib.sha256(f"{grammar}\0{sorted(_LARK_OPTIONS.items())!r}".encode("utf-8")).hexdigest()


def tables_name(cut_actions: bool) -> str:
    return f"tdl-{'cut' if cut_actions else 'fast'}.tables"


class _PlainUnpickler(pickle.Unpickler):
    """A table file holds only dicts, lists, tuples, strings and numbers: no class is ever loaded."""

    def find_class(self, module, name):
        raise pickle.UnpicklingError(f"{module}.{name} in a table file")


def _shipped_tables(grammar: str, cut_actions: bool) -> dict | None:
    """The tables shipped for this grammar (tdl_core/grammar_tables.py writes them), or None when the
    file is missing, unreadable, or made from another grammar or by another lark version."""
    import lark as _lark

    try:
        raw = resources.files(__package__).joinpath(tables_name(cut_actions)).read_bytes()
        tables = _PlainUnpickler(io.BytesIO(raw)).load()
        if (not isinstance(tables, dict) or tables.get("format") != TABLES_FORMAT
                or tables.get("lark") != _lark.__version__ or tables.get("grammar") != grammar_key(grammar)):
            return None
        return tables
    except Exception:  # a broken or missing file: build the tables instead
        return None


@lru_cache(maxsize=3)
def _build_parser(fast_refs: bool, cut_actions: bool = False) -> tuple[Lark, layout.TdlIndenter]:
    """The parser; `cut_actions`: with the SA_SKIP alternative, for the whole-file parse of a text that
    layout.skeleton marked (no other text may be read with it: a user's \x01 is no code block).
    The LALR tables come from the file shipped beside the grammar when it is current (no process
    builds them: ~10 ms instead of ~190); otherwise lark builds them (from the per-user cache when
    an edge turned it on)."""
    grammar = _grammar(fast_refs, cut_actions)
    post = layout.TdlIndenter()
    tables = _shipped_tables(grammar, cut_actions) if _TABLES and fast_refs else None
    if tables is not None:
        try:
            lark = Lark._load_from_dict(tables["data"], tables["memo"], postlex=post,
                                        propagate_positions=_positioned)
            return lark, post
        except Exception:  # tables this lark cannot read after all: build them
            post = layout.TdlIndenter()
    cache = f"{_GRAMMAR_CACHE}-{'cut' if cut_actions else 'fast'}.lark-cache" if _GRAMMAR_CACHE and fast_refs else False
    lark = Lark(grammar, postlex=post, propagate_positions=_positioned, cache=cache, **_LARK_OPTIONS)
    return lark, post


TERMINAL_NAMES = {
    "_NL": "end of line", "_INDENT": "an indented block", "_DEDENT": "end of block",
    "NAME": "a name", "STRING": "a string", "INT": "an integer", "FLOAT": "a number",
    "CODE_LINE": "a code line", "LPAR": "'('", "RPAR": "')'", "COLON": "':'", "COMMA": "','",
    "EQUAL": "'='", "$END": "end of file",
}


def _describe(terminal: str) -> str:
    if terminal in TERMINAL_NAMES:
        return TERMINAL_NAMES[terminal]
    lark, _ = _parser()
    for t in lark.terminals:
        if t.name == terminal and t.pattern.type == "str":
            return repr(t.pattern.value)
    return terminal


def _expected(names) -> str:
    # The end of a block, or of the fragment being re-parsed, is named only when nothing else fits.
    names = set(names) - _FAST_ONLY
    wanted = sorted({_describe(n) for n in names - {"_DEDENT", "$END"}}
                    or {_describe(n) for n in names & {"_DEDENT", "$END"}} or {"something else"})
    if len(wanted) > 6:
        wanted = wanted[:6] + ["…"]
    return ", ".join(wanted)


class _Failure(Exception):
    """A parse failure at [start, end) (offsets in the parsed fragment)."""

    def __init__(self, start: int, end: int, message: str, code: str = "TDL001") -> None:
        super().__init__(message)
        self.start, self.end, self.message, self.code = start, end, message, code


class _Failed(NamedTuple):
    """A `_Failure` as `_Builder._attempt` remembers it."""

    start: int
    end: int
    message: str
    code: str


def _line_start_content(text: str, pos: int) -> int:
    """Offset of the first non-blank character of the line holding `pos`."""
    start = text.rfind("\n", 0, pos) + 1
    while start < pos and text[start] in " \t\f":
        start += 1
    return start


def _line_content_end(text: str, pos: int) -> int:
    """Offset of the end of the line holding `pos`, trailing whitespace excluded (at least `pos`)."""
    end = text.find("\n", pos)
    end = len(text) if end == -1 else end
    while end > pos and text[end - 1] in " \t\f\r":
        end -= 1
    return end


_STRING_RE = re.compile(r'"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'')  # the grammar's STRING


def _token_failure(text: str, e: UnexpectedToken, post: layout.TdlIndenter) -> _Failure:
    tok: Token = e.token
    expected = set(e.expected or ())
    try:  # what the parser accepts here (the lexer's fallback reports what it could lex, _NL included)
        expected = {t for t in e.state.parse_conf.states[e.state.position]
                    if t.isupper() or t.startswith("$")} or expected
    except (AttributeError, KeyError, TypeError):
        pass
    expected -= _FAST_ONLY
    # The last real token before the failing one: a missing ':' is reported right after the name,
    # not after a trailing comment or at the next line.
    prev = post.prev_real if tok is post.last_real else post.last_real
    after = prev.end_pos if prev is not None and prev.end_pos is not None else None
    if expected and expected <= {"_INDENT"}:
        # A header whose block is missing (the next line is not indented more): point at the header.
        if after is not None:
            start = _line_start_content(text, prev.start_pos)
            return _Failure(start, after, "expected an indented block after this line "
                                          "(a block cannot be empty)", "TDL002")
        pos = tok.start_pos or 0
        return _Failure(pos, pos, "expected an indented block here (a block cannot be empty)", "TDL002")
    if tok.type == "$END":
        pos = after if after is not None else len(text)
        return _Failure(pos, pos, f"unexpected end of input; expected {_expected(expected)}")
    if tok.type == "_INDENT":
        pos = tok.end_pos or 0
        return _Failure(pos, _line_content_end(text, pos), f"unexpected indent; expected {_expected(expected)}",
                        "TDL002")
    if tok.type in ("_NL", "_DEDENT"):
        pos = after if after is not None else (tok.start_pos or 0)
        return _Failure(pos, pos, f"unexpected end of line; expected {_expected(expected)}")
    value = str(tok)
    start = tok.start_pos or 0
    if tok.type == "CODE_LINE" or tok.type in _FAST_ONLY:
        # The contextual lexer found no TDL token here and lark's fallback lexer matched the rest of
        # the line as code (or as an action reference, which outranks code there): name the first
        # character or word only.
        string = _STRING_RE.match(value)
        if string:
            return _Failure(start, start + string.end(), f"unexpected string {string.group()}; "
                                                         f"expected {_expected(expected)}")
        if value[:1] in "\"'":
            return _Failure(start, _line_content_end(text, start), "unterminated string")
        m = re.match(r"[A-Za-z_][A-Za-z0-9_]*|\d+|\S", value)
        value = m.group() if m else value[:1]
        return _Failure(start, start + len(value), f"unexpected {value!r}; expected {_expected(expected)}")
    end = tok.end_pos if tok.end_pos is not None else start + len(value)
    return _Failure(start, end, f"unexpected {value!r}; expected {_expected(expected)}")


def _parse_fragment(text: str, start: str, base: int = 0,
                    cut_actions: bool = False) -> tuple[Tree, list[layout.LayoutProblem]]:
    """Parse `text` from the start symbol `start`; its first line is at indentation width `base`."""
    lark, post = _parser(cut_actions)
    text = text.rstrip()  # trailing blank lines must not open a block at the end of the input
    with _lock:
        post.base = base
        try:
            tree = lark.parse(text, start=start)
        except UnexpectedToken as e:
            raise _token_failure(text, e, post) from None
        except UnexpectedCharacters as e:
            pos = min(max(e.pos_in_stream, 0), len(text))
            char = text[pos:pos + 1]
            raise _Failure(pos, min(pos + 1, len(text)), f"unexpected character {char!r}; "
                                                         f"expected {_expected(e.allowed or [])}") from None
        except UnexpectedEOF as e:
            raise _Failure(len(text), len(text), f"unexpected end of input; expected {_expected(e.expected)}") from None
        except (UnexpectedInput, LarkError) as e:  # any other lark failure is still a syntax error
            raise _Failure(0, 0, f"syntax error: {e}") from None
        return tree, list(post.problems)


_ACTION_HEADER_RE = re.compile(r"[ \t\f]*simpleAction[ \t]+([A-Za-z_]\w*)[ \t]*\(([^()\n]*)\)")
# The error recovery's shortcuts (`_Builder._well_formed_action`, the robot header in `_recover_item`).
_RECOVER_SA_HEAD = re.compile(r"[ \t\f]*(simpleAction[ \t]+([A-Za-z_][A-Za-z0-9_]*)[ \t]*\(([^)]*)\))")
_ROBOT_HEAD = re.compile(r"[ \t\f]*robot[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]*:[ \t\f\r]*(?:#[^\n]*)?")
_NO_COLON_ACTION = re.compile(r"[ \t\f]*simpleAction[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]*\([^():#\n\"']*\)[ \t\f\r]*(?:#[^\n]*)?")
_ATTEMPTS_KEPT = 2048  # successful block parses a document remembers by text (`_Builder._attempt`)
_HEADER_RE = re.compile(r"\s*(robot|compositeTask|task)\s+([A-Za-z_][\w\-]*)")


class _Builder:
    """Builds model objects from parse trees of fragments starting at `base` in the document."""

    def __init__(self, file: str, text: str) -> None:
        self.file = file
        self.source = text  # the document as written: the model's text and code blocks come from it
        # What the parser reads (same length, offsets and line breaks as `source`): for the first,
        # whole-file attempt the text with the inside of long code blocks blanked (`layout.skeleton`);
        # when that fails, the text itself again, later with stray lines blanked.
        self.text = text
        self.diagnostics: list[Diagnostic] = []
        self._first_code: dict[int, int] = {}  # last line -> first line of the blocks layout.skeleton cut
        self._cut: dict[int, tuple[int, int]] = {}  # header line -> code lines of the actions it cut whole
        self._lifted: dict[int, list[int]] = {}  # robot header line -> header lines of the actions it lifted out
        self._base = self._base_line = 0  # (the `base` setter's, without building the index)
        self._attempts: dict[tuple[str, str, int], tuple] = {}  # see `_attempt`

    @functools.cached_property
    def lines(self) -> list[layout.Line]:
        """The document's lines (made when first needed: a task file read by `_scan_task_file` needs none)."""
        return layout.split_lines(self.text)

    # ----- positions
    @functools.cached_property
    def index(self) -> LineIndex:
        """Offsets to positions in the document (made when first needed: a task file read by
        `_scan_composites` makes its positions from its lines)."""
        return LineIndex(self.source)

    @property
    def base(self) -> int:
        """Offset in the document of the fragment being parsed (fragments start at a line start)."""
        return self._base

    @base.setter
    def base(self, offset: int) -> None:
        self._base = offset
        self._base_line = self.index.position(offset).line

    def rng(self, start: int, end: int) -> Range:
        return self.index.range(self.base + start, self.base + end)

    def tok_range(self, tok: Token) -> Range:
        # lark counts lines and columns (1-based, in code points, the end exclusive) from the start
        # of the fragment, which starts a line: no search in the line index is needed.
        line = self._base_line - 1
        return Range(Position(line + tok.line, tok.column - 1), Position(line + tok.end_line, tok.end_column - 1))

    def tree_range(self, tree: Tree) -> Range:
        meta = tree.meta
        if getattr(meta, "empty", True):
            return self.rng(0, 0)
        line = self._base_line - 1
        return Range(Position(line + meta.line, meta.column - 1), Position(line + meta.end_line, meta.end_column - 1))

    # ----- parsing with recovery
    def parse(self) -> Document:
        if _FAST_REFS and _TASK_FILES and ("compositeTask" in self.text or "robot" in self.text):
            whole = self._scan_task_file()
            if whole is not None:
                return Document(self.file, self.source, *whole)
        robots: list[Robot] = []
        composites: list[CompositeTask] = []
        base = layout.document_base(self.lines)
        try:
            # A file that parses as a whole parses the same with its code blocks' insides blanked:
            # those lines are code wherever they are (layout.skeleton), and the model takes a block's
            # text from the source. A file that does not is recovered from its real text.
            text, cut = self.text, False
            if _SKELETON:
                cut = _FAST_REFS and layout.CUT_MARK not in self.text
                text, self._first_code, self._cut, self._lifted = layout.skeleton(
                    self.text, self.lines, cut, base if cut else None)
            # Well-formed composite tasks are read without lark (`_scan_composites`) and blanked.
            scanned = self._scan_composites(base) if _FAST_REFS and "compositeTask" in self.text else None
            if scanned:
                text = _blank_blocks(text, self.lines, scanned)
            if text is not None:
                tree, problems = _parse_fragment(text, "start", base, cut)
                self._layout(problems)
                for item in tree.children:
                    self._item(item, robots, composites)
            if scanned:
                composites.extend(c for _, _, c in scanned)
                composites.sort(key=_start_line)  # stable: lark's own come in order, and so do these
        except _Failure:
            composites.clear()
            self.diagnostics.clear()
            self._first_code, self._cut, self._lifted = {}, {}, {}  # the recovery reads the real text: every code line is there
            self._blank_stray_lines(base)
            for n, block in enumerate(layout.top_level(self.lines)):
                if n > 0 and self.lines[block.first].indent != base:
                    self._misaligned(block)
                self._recover_item(block, robots, composites, base if n == 0 else None)
        return Document(self.file, self.source, tuple(robots), tuple(composites), tuple(self.diagnostics))

    def _scan_composites(self, base: int) -> list[tuple[int, int, CompositeTask]] | None:
        """The composite tasks of the document that have the regular shape of a task file, read
        without lark, as (first line, last line, model): a `compositeTask` header at the document's
        base indentation, then tasks whose headers are all at one indentation and whose action
        references are at one deeper indentation per task, each header a COMPOSITE_LINE or TASK_LINE
        and each reference a REF_LINE, matched with the grammar's own regular expressions. The model
        is exactly what the whole-file parse builds from those tokens (the differential tests of
        tests/core/test_fast_paths.py compare it with the token-by-token grammar). Any other block is
        left to lark, and a document whose top level is unusual in any way (a top-level line indented
        unlike the first, a stray line at the top level) is left to lark whole: None."""
        lines, text = self.lines, self.text
        comp_re, task_re, ref_re = _line_patterns()
        found: list[tuple[int, int, CompositeTask]] = []
        n = len(lines)
        first = True
        file = self.file
        new = tuple.__new__
        ref_end = (0, 0)
        seen: dict[str, tuple] = {}  # line text -> what its match gave (task headers and references)
        # the top-level lines: each block runs from one to the line before the next
        tops = [number for number, _, _, indent, blank, _ in lines if not blank and indent <= base]
        tops.append(n)
        for t in range(len(tops) - 1):
            i, j = tops[t], tops[t + 1]
            ln = lines[i]
            if ln.indent != base or not (first or ln.item):
                return None
            first = False
            head = comp_re.match(text, ln.start, ln.end)
            if head is None:
                continue
            tasks: list[Task] = []
            w1 = w2 = None
            task_head = task_at = None
            refs: list[ActionRef] = []
            last = i
            for k, start, end, indent, blank, _ in lines[i + 1:j]:
                if blank:
                    continue
                if w1 is None:
                    w1 = indent
                # A line's match depends on its text alone (the patterns look nowhere else): each text
                # is matched once per document (a task file repeats its task headers and many references).
                if indent == w1:
                    seg = text[start:end]
                    head_at = seen.get(seg)
                    if head_at is None:
                        m = task_re.match(text, start, end)
                        if m is None:
                            break
                        head_at = seen[seg] = _task_head(m, start)
                    if task_head is not None and not refs:
                        break
                    if task_head is not None:
                        tasks.append(_scanned_task(task_head, task_at, refs, new(Position, ref_end)))
                    task_head, task_at, refs, w2 = head_at, k, [], None
                elif task_head is not None and indent > w1 and (w2 is None or indent == w2):
                    seg = text[start:end]
                    hit = seen.get(seg)
                    if hit is None:
                        m = ref_re.match(text, start, end)
                        if m is None:
                            break
                        value = m.group(1)
                        hit = seen[seg] = (value, m.start(1) - start, _ref_values(value))
                    value, col, values = hit
                    w2 = indent
                    if values is None:  # (not expected of a REF_LINE token's text)
                        refs.append(_ref_at_pieces(value, k, col))
                    else:  # _ref_at, inline
                        ref = _new_object(ActionRef)
                        _SET_NAME(ref, values[0])
                        _SET_ID(ref, values[1])
                        _SET_SYNC(ref, values[2])
                        _SET_AFTER(ref, values[3])
                        _SET_ARGS(ref, values[4])
                        _SET_POSITIONAL(ref, values[5])
                        _SET_LAZY(ref, (_ref_ranges, (value, k, col)))
                        refs.append(ref)
                    ref_end = (k, col + len(value))  # (where the reference ends: its own range is made when read)
                else:
                    break
                last = k
            else:
                if task_head is not None and refs:
                    end_pos = new(Position, ref_end)
                    tasks.append(_scanned_task(task_head, task_at, refs, end_pos))
                    name, name_range, params = _scanned_head(head, ln.number, ln.start)
                    start_pos = new(Position, (ln.number, head.start(1) - ln.start))
                    found.append((i, last, CompositeTask(name, file, new(Range, (start_pos, end_pos)),
                                                         name_range, params, tuple(tasks))))
        return found

    def _scan_task_file(self) -> tuple[tuple[Robot, ...], tuple[CompositeTask, ...], tuple[Diagnostic, ...]] | None:
        """A document of nothing but composite tasks that `_scan_composites` reads (a task file) and
        robots of the regular shape `_scan_robot` reads, in a text without tabs, form feeds or CRs:
        its robots, composite tasks and diagnostics, read from the text's lines as they are (no
        `layout.split_lines`: for such a text a line's indentation is its leading spaces, and the line
        patterns read nothing outside the line); None for any other document, which the general path
        then reads. What it returns is what `parse` makes of the document the general way: for a
        composite task, `_scan_composites` finds every block, nothing is left for lark, nothing is
        reported; a robot is what the whole-file parse or the error recovery builds of it
        (tests/core/test_scanned_tasks.py and test_scanned_robots.py compare both on random documents)."""
        text = self.text
        if "\t" in text or "\f" in text or "\r" in text:
            return None
        raw = text.split("\n")
        n = len(raw)
        comp_re, task_re, ref_re = _line_patterns()
        found: list[CompositeTask] = []
        robots: list[Robot] = []
        diagnostics: list[Diagnostic] = []
        plain = None  # whether the text holds none of the characters `_scan_robot` leaves to the general path
        file = self.file
        new = tuple.__new__
        ref_end = (0, 0)
        seen: dict[str, tuple] = {}  # line text -> what its match gave (task headers and references)
        k = 0
        base = None
        while k < n:  # the document's base: its first non-blank line's indentation (layout.document_base)
            body = raw[k]
            stripped = body.lstrip(" ")
            if stripped and stripped[0] != "#":
                base = len(body) - len(stripped)
                break
            k += 1
        if base is None:
            return None
        while k < n:  # k: a top-level line, the header of a composite task or of a robot
            if len(raw[k]) - len(raw[k].lstrip(" ")) != base:
                return None
            head = comp_re.match(raw[k])
            if head is None:
                if not (_ROBOT_FILES and _RECOVERY_SHORTCUTS and _SKELETON):  # (the plain paths, for tests)
                    return None
                if plain is None:
                    plain = _ODD_CHARACTER.search(text) is None
                robot = self._scan_robot(raw, k, base, diagnostics) if plain else None
                if robot is None:
                    return None
                robots.append(robot[0])
                k = robot[1]
                continue
            number = k
            tasks: list[Task] = []
            w1 = w2 = None
            task_head = task_at = None
            refs: list[ActionRef] = []
            k += 1
            while k < n:
                body = raw[k]
                stripped = body.lstrip(" ")
                if not stripped or stripped[0] == "#":
                    k += 1
                    continue
                indent = len(body) - len(stripped)
                if indent <= base:
                    break  # the next top-level line
                if w1 is None:
                    w1 = indent
                if indent == w1:
                    head_at = seen.get(body)
                    if head_at is None:
                        m = task_re.match(body)
                        if m is None:
                            return None
                        head_at = seen[body] = _task_head(m, 0)
                    if task_head is not None and not refs:
                        return None
                    if task_head is not None:
                        tasks.append(_scanned_task(task_head, task_at, refs, new(Position, ref_end)))
                    task_head, task_at, refs, w2 = head_at, k, [], None
                elif task_head is not None and indent > w1 and (w2 is None or indent == w2):
                    hit = seen.get(body)
                    if hit is None:
                        m = ref_re.match(body)
                        if m is None:
                            return None
                        value = m.group(1)
                        hit = seen[body] = (value, m.start(1), _ref_values(value))
                    value, col, values = hit
                    w2 = indent
                    if values is None:  # (not expected of a REF_LINE token's text)
                        refs.append(_ref_at_pieces(value, k, col))
                    else:  # _ref_at, inline
                        ref = _new_object(ActionRef)
                        _SET_NAME(ref, values[0])
                        _SET_ID(ref, values[1])
                        _SET_SYNC(ref, values[2])
                        _SET_AFTER(ref, values[3])
                        _SET_ARGS(ref, values[4])
                        _SET_POSITIONAL(ref, values[5])
                        _SET_LAZY(ref, (_ref_ranges, (value, k, col)))
                        refs.append(ref)
                    ref_end = (k, col + len(value))  # (where the reference ends: its own range is made when read)
                else:
                    return None
                k += 1
            if task_head is None or not refs:
                return None
            end_pos = new(Position, ref_end)
            tasks.append(_scanned_task(task_head, task_at, refs, end_pos))
            name, name_range, params = _scanned_head(head, number, 0)
            start_pos = new(Position, (number, head.start(1)))
            found.append(CompositeTask(name, file, new(Range, (start_pos, end_pos)), name_range, params, tuple(tasks)))
        return tuple(robots), tuple(found), tuple(diagnostics)

    def _scan_robot(self, raw: list[str], k: int, base: int, diagnostics: list[Diagnostic]) -> tuple[Robot, int] | None:
        """The robot whose header is line `k` of `raw` (the text's lines; the header at the document's
        base indentation `base`) and the line after it, when it has the regular shape this reads: a
        header `robot NAME:`, members all at one indentation, each a simple action with a
        well-formed header and a body (what `_well_formed_action` and `layout.skeleton` read), a
        simple action whose header lacks its ':' (`simpleAction go()`, with or without a body: the
        error `_fails_for_sure` knows), a `PublishedData:` block of plain topic lines (`name:
        "topic"`, one indentation, no comment) or a `setup:` block with a body. The model is what the
        general path builds of that block: what the whole-file parse (or a successful parse of the
        block alone) makes of a robot without a broken header, and what the error recovery makes of
        one with (`_recover_item` with `_fails_for_sure`; each broken header's message is lark's own,
        read once per header text). The broken headers' diagnostics are appended to `diagnostics`.
        None for any other block (nothing appended): the caller leaves the document to the general
        path. The caller makes sure the text holds no tab, form feed, CR or other odd character
        (`_ODD_CHARACTER`): then a line's indentation is its leading spaces, and str.rstrip(" ") what
        every stage strips."""
        head = _SCAN_ROBOT.fullmatch(raw[k])
        if head is None or head.group(1) in _KEYWORDS:
            return None
        n = len(raw)
        new, P, R = tuple.__new__, Position, Range
        number, name = k, head.group(1)
        published: list[PublishedTopic] = []
        actions: list[SimpleAction] = []
        setup = None
        found: list[Diagnostic] = []
        w1 = None
        last = number  # the robot's last non-blank line
        k += 1
        while k < n:
            h = raw[k]
            stripped = h.lstrip(" ")
            if not stripped or stripped[0] == "#":
                k += 1
                continue
            indent = len(h) - len(stripped)
            if indent <= base:
                break  # the next top-level line
            if w1 is None:
                w1 = indent
            elif indent != w1:
                return None  # indented less than the first member (more is a body, read below)
            at = k  # a member's header; its body: the lines after it indented more
            first = end = None
            k += 1
            while k < n:
                body = raw[k]
                s = body.lstrip(" ")
                if s and s[0] != "#":
                    if len(body) - len(s) <= w1:
                        break
                    if first is None:
                        first = k
                    end = k
                k += 1
            last = at if end is None else end
            if stripped.startswith("simpleAction"):
                if layout._ACTION_HEADER_RE.fullmatch(h) is not None:
                    if first is None:
                        return None  # an empty block: TDL002
                    m = _SA_HEAD.match(h)
                    name_range = new(R, (new(P, (at, m.start(2))), new(P, (at, m.end(2)))))
                    params = tuple([Parameter(p.group(), new(R, (new(P, (at, p.start())), new(P, (at, p.end())))))
                                    for p in _PARAM_NAME.finditer(h, m.start(3), m.end(3))])
                    start = new(P, (at, m.start(1)))
                    header = new(R, (start, new(P, (at, h.find(":", m.end(1)) + 1))))
                    code = _scanned_code(raw, first, end)
                    whole = new(R, (start, new(P, (end, len(raw[end].rstrip(" "))))))
                    actions.append(SimpleAction(m.group(2), params, code, whole, name_range, header, name))
                elif _NO_COLON_ACTION.fullmatch(h) is not None:
                    failure = _broken_header(h, raw, at, last, w1)
                    if failure is None:
                        return None
                    m = _ACTION_HEADER_RE.match(h)
                    params = tuple([Parameter(p.group(), new(R, (new(P, (at, m.start(2) + p.start())),
                                                                 new(P, (at, m.start(2) + p.end())))))
                                    for p in _WORD.finditer(m.group(2))])
                    # (_block_range of the member: its last line holds more than its indentation)
                    whole = new(R, (new(P, (at, w1)), new(P, (last, len(raw[last].rstrip(" "))))))
                    actions.append(SimpleAction(m.group(1), params, None, whole,
                                                new(R, (new(P, (at, m.start(1))), new(P, (at, m.end(1))))),
                                                new(R, (new(P, (at, 0)), new(P, (at, m.end())))), name))
                    code_, message, a, b = failure
                    found.append(diag(code_, message, self.file, new(R, (new(P, (at, a)), new(P, (at, b))))))
                else:
                    return None
            elif stripped.startswith("PublishedData"):
                if _SCAN_PUBLISHED.fullmatch(h) is None or first is None:
                    return None
                w2 = len(raw[first]) - len(raw[first].lstrip(" "))
                for t in range(first, end + 1):
                    line = raw[t]
                    s = line.lstrip(" ")
                    if not s or s[0] == "#":
                        continue
                    m = _SCAN_TOPIC.fullmatch(line)
                    if m is None or len(line) - len(s) != w2 or m.group(1) in _KEYWORDS:
                        return None
                    a, b = m.span(1)
                    c, d = m.span(2)
                    published.append(PublishedTopic(m.group(1), m.group(2)[1:-1],
                                                    new(R, (new(P, (t, a)), new(P, (t, d)))),
                                                    new(R, (new(P, (t, a)), new(P, (t, b)))),
                                                    new(R, (new(P, (t, c)), new(P, (t, d))))))
            elif stripped.startswith("setup"):
                if _SCAN_SETUP.fullmatch(h) is None or first is None:
                    return None
                setup = _scanned_code(raw, first, end)
            else:
                return None
        if w1 is None:
            return None  # no member: TDL002
        whole = new(R, (new(P, (number, base)), new(P, (last, len(raw[last].rstrip(" "))))))
        diagnostics.extend(found)
        return Robot(name, self.file, whole, new(R, (new(P, (number, head.start(1))), new(P, (number, head.end(1))))),
                     tuple(published), setup, tuple(actions), ()), k

    def _blank_stray_lines(self, base: int) -> None:
        """Lines at the top level that start no item (`layout.Line.item` false). One that looks like
        a header (it ends with ':': a member's header at column 0, or one with a stray character
        before it) stays in the block above as a misplaced child, with its body: its own parse
        reports it. Any other stray text (typed at column 0 inside a robot, say) gets its diagnostic
        here and is then read as a blank line, so that the block around it is recovered as if it
        were not there. The text keeps its length and line breaks: every offset stays the same."""
        first = next((ln.number for ln in self.lines if not ln.blank), None)
        stray = [ln for ln in self.lines
                 if not ln.blank and not ln.item and ln.indent <= base and ln.number != first]
        if not stray:
            return
        chars = list(self.text)
        for ln in stray:
            body = self.text[ln.start:ln.end]
            word = re.match(r"[A-Za-z_]\w*", body.lstrip(" \t\f"))
            if word and word.group() in layout._MEMBER_WORDS:
                # A member's header at column 0: kept (it and its body are recovered in the block above).
                self.diagnostics.append(diag(
                    "TDL002", f"'{word.group()}' must be indented under the header of the block it belongs to",
                    self.file, self._line_range(ln.number)))
                continue
            if body.split("#", 1)[0].rstrip().endswith(":"):
                continue  # a header with something wrong in it: recovered (and reported) as a child
            if self._try(layout.Block(ln.number, ln.number), "start", ln.indent) is not None:
                self.diagnostics.append(diag("TDL001", "unexpected text at the top level; expected "
                                             "'compositeTask', 'robot'", self.file, self._line_range(ln.number)))
            chars[ln.start:ln.end] = " " * (ln.end - ln.start)
        self.text = "".join(chars)
        self.lines = layout.split_lines(self.text)

    def _layout(self, problems: list[layout.LayoutProblem]) -> None:
        for p in problems:
            self.diagnostics.append(diag("TDL002", p.message, self.file, self.rng(p.start, p.end)))

    def _fragment(self, block: layout.Block) -> tuple[int, str]:
        start = self.lines[block.first].start
        end = self.lines[block.last].end
        return start, self.text[start:end]

    def _attempt(self, block: layout.Block, start_symbol: str, base: int | None = None,
                 *, header_only: bool = False) -> tuple[Tree | None, Diagnostic | None]:
        """Parse one block (or just its header line) alone. Returns the tree, or the diagnostic that
        says why it does not parse (not yet recorded). Layout problems of a success are recorded."""
        if header_only:
            block = layout.Block(block.first, block.first)
        offset, fragment = self._fragment(block)
        self._base, self._base_line = offset, block.first  # (the `base` setter, without its search)
        if base is None:
            base = self.lines[block.first].indent
        key = (fragment, start_symbol, base)
        result = self._attempts.get(key) if _RECOVERY_SHORTCUTS else None
        if result is None:
            try:
                result = _parse_fragment(fragment, start_symbol, base)
            except _Failure as f:  # kept as plain values: the exception holds lark's parser state
                result = _Failed(f.start, f.end, f.message, f.code)
            # Remembered by text for the rest of the document (a generated file repeats its blocks):
            # every failure (small), and successes while few (their trees would outlive their use).
            if _RECOVERY_SHORTCUTS and (type(result) is _Failed or len(self._attempts) < _ATTEMPTS_KEPT):
                self._attempts[key] = result
        if type(result) is _Failed:
            return None, diag(result.code, result.message, self.file, self.rng(result.start, result.end))
        tree, problems = result
        self._layout(problems)
        return tree, None

    def _try(self, block: layout.Block, start_symbol: str, base: int | None = None,
             *, header_only: bool = False) -> Tree | None:
        """`_attempt`, recording the failure as a diagnostic."""
        tree, failure = self._attempt(block, start_symbol, base, header_only=header_only)
        if failure is not None:
            self.diagnostics.append(failure)
        return tree

    def _line_range(self, number: int) -> Range:
        """The text of one line, without its indentation and trailing whitespace."""
        line = self.lines[number]
        body = self.text[line.start:line.end]
        lead = len(body) - len(body.lstrip(" \t\f"))
        end = max(lead, len(body.rstrip(" \t\f\r")))  # (str.rstrip() would take a '\v' too)
        return Range(Position(number, lead), Position(number, end))  # (index.range, without its search)

    def _reported_in(self, block: layout.Block, since: int) -> bool:
        """Whether a diagnostic was recorded since `since`, or one of the stray lines' inside `block`.
        The lines holding diagnostics are kept in a set, updated with the ones recorded since the last
        call: asking once per block stays linear (scanning every diagnostic each time was quadratic in
        a file with an error in every robot)."""
        if len(self.diagnostics) > since:
            return True
        seen = getattr(self, "_diag_lines", None)
        if seen is None or getattr(self, "_diag_scanned", 0) > len(self.diagnostics):
            seen, self._diag_scanned = set(), 0
            self._diag_lines = seen
        for d in self.diagnostics[self._diag_scanned:]:
            seen.add(d.range.start.line)
        self._diag_scanned = len(self.diagnostics)
        if len(seen) < block.last - block.first + 1:
            return any(block.first <= line <= block.last for line in seen)
        return any(line in seen for line in range(block.first, block.last + 1))

    def _misaligned(self, block: layout.Block) -> None:
        self.diagnostics.append(diag("TDL002", "unindent does not match any outer indentation level",
                                     self.file, self._line_range(block.first)))

    def _children(self, block: layout.Block, what: str) -> list[layout.Block]:
        """The blocks inside `block`; an empty block, or a child indented unlike the first, is TDL002."""
        kids = layout.children(self.lines, block)
        if not kids:
            self.diagnostics.append(diag("TDL002", f"expected an indented block after this line ({what})",
                                         self.file, self._line_range(block.first)))
            return kids
        width = self.lines[kids[0].first].indent
        header = self.lines[block.first].indent
        for k in kids[1:]:
            indent = self.lines[k.first].indent
            # A stray line at or left of the header (see layout.top_level) gets its syntax error only.
            if indent != width and indent > header:
                self._misaligned(k)
        return kids

    def _line_children(self, block: layout.Block, what: str) -> list[layout.Block]:
        """Each non-blank line under a header whose children are one-liners (topics, action
        references), as its own block; one indented unlike the first is TDL002 but still parsed."""
        lines = [ln for ln in self.lines[block.first + 1: block.last + 1] if not ln.blank]
        if not lines:
            self._children(block, what)  # reports the empty block
            return []
        width = lines[0].indent
        for ln in lines[1:]:
            if ln.indent > width:
                self.diagnostics.append(diag("TDL002", "unexpected indent", self.file, self._line_range(ln.number)))
            elif ln.indent < width:
                self._misaligned(layout.Block(ln.number, ln.number))
        return [layout.Block(ln.number, ln.number) for ln in lines]

    def _recover_item(self, block: layout.Block, robots: list, composites: list, base: int | None,
                      shortcut: bool = True) -> None:
        before = len(self.diagnostics)
        sure = shortcut and _RECOVERY_SHORTCUTS and self._fails_for_sure(block)
        if sure:  # no parse of the whole block: it fails, and its members say why
            tree, failure = None, None
        else:
            tree, failure = self._attempt(block, "start", base)
        if tree is not None:
            for item in tree.children:
                self._item(item, robots, composites)
            return
        header = self.lines[block.first]
        head_text = self.text[header.start:header.end]
        m = _HEADER_RE.match(head_text)
        kind = m.group(1) if m else None
        if kind == "robot":
            if _RECOVERY_SHORTCUTS and (sure or failure.range.start.line > block.first) and _ROBOT_HEAD.fullmatch(head_text):
                # The block's parse read its header line and went on: that line parses alone as well
                # (robot_head_line), giving the name the regular expression gives (no second parse).
                head = None
            else:
                head = self._try(block, "robot_head_line", base, header_only=True)
            name, name_range = self._recovered_name(head, m, header)
            members = []
            for child in self._children(block, "a robot needs at least one member"):
                sub = self._recover_member(child)
                if sub is not None:
                    members.append((self.base, sub))
            robots.append(self._robot_from_parts(name, name_range, block, members))
        elif kind == "compositeTask":
            head = self._try(block, "composite_head_line", base, header_only=True)
            head_base = self.base
            name, name_range = self._recovered_name(head, m, header)
            params = ()
            if head is not None:
                params = self._params(head.children[2])
            tasks = []
            for child in self._children(block, "a composite task needs at least one task"):
                t = self._recover_task(child)
                if t is not None:
                    tasks.append(t)
            self.base = head_base
            composites.append(CompositeTask(name, self.file, self._block_range(block), name_range,
                                            params, tuple(tasks)))
        if failure is not None and not self._reported_in(block, before):
            self.diagnostics.append(failure)  # the block fails as a whole: never stay silent about it
        if sure and len(self.diagnostics) == before:  # (not expected: then exactly as without the shortcut)
            robots.pop()
            self._recover_item(block, robots, composites, base, shortcut=False)

    def _fails_for_sure(self, block: layout.Block) -> bool:
        """A robot block (its header `robot NAME:`) with a member whose first line is a simple action's
        header without any ':' (`simpleAction go()`): wherever lark meets that line at a member's
        start, it reads SIMPLEACTION NAME '(' ... ')' and then the end of the line where ':' must be,
        so the block does not parse, and that member's own parse fails the same way (which
        `_recover_member` reports, so the block's own failure would never be shown)."""
        header = self.lines[block.first]
        if not _ROBOT_HEAD.fullmatch(self.text, header.start, header.end):
            return False
        for child in layout.children(self.lines, block):
            line = self.lines[child.first]
            if _NO_COLON_ACTION.fullmatch(self.text, line.start, line.end):
                return True
        return False

    def _recovered_name(self, head: Tree | None, m: re.Match | None, header: layout.Line) -> tuple[str, Range]:
        if head is not None:
            _unfold(head)
            tok = head.children[1]
            return str(tok), self.tok_range(tok)
        if m:
            start = header.start + m.start(2)
            return m.group(2), self.index.range(start, start + len(m.group(2)))
        return "?", self.index.range(header.start, header.end)

    def _block_range(self, block: layout.Block) -> Range:
        first = self._line_range(block.first)
        last = self._line_range(block.last)
        return Range(first.start, last.end)

    def _recover_member(self, block: layout.Block) -> Tree | None:
        before = len(self.diagnostics)
        built = self._well_formed_action(block) if _RECOVERY_SHORTCUTS else None
        if built is not None:
            return built
        tree, failure = self._attempt(block, "robot_member")
        if tree is not None:
            return tree
        line = self.lines[block.first]
        header = self.text[line.start:line.end].strip()
        result = None
        m = _ACTION_HEADER_RE.match(self.text, line.start, line.end)
        if m:
            # A simple action whose header (or body) does not parse: keep its name and parameters, so
            # that its error is the only one, not also every reference to it (TDL102).
            params = [(p.group(), m.start(2) + p.start()) for p in re.finditer(r"[A-Za-z_]\w*", m.group(2))]
            result = Tree("recovered_action", [
                m.group(1), self.index.range(m.start(1), m.end(1)),
                tuple(Parameter(n, self.index.range(o, o + len(n))) for n, o in params),
                self.index.range(m.start(), m.end()), self._block_range(block)])
        elif header.startswith("PublishedData"):
            head = self._try(block, "published_head_line", header_only=True)
            topics = []
            for child in self._line_children(block, "PublishedData needs at least one topic"):
                t = self._try(child, "topic")
                if t is not None:
                    topics.append((self.base, t))
            if head is not None:
                result = Tree("recovered_published", topics)
        if failure is not None and not self._reported_in(block, before):
            self.diagnostics.append(failure)
        return result

    def _well_formed_action(self, block: layout.Block) -> Tree | None:
        """A robot member that is a simple action with a well-formed one-line header (the grammar's
        SA_LINE, as layout.skeleton matches it) and a body: lark would read the header as one token and
        every line under it (each more indented than the header, by layout.children) as code, so it
        parses alone, without layout problems; its parts are taken from the text instead, as the
        `simple_action` branch of `_robot_from_parts` takes them from that tree. None otherwise."""
        line = self.lines[block.first]
        full = layout._ACTION_HEADER_RE.match(self.text, line.start, line.end)
        if full is None or full.end() != line.end:
            return None
        first = next((n for n in range(block.first + 1, block.last + 1) if not self.lines[n].blank), None)
        if first is None:
            return None
        self._base, self._base_line = line.start, block.first  # as parsing the block would leave it
        h, at, text = block.first, line.start, self.text
        m = _RECOVER_SA_HEAD.match(text, line.start, line.end)
        name_range = Range(Position(h, m.start(2) - at), Position(h, m.end(2) - at))
        params = tuple(Parameter(p.group(), Range(Position(h, p.start() - at), Position(h, p.end() - at)))
                       for p in _PARAM_NAME.finditer(text, m.start(3), m.end(3)))
        start = Position(h, m.start(1) - at)
        header = Range(start, Position(h, text.find(":", m.end(1)) + 1 - at))
        last = block.last
        # Where the last CODE_LINE token ends: _parse_fragment strips the fragment's trailing whitespace
        # (str.isspace: a '\v' too), and the token ends before ' \t\f\r'. A last line that is all
        # whitespace is left to lark.
        end = self.lines[last].end
        while end > self.lines[last].start and text[end - 1].isspace():
            end -= 1
        if end == self.lines[last].start:
            return None
        code = self._code_lines(first, last, "python")
        end = Position(last, end - self.lines[last].start)
        return Tree("built_action", [m.group(2), params, code, Range(start, end), name_range, header])

    def _recover_task(self, block: layout.Block) -> Task | None:
        before = len(self.diagnostics)
        tree, failure = self._attempt(block, "task")
        if tree is not None:
            return self._task(tree)
        header = self.lines[block.first]
        m = _HEADER_RE.match(self.text[header.start:header.end])
        if not (m and m.group(1) == "task"):
            self.diagnostics.append(failure)  # not a task at all (a stray line): its syntax error only
            return None
        head = self._try(block, "task_head_line", header_only=True)
        head_base = self.base
        refs = []
        for child in self._line_children(block, "a task needs at least one action"):
            t = self._try(child, "action_ref")
            if t is not None:
                refs.append(self._action_ref(t))
        if failure is not None and not self._reported_in(block, before):
            self.diagnostics.append(failure)
        self.base = head_base
        name, name_range = self._recovered_name(head, m, header)
        return Task(name, self._block_range(block), name_range, tuple(refs))

    # ----- tree → model
    def _item(self, item: Tree, robots: list, composites: list) -> None:
        data = str(item.data)  # a lark Token: comparing it to a str runs Python code, a str does not
        if data == "robot":
            head = item.children[0]
            members = [(self.base, m) for m in item.children[1:]]
            lifted = self._lifted.get(self._base_line - 1 + head.children[0].line) if self._lifted else None
            robots.append(self._robot_from_parts(str(head.children[1]), self.tok_range(head.children[1]),
                                                 None, members, self.tree_range(item), lifted))
        elif data == "composite_task":
            composites.append(self._composite(item))

    def _robot_from_parts(self, name: str, name_range: Range, block: layout.Block | None,
                          members: list[tuple[int, Tree]], whole: Range | None = None,
                          lifted: list[int] | None = None) -> Robot:
        published: list[PublishedTopic] = []
        setup: CodeBlock | None = None
        actions: list[SimpleAction] = []
        nodes: list[RosNode] = []
        saved = self.base
        tail_end: Position | None = None  # the end of the last member, when its tree does not know it
        for base, m in members:
            self.base = base
            kind = str(m.data)
            tail_end = None
            if kind == "published_data":
                for t in m.children[1:]:
                    published.append(self._topic(t))
            elif kind == "recovered_published":
                for tbase, t in m.children:
                    self.base = tbase
                    published.append(self._topic(t))
            elif kind == "recovered_action":
                action_name, action_range, params, header, whole_range = m.children
                actions.append(SimpleAction(action_name, params, None, whole_range, action_range, header, name))
            elif kind == "built_action":  # _well_formed_action
                actions.append(SimpleAction(*m.children, name))
            elif kind == "setup":
                setup = self._code(m.children[1], "python")
            elif kind == "simple_action":
                _unfold(m)
                name_tok = m.children[1]
                params = self._params(m.children[2])
                whole_action = self.tree_range(m)
                if len(m.children) > 3:
                    code = self._code(m.children[3], "python")
                else:  # SA_SKIP: layout.skeleton blanked the whole block; it says which lines it held
                    first, last = self._cut[self._base_line - 1 + name_tok.line]
                    code = self._code_lines(first, last, "python")
                    # where the block's last CODE_LINE token would have ended the action
                    end = Position(last, len(self.index.line_text(last).rstrip(" \t\f\r")))
                    whole_action, tail_end = Range(whole_action.start, end), end
                colon = self.text.find(":", self.base + m.children[2].meta.end_pos)  # the header's own ':'
                header = self.index.range(self.base + m.meta.start_pos, colon + 1)
                actions.append(SimpleAction(str(name_tok), params, code, whole_action,
                                            self.tok_range(name_tok), header, name))
            elif kind == "custom_node":
                name_tok = m.children[1]
                nodes.append(RosNode(str(name_tok), self.tree_range(m), self.tok_range(name_tok),
                                     code=self._code(m.children[2], "python")))
            elif kind == "provided_node":
                name_tok, exe, node, args, params_opt = m.children[1:6]
                params_block = None
                if params_opt.children and params_opt.children[0] is not None:
                    params_block = self._code(params_opt.children[0].children[1], "yaml")
                nodes.append(RosNode(str(name_tok), self.tree_range(m), self.tok_range(name_tok),
                                     executable=_unquote(exe), node_name=_unquote(node),
                                     arguments=_unquote(args) if args is not None else None,
                                     parameters=params_block, executable_range=self.tok_range(exe),
                                     node_name_range=self.tok_range(node)))
        self.base = saved
        rng = whole if whole is not None else self._block_range(block)
        if whole is not None and tail_end is not None:  # the robot's tree ends where its last member's does
            rng = Range(rng.start, tail_end)
        if lifted:  # actions layout.skeleton took out of lark's text, in their places among the others
            mine = [self._lifted_action(h, name) for h in lifted]
            actions.extend(mine)
            actions.sort(key=_range_start)
            if mine[-1].range.end > rng.end:
                rng = Range(rng.start, mine[-1].range.end)
        return Robot(name, self.file, rng, name_range, tuple(published), setup, tuple(actions), tuple(nodes))

    def _lifted_action(self, h: int, robot: str) -> SimpleAction:
        """The simple action whose header is line `h`, lifted out of lark's text by layout.skeleton:
        what the SA_SKIP branch of `_robot_from_parts` builds from the same header (the line matched
        layout's _ACTION_HEADER_RE, as SA_SKIP's does)."""
        lines, text = self.lines, self.text
        ln = lines[h]
        m = _SA_HEAD.match(text, ln.start, ln.end)
        at = ln.start
        new, P, R = tuple.__new__, Position, Range
        name_range = new(R, (new(P, (h, m.start(2) - at)), new(P, (h, m.end(2) - at))))
        params = tuple([Parameter(p.group(), new(R, (new(P, (h, p.start() - at)), new(P, (h, p.end() - at)))))
                        for p in _PARAM_NAME.finditer(text, m.start(3), m.end(3))]) if m.end(3) > m.start(3) else ()
        start = new(P, (h, m.start(1) - at))
        header = new(R, (start, new(P, (h, text.find(":", m.end(1)) + 1 - at))))
        first, last = self._cut[h]
        code = self._code_lines(first, last, "python")
        tail = lines[last]  # (the line's text is index.line_text's: Line.end is before any CR)
        end = new(P, (last, len(text[tail.start:tail.end].rstrip(" \t\f\r"))))
        return SimpleAction(m.group(2), params, code, new(R, (start, end)), name_range, header, robot)

    def _topic(self, t: Tree) -> PublishedTopic:
        name_tok, topic_tok = t.children
        return PublishedTopic(str(name_tok), _unquote(topic_tok), self.tree_range(t),
                              self.tok_range(name_tok), self.tok_range(topic_tok))

    def _params(self, params: Tree) -> tuple[Parameter, ...]:
        return tuple(Parameter(str(tok), self.tok_range(tok)) for tok in params.children if tok is not None)

    def _code(self, block: Tree, language: str) -> CodeBlock:
        lines = [tok for tok in block.children if isinstance(tok, Token) and tok.type == "CODE_LINE"]
        last = self._base_line - 1 + lines[-1].line  # lark's line, 1-based in the fragment
        # The first code line: parsed, or blanked by layout.skeleton (which says where it was).
        first = self._first_code.get(last) if self._first_code else None
        if first is None:
            first = self._base_line - 1 + lines[0].line
        return self._code_lines(first, last, language)

    def _code_lines(self, first: int, last: int, language: str) -> CodeBlock:
        # (self.lines' offsets are the line index's: Line.end is where LineIndex.line_end ends a line)
        start = self.lines[first].start
        tail = self.lines[last]
        end = tail.end
        raw = self.text[start:end]  # the source, less any stray line blanked by the recovery
        hit = _DEDENTED.get(raw)
        dedented, stripped = _dedented(raw) if hit is None else hit
        # (the range of offsets start..end: line starts are distinct, so no search is needed)
        new = tuple.__new__
        rng = new(Range, (new(Position, (first, 0)), new(Position, (last, end - tail.start))))
        return CodeBlock(language, raw, dedented, rng, first, stripped)

    def _composite(self, item: Tree) -> CompositeTask:
        head = _unfold(item.children[0])
        name_tok = head.children[1]
        tasks = tuple(self._task(t) for t in item.children[1:])
        return CompositeTask(str(name_tok), self.file, self.tree_range(item), self.tok_range(name_tok),
                             self._params(head.children[2]), tasks)

    def _task(self, t: Tree) -> Task:
        head = _unfold(t.children[0])
        name_tok = head.children[1]
        refs = tuple(self._action_ref(r) for r in t.children[1:])
        return Task(str(name_tok), self.tree_range(t), self.tok_range(name_tok), refs)

    def _action_ref(self, r: Tree) -> ActionRef:
        name_tok = r.children[0]
        if name_tok.type == "REF_LINE":
            return self._ref_line(name_tok)
        fields: dict = {"after": [], "after_ranges": [], "args": [], "arg_ranges": [],
                        "positional": [], "positional_ranges": []}
        for opt in r.children[1:]:
            if opt is None:
                continue
            kind = str(opt.data)
            if kind == "id_opt":
                fields["id"] = _unquote(opt.children[1])
                fields["id_range"] = self.tok_range(opt.children[1])
            elif kind == "sync_opt":
                digits = str(opt.children[1])
                fields["sync_range"] = self.tree_range(opt)
                if len(digits) > MAX_SYNC_DIGITS:  # int() refuses > 4300 digits; no group needs 19
                    self.diagnostics.append(diag(
                        "TDL001", f"sync group number too long ({len(digits)} digits; at most "
                                  f"{MAX_SYNC_DIGITS})", self.file, self.tok_range(opt.children[1])))
                else:
                    fields["sync"] = int(digits)
            elif kind == "after_opt":
                for s in opt.children[1:]:
                    if s is not None:
                        fields["after"].append(_unquote(s))
                        fields["after_ranges"].append(self.tok_range(s))
            elif kind in ("args_opt", "bare_value"):
                for s in opt.children:
                    if isinstance(s, Token) and s.type in ("STRING", "INT", "FLOAT"):
                        fields["args"].append(_unquote(s) if s.type == "STRING" else str(s))
                        fields["arg_ranges"].append(self.tok_range(s))
            elif kind == "positional":
                fields["positional"].append(str(opt.children[0]))
                fields["positional_ranges"].append(self.tok_range(opt.children[0]))
        # The parentheses: from the '(' after the name to the closing ')'.
        end = r.meta.end_pos
        close = self.text.rfind(")", self.base + name_tok.end_pos, self.base + end)
        open_ = self.text.find("(", self.base + name_tok.end_pos, self.base + end)
        args_range = self.index.range(open_ if open_ != -1 else self.base + name_tok.end_pos,
                                      close + 1 if close != -1 else self.base + end)
        for key in ("after", "after_ranges", "args", "arg_ranges", "positional", "positional_ranges"):
            fields[key] = tuple(fields[key])
        return ActionRef(str(name_tok), self.tree_range(r), self.tok_range(name_tok), args_range=args_range,
                         **fields)

    def _ref_line(self, tok: Token) -> ActionRef:
        """The ActionRef of a REF_LINE token: what `_action_ref` makes of the same line read token by
        token (the grammar's REF_LINE matches only such lines, on one line, without comments)."""
        return _ref_at(str(tok), self._base_line - 1 + tok.line, tok.column - 1)


_LINE_PATTERNS: tuple[re.Pattern, re.Pattern, re.Pattern] | None = None


def _line_patterns() -> tuple[re.Pattern, re.Pattern, re.Pattern]:
    """COMPOSITE_LINE, TASK_LINE and REF_LINE as the grammar defines them (from lark's own terminals),
    after a line's indentation, the token in group 1."""
    global _LINE_PATTERNS
    if _LINE_PATTERNS is None:
        lark, _ = _parser(True)  # the whole-file parse's: a valid workspace needs no other grammar built
        _LINE_PATTERNS = tuple(re.compile(r"[ \t\f]*(" + lark.get_terminal(name).pattern.to_regexp() + ")")
                               for name in ("COMPOSITE_LINE", "TASK_LINE", "REF_LINE"))
    return _LINE_PATTERNS


def _scanned_head(m: re.Match, number: int, line_start: int) -> tuple[str, Range, tuple[Parameter, ...]]:
    """Name, name range and parameters of a COMPOSITE_LINE or TASK_LINE matched in group 1 of `m` on
    line `number`, which starts at offset `line_start` (what `_unfold` makes of the token)."""
    h = _HEAD_LINE.match(m.group(1))
    col = m.start(1) - line_start
    new, P, R = tuple.__new__, Position, Range
    name_range = new(R, (new(P, (number, col + h.start(2))), new(P, (number, col + h.end(2)))))
    if h.end(3) == h.start(3):
        return h.group(2), name_range, ()
    c0 = col + h.start(3)
    params = []
    for name, a, b in _param_spans(h.group(3)):
        param = _new_object(Parameter)  # (what Parameter(name, range) makes)
        _SET_PARAM_NAME(param, name)
        _SET_PARAM_RANGE(param, new(R, (new(P, (number, c0 + a)), new(P, (number, c0 + b)))))
        params.append(param)
    return h.group(2), name_range, tuple(params)


@lru_cache(maxsize=1024)
def _param_spans(text: str) -> tuple[tuple[str, int, int], ...]:
    """The names in a header's parameter list, with their columns in it (composite tasks of a task
    file often share one)."""
    return tuple((p.group(), p.start(), p.end()) for p in _PARAM_NAME.finditer(text))


_SET_PARAM_NAME, _SET_PARAM_RANGE = (Parameter.__dict__[key].__set__ for key in ("name", "range"))


def _task_head(m: re.Match, line_start: int) -> tuple:
    """What `_scanned_task` needs of a TASK_LINE matched in group 1 of `m` on a line starting at offset
    `line_start`: (name, its columns, the token's column), all relative to the line."""
    h = _HEAD_LINE.match(m.group(1))
    col = m.start(1) - line_start
    return h.group(2), col + h.start(2), col + h.end(2), col


def _scanned_task(head: tuple, number: int, refs: list[ActionRef], end: Position) -> Task:
    """The Task of a TASK_LINE on line `number` (`_task_head` of it), its references, and where the
    last ends (what `_unfold` and `_task` make of the token)."""
    new, P, R = tuple.__new__, Position, Range
    name, a, b, col = head
    name_range = new(R, (new(P, (number, a)), new(P, (number, b))))
    return Task(name, new(R, (new(P, (number, col)), end)), name_range, tuple(refs))

# `_Builder._scan_robot`'s lines (spaces only: the text holds no tab, form feed or CR), and its words.
_SCAN_ROBOT = re.compile(r" *robot +([A-Za-z_][A-Za-z0-9_]*) *: *")
_SCAN_PUBLISHED = re.compile(r" *PublishedData *: *")
_SCAN_SETUP = re.compile(r" *setup *: *")
_SCAN_TOPIC = re.compile(r""" *([A-Za-z_][A-Za-z0-9_]*) *: *("[^"\\\n]*"|'[^'\\\n]*') *""")
_KEYWORDS = frozenset({"robot", "compositeTask", "task", "simpleAction", "rosNode", "setup", "PublishedData",
                       "Parameters", "id", "sync", "after", "args"})
_WORD = re.compile(r"[A-Za-z_]\w*")  # a recovered action's parameter names (`_recover_member`)
# What `_scan_robot` leaves to the general path anywhere in a text: control characters but the line
# feed, and whatever else str.isspace, str.strip or lark's patterns may take for white space.
_ODD_CHARACTER = re.compile("[\x00-\x09\x0b-\x1f\x7f-\xa0\u1680\u2000-\u200b\u2028\u2029\u202f\u205f\u3000\ufeff]")
_BROKEN_HEADERS: dict[tuple, tuple | None] = {}  # (header line, has a body, grammar) -> `_broken_header`'s answer


def _scanned_code(raw: list[str], first: int, last: int) -> CodeBlock:
    """The CodeBlock of lines first..last of `raw` (what `_Builder._code_lines` makes of them)."""
    text = raw[first] if first == last else "\n".join(raw[first:last + 1])
    hit = _DEDENTED.get(text)
    if hit is None:
        hit = _dedented(text)
    dedented, stripped = hit
    new = tuple.__new__
    return CodeBlock("python", text, dedented, new(Range, (new(Position, (first, 0)), new(Position, (last, len(raw[last]))))),
                     first, stripped)


def _broken_header(header: str, raw: list[str], at: int, last: int, base: int) -> tuple | None:
    """(code, message, start column, end column) of the syntax error lark reports for the robot member
    on lines at..last of `raw` whose header line `header` (line `at`) is a simple action's without its
    ':' (`_Builder._recover_member`'s failure), or None when that error is not on the header line or
    the member parses. lark reads the header line token by token and fails on it or at the end of
    line after it, before any line of the body: the answer depends on the header line (and whether a
    body follows) alone, and is kept by it."""
    key = (header, last > at, _FAST_REFS)
    if key in _BROKEN_HEADERS:
        return _BROKEN_HEADERS[key]
    fragment = "\n".join(raw[at:last + 1])
    answer = None
    try:
        _parse_fragment(fragment, "robot_member", base)
    except _Failure as f:
        if f.end <= len(header):
            answer = (f.code, f.message, f.start, f.end)
    if len(_BROKEN_HEADERS) > 4096:
        _BROKEN_HEADERS.clear()
    _BROKEN_HEADERS[key] = answer
    return answer


_SA_HEAD = re.compile(r"[ \t\f]*(simpleAction[ \t]+([A-Za-z_][A-Za-z0-9_]*)[ \t]*\(([^)]*)\))")  # _HEAD_LINE's groups


def _range_start(a: SimpleAction) -> Position:
    return a.range.start


def _start_line(c: CompositeTask) -> int:
    return c.range.start.line


def _blank_blocks(text: str, lines: list[layout.Line], blocks) -> str | None:
    """`text` with the lines of `blocks` ((first, last line, _) each) turned into spaces (same length
    and line breaks), or None when nothing but blank lines would remain (nothing for lark to read)."""
    prev = 0  # nothing to blank when every line outside the blocks is blank already (a task file)
    for first, last, _ in blocks:
        if any(not ln.blank for ln in lines[prev:first]):
            break
        prev = last + 1
    else:
        if not any(not ln.blank for ln in lines[prev:]):
            return None
    pieces, pos = [], 0
    for first, last, _ in blocks:
        start, end = lines[first].start, lines[last].end
        pieces.append(text[pos:start])
        pieces.append(_NOT_NEWLINE.sub(_spaces, text[start:end]))
        pos = end
    pieces.append(text[pos:])
    out = "".join(pieces)
    return out if _CONTENT.search(out) is not None else None


_NOT_NEWLINE = re.compile(r"[^\n]+")
_CONTENT = re.compile(r"^[ \t\f]*[^ \t\f\r\n#]", re.M)


def _spaces(m: re.Match) -> str:
    return " " * len(m.group())


def _ref_at(value: str, line: int, col: int) -> ActionRef:
    """The ActionRef of the text `value` of a REF_LINE token starting at (`line`, `col`) in the document
    (`_Builder._ref_line`; `_Builder._scan_composites` reads well-formed task lines without lark): what
    `_ref_at_pieces` makes of it. Its name and values come from `_ref_values`; its ranges are made when
    first read (`model._LazyRanges`, `_ref_ranges`)."""
    values = _ref_values(value)
    if values is None:  # (not a REF_LINE token's text)
        return _ref_at_pieces(value, line, col)
    ref = _new_object(ActionRef)
    _SET_NAME(ref, values[0])
    _SET_ID(ref, values[1])
    _SET_SYNC(ref, values[2])
    _SET_AFTER(ref, values[3])
    _SET_ARGS(ref, values[4])
    _SET_POSITIONAL(ref, values[5])
    _SET_LAZY(ref, (_ref_ranges, (value, line, col)))
    return ref


# The slots' own setters (what object.__setattr__ finds by name, without the search): a frozen
# dataclass's fields are set so by its own __init__ too.
_SET_NAME, _SET_ID, _SET_SYNC, _SET_AFTER, _SET_ARGS, _SET_POSITIONAL = (
    ActionRef.__dict__[key].__set__ for key in ("name", "id", "sync", "after", "args", "positional"))
_SET_LAZY = _LazyRanges.__dict__["_lazy"].__set__


@lru_cache(maxsize=4096)
def _ref_values(value: str) -> tuple | None:
    """(name, id, sync, after, args, positional) of the text of a REF_LINE token, from its tokens but
    for spaces; None if it is not one. Cached by text: task files repeat their lines, and a keystroke
    re-reads the unchanged ones. A text without backslashes, single quotes and line breaks is cut at
    its double quotes instead of into tokens: the strings are every other piece, and what lies between
    two strings (`, id=`, `), after(`: a task file repeats these) is read once per text and state
    (`_between`); the result is what `_ref_values_by_tokens` gives (tests/core/test_scanned_tasks.py)."""
    if "\\" in value or "'" in value or "\r" in value or "\n" in value:
        return _ref_values_by_tokens(value)
    parts = value.split('"')
    last = len(parts) - 1
    if last == 0:  # no string: `goTo(lat, lng):`
        whole = _BETWEEN.get((3, 0, value)) or _between(3, 0, value)
        if whole is _NOT_PLAIN or whole[0]:
            return _ref_values_by_tokens(value)
        return whole[4], None, whole[1], (), whole[2], whole[3]
    if last % 2:  # a quote left open
        return _ref_values_by_tokens(value)
    head = _BETWEEN.get((0, 0, parts[0])) or _between(0, 0, parts[0])
    if head is _NOT_PLAIN:
        return _ref_values_by_tokens(value)
    mode, sync, numbers, positional, name = head
    id_ = None
    after: list[str] = []
    args = list(numbers)
    positional = list(positional)
    i = 1
    while True:
        text = parts[i]  # a string, read in the state the text before it left
        if mode == 1:
            id_, mode = text, 0
        elif mode == 3:
            after.append(text)
        else:
            args.append(text)
            if mode == 4:
                mode = 0
        i += 1
        kind = 2 if i == last else 1
        step = _BETWEEN.get((kind, mode, parts[i])) or _between(kind, mode, parts[i])
        if step is _NOT_PLAIN:
            return _ref_values_by_tokens(value)
        mode, s, numbers, names, _ = step
        if s is not None:
            sync = s
        if numbers:
            args += numbers
        if names:
            positional += names
        if kind == 2:
            break
        i += 1
    if mode:
        return _ref_values_by_tokens(value)
    return name, id_, sync, tuple(after), tuple(args), tuple(positional)


_BETWEEN: dict[tuple[int, int, str], tuple] = {}  # (kind, state, text) -> what `_between` gives
_NOT_PLAIN = ("not plain",)


def _between(kind: int, mode: int, text: str) -> tuple:
    """What the text between two strings of a reference (`kind` 1), before its first (0: with the name
    and its '('), after its last (2: with the ')' and ':' that end it), or a whole reference without
    strings (3) does, read token by token
    from the state `mode` as `_ref_values_by_tokens` reads it: (state after it, sync or None, numbers,
    names); the name too for kinds 0 and 3. _NOT_PLAIN when the whole text would not read as a reference."""
    tokens = _REF_VALUE_TOKEN.findall(text)
    name, start = None, mode
    if kind == 0 or kind == 3:
        if len(tokens) < 2 or tokens[1] != "(":
            return _BETWEEN.setdefault((kind, start, text), _NOT_PLAIN)
        name, tokens = tokens[0], tokens[2:]
    if kind == 2 or kind == 3:
        if len(tokens) < 2 or tokens[-2] != ")" or tokens[-1] != ":":
            return _BETWEEN.setdefault((kind, start, text), _NOT_PLAIN)
        tokens = tokens[:-2]
    sync = None
    args: list[str] = []
    positional: list[str] = []
    for t in tokens:
        c = t[0]
        if c == "(":
            if mode == 4:
                mode = 5
        elif c == ")":
            mode = 0
        elif c in _NUMBER_START:
            if mode == 2:
                sync = int(t)
            else:
                args.append(t)
                if mode == 4:
                    mode = 0
        elif c != "=" and c != ",":  # a name
            if t == "id":
                mode = 1
            elif t == "sync":
                mode = 2
            elif t == "after":
                mode = 3
            elif t == "args":
                mode = 4
            else:
                positional.append(t)
    if len(_BETWEEN) > 16384:
        _BETWEEN.clear()
    out = _BETWEEN[(kind, start, text)] = (mode, sync, tuple(args), tuple(positional), name)
    return out


_between.cache_clear = _BETWEEN.clear  # (emptied with the lru caches: bench_core's parses from scratch)


def _ref_values_by_tokens(value: str) -> tuple | None:
    """`_ref_values`, token by token (one findall): any text."""
    tokens = _REF_VALUE_TOKEN.findall(value)
    id_ = sync = None
    after: list[str] = []
    args: list[str] = []
    positional: list[str] = []
    # what the token read last opened: 0 nothing (an option may start), 1 `id`, 2 `sync`, 3 `after (`,
    # 4 `args`, 5 `args = (`
    mode = 0
    for t in tokens[2:-2]:  # after the name and '(', before the closing ')' and ':'
        c = t[0]
        if c == '"' or c == "'":
            text = t[1:-1]
            if "\\" in text:
                text = _UNESCAPE.sub(r"\1", text)
            if mode == 1:
                id_, mode = text, 0
            elif mode == 3:
                after.append(text)
            else:
                args.append(text)
                if mode == 4:
                    mode = 0
        elif c == "(":
            if mode == 4:
                mode = 5
        elif c == ")":
            mode = 0  # the end of sync(...), after(...) or args=(...)
        elif c in _NUMBER_START:
            if mode == 2:
                sync = int(t)
            else:
                args.append(t)
                if mode == 4:
                    mode = 0
        elif c != "=" and c != ",":  # a name
            if t == "id":
                mode = 1
            elif t == "sync":
                mode = 2
            elif t == "after":
                mode = 3
            elif t == "args":
                mode = 4
            else:
                positional.append(t)
    if mode or len(tokens) < 4 or tokens[1] != "(" or tokens[-2] != ")" or tokens[-1] != ":":
        return None
    return tokens[0], id_, sync, tuple(after), tuple(args), tuple(positional)


_new_object = object.__new__


def _ref_ranges(value: str, line: int, col: int) -> tuple:
    """The ranges of the ActionRef `_ref_at` makes (its `_LAZY` fields, in order), when first read.
    One pass over its tokens (one findall: runs of spaces and tabs are tokens too, so each token's
    column is the sum of the lengths before it), and its ranges are made as plain tuples are: what
    `_ref_at_pieces` makes of the same text."""
    new, P, R = tuple.__new__, Position, Range
    tokens = _REF_TOKEN.findall(value)
    name = tokens[0]
    start = new(P, (line, col))
    pos = col + len(name)
    name_range = new(R, (start, new(P, (line, pos))))
    id_ = id_range = sync = sync_range = open_ = close = None
    after: list[str] = []
    after_ranges: list[Range] = []
    args: list[str] = []
    arg_ranges: list[Range] = []
    positional: list[str] = []
    positional_ranges: list[Range] = []
    # what the token read last opened: 0 nothing (an option may start), 1 `id`, 2 `sync`, 3 `after (`,
    # 4 `args`, 5 `args = (`
    mode = sync_start = 0
    for t in tokens[1:]:
        c = t[0]
        size = len(t)
        if c == " " or c == "\t":
            pass
        elif c == '"' or c == "'":
            rng = new(R, (new(P, (line, pos)), new(P, (line, pos + size))))
            text = t[1:-1]
            if "\\" in text:
                text = _UNESCAPE.sub(r"\1", text)
            if mode == 1:
                id_, id_range, mode = text, rng, 0
            elif mode == 3:
                after.append(text)
                after_ranges.append(rng)
            else:
                args.append(text)
                arg_ranges.append(rng)
                if mode == 4:
                    mode = 0
        elif c == "(":
            if open_ is None:
                open_ = pos
            elif mode == 4:
                mode = 5
        elif c == ")":
            if mode == 0:
                close = pos
            elif mode == 2:
                sync_range = new(R, (new(P, (line, sync_start)), new(P, (line, pos + 1))))
                mode = 0
            else:  # the end of after(...) or of args=(...)
                mode = 0
        elif c in _NUMBER_START:
            if mode == 2:
                sync = int(t)
            else:
                args.append(t)
                arg_ranges.append(new(R, (new(P, (line, pos)), new(P, (line, pos + size)))))
                if mode == 4:
                    mode = 0
        elif c not in "=,:":  # a name
            if t == "id":
                mode = 1
            elif t == "sync":
                mode, sync_start = 2, pos
            elif t == "after":
                mode = 3
            elif t == "args":
                mode = 4
            else:
                positional.append(t)
                positional_ranges.append(new(R, (new(P, (line, pos)), new(P, (line, pos + size)))))
        pos += size
    if pos != col + len(value) or open_ is None or close is None or mode:  # (no REF_LINE token's text)
        ref = _ref_at_pieces(value, line, col)
        return tuple(getattr(ref, key) for key in ActionRef._LAZY)
    return (new(R, (start, new(P, (line, pos)))), name_range, id_range, sync_range, tuple(after_ranges),
            tuple(arg_ranges), tuple(positional_ranges), new(R, (new(P, (line, open_)), new(P, (line, close + 1)))))


def _ref_at_pieces(value: str, line: int, col: int) -> ActionRef:
    """`_ref_at` piece by piece (the same ActionRef; for a value whose pieces `_REF_SPACED` does not
    cover exactly, which a REF_LINE token never has, and for the tests)."""

    def at(a: int, b: int) -> Range:
        return Range(Position(line, col + a), Position(line, col + b))

    # (text, start, end, kind): kind "s" string, "n" number, "w" name, or the punctuation itself
    pieces = [(m.group(), m.start(), m.end()) for m in _REF_PIECE.finditer(value)]
    kinds = [_PIECE_KIND.get(t[0], "w") for t, _, _ in pieces]
    name, _, name_end = pieces[0]
    fields: dict = {}
    after, after_ranges, args, arg_ranges, positional, positional_ranges = [], [], [], [], [], []
    i, n = 2, len(pieces) - 2  # after the name and '(', before the closing ')' and ':'
    while i < n:
        kind = kinds[i]
        text, a, b = pieces[i]
        if kind == "w":
            if text == "id":  # id = "x"
                s, sa, sb = pieces[i + 2]
                fields["id"], fields["id_range"] = _unquote(s), at(sa, sb)
                i += 3
            elif text == "sync":  # sync ( n )
                fields["sync"] = int(pieces[i + 2][0])
                fields["sync_range"] = at(a, pieces[i + 3][2])
                i += 4
            elif text == "after":  # after ( "x" , ... )
                i += 2
                while kinds[i] != ")":
                    if kinds[i] == "s":
                        t, va, vb = pieces[i]
                        after.append(_unquote(t))
                        after_ranges.append(at(va, vb))
                    i += 1
                i += 1
            elif text == "args":  # args = value | args = ( value , ... )
                i += 2
                if kinds[i] == "(":
                    i += 1
                    while kinds[i] != ")":
                        if kinds[i] in "sn":
                            t, va, vb = pieces[i]
                            args.append(_unquote(t) if kinds[i] == "s" else t)
                            arg_ranges.append(at(va, vb))
                        i += 1
                else:
                    t, va, vb = pieces[i]
                    args.append(_unquote(t) if kinds[i] == "s" else t)
                    arg_ranges.append(at(va, vb))
                i += 1
            else:
                positional.append(text)
                positional_ranges.append(at(a, b))
                i += 1
        elif kind in "sn":
            args.append(_unquote(text) if kind == "s" else text)
            arg_ranges.append(at(a, b))
            i += 1
        else:  # ','
            i += 1
    return ActionRef(name, at(0, len(value)), at(0, name_end), after=tuple(after),
                     after_ranges=tuple(after_ranges), args=tuple(args), arg_ranges=tuple(arg_ranges),
                     positional=tuple(positional), positional_ranges=tuple(positional_ranges),
                     args_range=at(pieces[1][1], pieces[-2][2]), **fields)


# The pieces of a REF_LINE token (already known to be well formed): strings, numbers, names, punctuation.
_REF_PIECE = re.compile(r"""(?:"(?:\\[^\n\r]|[^"\\\n\r])*"|'(?:\\[^\n\r]|[^'\\\n\r])*')"""
                        r"|-?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)|[A-Za-z_][A-Za-z0-9_]*|[(),=:]")
# The tokens of a REF_LINE token for `_ref_at`: runs of spaces and tabs, punctuation, strings, and names or
# numbers (which a REF_LINE token always ends with a space, a tab or punctuation).
_REF_TOKEN = re.compile(r"[ \t]+|[(),=:]|[^ \t(),=:\"']+"
                        r'|"[^"\\\n\r]*(?:\\[^\n\r][^"\\\n\r]*)*"'
                        r"|'[^'\\\n\r]*(?:\\[^\n\r][^'\\\n\r]*)*'")
_NUMBER_START = frozenset("-.0123456789")
_REF_VALUE_TOKEN = re.compile(_REF_TOKEN.pattern[len("[ \\t]+|"):])  # the same but for the spaces
_UNESCAPE = re.compile(r"\\(.)")
_PIECE_KIND = {'"': "s", "'": "s", "(": "(", ")": ")", ",": ",", "=": "=", ":": ":",
               **{c: "n" for c in "-.0123456789"}}


_HEAD_LINE = re.compile(r"([A-Za-z]+)[ \t]+([A-Za-z_][A-Za-z0-9_]*)[ \t]*\(([^)]*)\)")
_HEAD_KEYWORDS = {"SA_LINE": "SIMPLEACTION", "COMPOSITE_LINE": "COMPOSITETASK", "TASK_LINE": "TASK",
                  "SA_SKIP": "SIMPLEACTION"}
_PARAM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _unfold(tree: Tree) -> Tree:
    """A tree whose first child is a one-token header line (SA_LINE, COMPOSITE_LINE, TASK_LINE, SA_SKIP)
    gets the children the same line has when read token by token: the keyword (here the line's own
    token: nothing reads it), NAME, params (with the meta the model reads); in place, once, and
    returned. Any other tree is returned as it is."""
    children = tree.children
    head = children[0] if children else None
    if not isinstance(head, Token) or head.type not in _HEAD_KEYWORDS:
        return tree
    if len(children) > 1 and isinstance(children[1], Token) and children[1].type == "NAME":
        return tree  # unfolded already
    m = _HEAD_LINE.match(head)
    start, line, column = head.start_pos, head.line, head.column

    def tok(a: int, b: int) -> Token:
        return Token("NAME", head[a:b], start + a, line, column + a, line, column + b, start + b)

    names = [tok(m.start(3) + p.start(), m.start(3) + p.end()) for p in _PARAM_NAME.finditer(m.group(3))]
    params = Tree("params", names)
    params.meta.start_pos, params.meta.end_pos = start + m.start(3) - 1, start + m.end()
    params.meta.empty = False
    children[1:1] = [tok(m.start(2), m.end(2)), params]
    return tree


def _unquote(tok: Token) -> str:
    s = str(tok)
    if len(s) >= 2 and s[0] in "\"'" and s[-1] == s[0]:
        s = s[1:-1]
        if "\\" in s:
            s = re.sub(r"\\(.)", r"\1", s)
    return s


def dedent(raw: str) -> tuple[str, tuple[int, ...]]:
    """Remove a block's common indentation. Returns the text and, per line, how many characters were
    removed. Blank lines become empty. If every line shares the same literal prefix (the usual case:
    all tabs, or all spaces) exactly that prefix goes, so Python sees the author's own indentation;
    otherwise lines are cut at the smallest visual width."""
    # The usual block, at C speed: every line starts with the first line's indentation, which is code
    # (not a comment), and none is blank or ends in whitespace: that prefix is the common one, and
    # exactly it goes from every line (what the loops below do with such a block).
    n = len(raw) - len(raw.lstrip(" \t\f"))
    first = raw[n:n + 1]
    if raw.isascii() and first and first != "#" and not first.isspace() and not raw[-1].isspace() and "\r" not in raw:
        # No line is empty or ends in whitespace (str.rstrip strips what str.isspace calls whitespace),
        # and every line starts with the first one's indentation.
        lines = raw.split("\n")
        if "" not in lines and "\n".join(map(str.rstrip, lines)) == raw and len(lines) - 1 == raw.count("\n" + raw[:n]):
            return (raw[n:].replace("\n" + raw[:n], "\n") if n else raw), (n,) * len(lines)
    return _dedent_lines(raw)


# `dedent` of the code blocks read so far, by their text: a large document repeats its code blocks (a
# generated file, or `pass` in every stub), and dedent is a function of the text alone.
_DEDENTED: dict[str, tuple[str, tuple[int, ...]]] = {}
_DEDENTED_KEPT = 4096


def _dedented(text: str) -> tuple[str, tuple[int, ...]]:
    """`dedent(text)`, remembered in _DEDENTED (a short text, while it holds fewer than _DEDENTED_KEPT)."""
    hit = dedent(text)
    if len(_DEDENTED) < _DEDENTED_KEPT and len(text) < 2048:
        _DEDENTED[text] = hit
    return hit


def _dedent_lines(raw: str) -> tuple[str, tuple[int, ...]]:
    """`dedent` line by line (any block)."""
    lines = raw.split("\n")
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    content = [ln for ln in lines if ln.strip()]
    if not content:
        return "", tuple(0 for _ in lines)
    # Comment-only lines do not count: their indentation means nothing to Python or YAML, and the
    # layout lets them sit anywhere (a comment at column 0 inside a block must not shift the code).
    code = [ln for ln in content if not ln.lstrip(" \t\f").startswith("#")] or content
    prefixes = [leading_whitespace(ln) for ln in code]
    common = prefixes[0]
    for p in prefixes[1:]:
        while not p.startswith(common):
            common = common[:-1]
    min_width = min(indent_width(p) for p in prefixes)
    out, stripped = [], []
    if indent_width(common) == min_width:  # the usual case: one literal prefix
        n = len(common)
        for ln in lines:
            if not ln.strip():
                out.append("")
                stripped.append(0)
                continue
            cut = n if ln.startswith(common) else len(leading_whitespace(ln))  # a comment line
            out.append(ln[cut:].rstrip())
            stripped.append(cut)
        return "\n".join(out), tuple(stripped)
    for ln in lines:
        if not ln.strip():
            out.append("")
            stripped.append(0)
        else:
            cut, width = 0, 0
            while cut < len(ln) and ln[cut] in " \t\f" and width < min_width:
                width = indent_width(ln[: cut + 1])
                cut += 1
            out.append(ln[cut:].rstrip())
            stripped.append(cut)
    return "\n".join(out), tuple(stripped)


_LONE_CR = re.compile(r"\r(?!\n)")


def normalize_line_breaks(text: str) -> str:
    """`text` with every carriage return not followed by a newline turned into a newline: the same
    length and offsets, and the line numbers an LSP client counts (it treats '\r' as a line end)."""
    return _LONE_CR.sub("\n", text) if "\r" in text else text


def without_collection(fn):
    """`fn`, with the cyclic garbage collector paused while it runs (unless it is paused already).
    Parsing and checking allocate hundreds of thousands of objects that are either kept (the model)
    or freed at once by reference counting, not cyclic garbage: the collections their allocations set
    off free nothing, and each full one traverses the whole workspace already loaded (about a tenth of
    a cold check). Whatever cyclic garbage the call does leave is collected after it, as usual."""

    @functools.wraps(fn)
    def run(*args, **kwargs):
        if not gc.isenabled():
            return fn(*args, **kwargs)
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            gc.enable()

    return run


@without_collection
def parse_document(file: str, text: str) -> Document:
    """Parse one document. Never raises on user input: problems are in `Document.diagnostics`.
    A lone carriage return is a line break (as in LSP): it is read as '\n' (same offsets)."""
    text = normalize_line_breaks(text)
    builder = _Builder(file, text)
    return builder.parse()
