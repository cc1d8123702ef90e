"""Layout: the Indenter-style postlexer, and the block structure used for error recovery."""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple, Iterator

from lark import Token
from lark.lark import PostLex

from .text import indent_width

CODE_HEADERS = frozenset({"SETUP", "SIMPLEACTION", "PARAMETERS", "SA_LINE"})  # SA_LINE: a whole header


@dataclass
class LayoutProblem:
    """An indentation problem found by the postlexer (reported as TDL002)."""

    start: int
    end: int
    message: str


def _nl_indent(value: str) -> str:
    last = value.rsplit("\n", 1)[-1]
    return last.split("#", 1)[0]


class TdlIndenter(PostLex):
    """Turns `_NL` tokens into `_INDENT`/`_DEDENT`, as lark's Indenter does, with three differences:

    * After a code-block header line, every following line indented more than the header stays in
      the block: no `_INDENT`/`_DEDENT` is produced inside it, so Python's own indentation is free.
    * Indentation problems never raise: a dedent to no open level is recorded in `problems` and the
      line is taken to belong to the nearest open level; the parse goes on.
    * The first structural line is at the base level `self.base` whatever its own indentation (a
      file may start indented, as one of the thesis's does: see `document_base`).
    """

    always_accept = ("_NL",)

    def __init__(self) -> None:
        self.problems: list[LayoutProblem] = []
        self.base = 0  # width of the first line's level; set by the parser before each parse
        self.last_real: Token | None = None  # last non-layout token yielded (for error positions)
        self.prev_real: Token | None = None  # the one before it

    def process(self, stream: Iterator[Token]) -> Iterator[Token]:
        self.problems = []
        self.last_real = self.prev_real = None
        base = self.base
        levels: list[int] = [base]  # open indentation levels; levels[0] is the base
        code_level: int | None = None  # header level while inside a code block
        line_tokens: list[str] = []  # token types of the current structural line
        last: Token | None = None

        def is_code_header() -> bool:
            if not line_tokens:
                return False
            if line_tokens[0] in CODE_HEADERS:
                return True
            return line_tokens[:4] == ["ROSNODE", "NAME", "LPAR", "RPAR"] and len(line_tokens) <= 5

        def handle_nl(nl: Token) -> Iterator[Token]:
            nonlocal code_level
            yield nl
            if "#" in nl.value.rsplit("\n", 1)[-1]:
                return  # comment lines at the very end of the input: no line follows, nothing to indent
            width = indent_width(_nl_indent(nl.value))
            if code_level is not None:
                if width > code_level:
                    return  # still inside the code block
                code_level = None
                levels.pop()
                yield Token.new_borrow_pos("_DEDENT", "", nl)
            elif is_code_header() and width > levels[-1]:
                code_level = levels[-1]
                levels.append(width)
                line_tokens.clear()
                yield Token.new_borrow_pos("_INDENT", "", nl)
                return
            line_tokens.clear()
            if width > levels[-1]:
                levels.append(width)
                yield Token.new_borrow_pos("_INDENT", "", nl)
                return
            while width < levels[-1] and len(levels) > 1:
                levels.pop()
                yield Token.new_borrow_pos("_DEDENT", "", nl)
            if width != levels[-1]:
                # A dedent to no open level (or below the first line's): taken as the nearest level.
                self.problems.append(LayoutProblem(
                    nl.end_pos, nl.end_pos,
                    "unindent does not match any outer indentation level"))

        for tok in stream:
            if tok.type == "_NL":
                if last is None:
                    yield tok  # blank or comment lines before the first item
                else:
                    yield from handle_nl(tok)
                    last = tok
                continue
            if code_level is None:
                line_tokens.append(tok.type)
            last = tok
            self.prev_real, self.last_real = self.last_real, tok
            yield tok

        # End of input (the parser strips trailing whitespace first): close the line and all levels.
        if last is not None:
            if last.type != "_NL":
                yield Token("_NL", "\n", start_pos=last.end_pos, end_pos=last.end_pos,
                            line=last.end_line, column=last.end_column,
                            end_line=last.end_line, end_column=last.end_column)
            for _ in range(len(levels) - 1):
                yield Token("_DEDENT", "", start_pos=last.end_pos, end_pos=last.end_pos,
                            line=last.end_line, column=last.end_column,
                            end_line=last.end_line, end_column=last.end_column)


class Line(NamedTuple):
    """One source line (a named tuple: files have thousands of them, and they are made often)."""

    number: int
    start: int  # offset of the line start
    end: int  # offset of the line end (before the newline)
    indent: int
    blank: bool  # blank or comment-only
    item: bool = True  # could start a top-level item (see `_could_start_item`)


_MEMBER_WORDS = frozenset({"simpleAction", "rosNode", "setup", "PublishedData", "Parameters", "task"})
_WORD_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _could_start_item(stripped: str) -> bool:
    """Whether a line, were it at the top level, would start an item of its own: a `robot` or
    `compositeTask` header, or some other header (`word ...:`, a misspelt keyword). A line that is not
    (stray text, or a member's or a task's header typed at column 0) stays in the block above it, so
    that one stray line does not cut the rest of a robot off its header."""
    m = _WORD_RE.match(stripped)
    if not m:
        return False
    if m.group() in ("robot", "compositeTask"):
        return True
    word = m.group()
    if word in _MEMBER_WORDS or not stripped.split("#", 1)[0].rstrip().endswith(":"):
        return False
    # A header of another kind (`word name...:`): an item only if its first word looks like a
    # misspelt item keyword (`robt r:`) rather than a member keyword with a stray character
    # (`xsimpleAction go():`).
    rest = stripped[m.end():m.end() + 1]
    return rest in (" ", "\t") and _misspelt_item_keyword(word)


@lru_cache(maxsize=4096)
def _misspelt_item_keyword(word: str) -> bool:
    item = max(_similarity(word, k) for k in ("robot", "compositeTask"))
    member = max(_similarity(word, k) for k in _MEMBER_WORDS)
    return item >= 0.6 and item > member


def _similarity(a: str, b: str) -> float:
    return difflib.SequenceMatcher(None, a.lower(), b.lower()).ratio()


def split_lines(text: str) -> list[Line]:
    return _split_lines(text, "\r" in text)


def _split_lines(text: str, crs: bool) -> list[Line]:
    """`split_lines`; `crs`: whether the text holds a CR (True is right for any text, False the
    shortcut for one without: tests/core/test_scanned_tasks.py compares them)."""
    lines = []
    append = lines.append
    offset = 0
    first_indent = None  # a top-level line is never more indented than the first non-blank line
    new = tuple.__new__  # a Line without the Python-level __new__ of a named tuple
    plain = "\t" not in text and "\f" not in text  # then the indentation's width is its length
    widths: dict[str, int] = {}  # the width of each indentation met (a file has a few)
    if not crs:  # the loop below without what only a CR needs
        for number, body in enumerate(text.split("\n")):
            stripped = body.lstrip(" \t\f")
            size = len(body)
            lead = size - len(stripped)
            if lead and not plain:
                ws = body[:lead]
                indent = widths.get(ws)
                if indent is None:
                    indent = widths[ws] = lead - ws.count("\f") if "\t" not in ws else indent_width(ws)
            else:
                indent = lead
            if not stripped or stripped[0] == "#":
                append(new(Line, (number, offset, offset + size, indent, True, True)))
            else:
                if first_indent is None:
                    first_indent = indent
                item = indent > first_indent or _could_start_item(stripped.rstrip(" \t\f\r"))
                append(new(Line, (number, offset, offset + size, indent, False, item)))
            offset += size + 1
        return lines
    for number, raw in enumerate(text.split("\n")):
        body = raw[:-1] if crs and raw.endswith("\r") else raw
        stripped = body.lstrip(" \t\f")
        lead = len(body) - len(stripped)
        if lead == 0 or plain:
            indent = lead
        else:
            ws = body[:lead]
            indent = widths.get(ws)
            if indent is None:
                indent = widths[ws] = lead - ws.count("\f") if "\t" not in ws else indent_width(ws)
        blank = not stripped or stripped[0] == "#" or (crs and not stripped.rstrip(" \t\f\r"))
        if not blank and first_indent is None:
            first_indent = indent
        item = blank or first_indent is None or indent > first_indent or _could_start_item(stripped.rstrip(" \t\f\r"))
        append(new(Line, (number, offset, offset + len(body), indent, blank, item)))
        offset += len(raw) + 1
    return lines


@dataclass(frozen=True)
class Block:
    """A header line and the lines indented under it (children are found on demand)."""

    first: int  # index of the header line
    last: int  # index of the last non-blank line of the block (inclusive)


def children(lines: list[Line], block: Block) -> list[Block]:
    """The blocks directly inside `block`: each starts at a non-blank line no more indented than
    the first non-blank line under the header."""
    header = lines[block.first]
    inner = [ln for ln in lines[block.first + 1: block.last + 1] if not ln.blank]
    if not inner:
        return []
    # a new block at each line no more indented than the first inner line or the header (what
    # _split does with that test, inline: this runs on every keystroke in a robot)
    limit = max(inner[0].indent, header.indent)
    result: list[Block] = []
    start = prev = inner[0].number
    for ln in inner:
        if ln.indent <= limit and ln.number != start:
            result.append(Block(start, prev))
            start = ln.number
        prev = ln.number
    result.append(Block(start, prev))
    return result


def _split(candidates: list[Line], starts_block) -> list[Block]:
    """Cut non-blank lines into blocks, a new one at the first line and at each line `starts_block`."""
    result: list[Block] = []
    start = prev = None
    for ln in candidates:
        if start is None or starts_block(ln):
            if start is not None:
                result.append(Block(start, prev))
            start = ln.number
        prev = ln.number
    if start is not None:
        result.append(Block(start, prev))
    return result


def document_base(lines: list[Line]) -> int:
    """The indentation width of a document's top level: that of its first non-blank line, except when
    the next non-blank line is not indented more (the thesis's pc.tdl: `\trobot pc:` with its members
    at one tab too), where the first line's indentation is taken as a slip and the base is 0."""
    first = second = None
    for ln in lines:
        if ln.blank:
            continue
        if first is None:
            first = ln
        else:
            second = ln
            break
    if first is None:
        return 0
    if second is not None and second.indent <= first.indent:
        return 0
    return first.indent


def top_level(lines: list[Line]) -> list[Block]:
    """Top-level blocks of a file: the first non-blank line, then every line no more indented than
    the document's base (`document_base`) that could start an item (`Line.item`)."""
    nonblank = [ln for ln in lines if not ln.blank]
    if not nonblank:
        return []
    base = document_base(lines)
    return _split(nonblank, lambda ln: ln.indent <= base and ln.item)


# A line that certainly opens a code block (a subset of what TdlIndenter takes for one: the keyword
# first and the header well formed, so the lines under it are code whatever the parser's state).
_CODE_HEADER_RE = re.compile(
    r"[ \t\f]*(?:setup[ \t]*:|Parameters[ \t]*:"
    r"|simpleAction[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]*\([^()\n#\"']*\)[ \t]*:"
    r"|rosNode[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]*\([ \t]*\)[ \t]*:)[ \t\f\r]*(?:#[^\n]*)?")


_CODE_HEADER_WORDS = ("setup", "Parameters", "simpleAction", "rosNode")  # every _CODE_HEADER_RE match holds one

# A simple action's header as the grammar's SA_LINE reads it, with its ':' (group 1).
_ACTION_HEADER_RE = re.compile(
    r"[ \t\f]*simpleAction[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]*\([ \t]*(?:[A-Za-z_][A-Za-z0-9_]*"
    r"(?:[ \t]*,[ \t]*[A-Za-z_][A-Za-z0-9_]*)*(?:[ \t]*,)?[ \t]*)?\)[ \t]*(:)[ \t\f\r]*(?:#[^\n]*)?")
CUT_MARK = "\x01"
_ROBOT_HEAD_RE = re.compile(r"[ \t\f]*robot[ \t\f]")  # a line the grammar can only read as a robot's header
"""What `skeleton(..., cut_actions=True)` writes in place of the ':' of a simple action whose whole code
block it blanked (the grammar's SA_SKIP: header and block in one token)."""


def skeleton(text: str, lines: list[Line], cut_actions: bool = False, lift_base: int | None = None
             ) -> tuple[str, dict[int, int], dict[int, tuple[int, int]], dict[int, list[int]]]:
    """`text` with every line of a code block but its last replaced by spaces, and {last code line:
    first code line} of each block so cut: the same length, offsets and line breaks, but the parser
    reads one code line per block instead of all of them (in a robot file most lines are Python). The
    model is unchanged: a code block is cut from the original text between its first code line (from
    the map) and its last, and the grammar never looks at the lines in between; the last line, kept,
    ends the block's range and its elements'. (Comment lines between code lines are blanked too: to
    the grammar a blank line and a comment line are the same.)

    With `cut_actions` (the caller makes sure `text` holds no CUT_MARK), a well-formed simple action
    loses its last code line too, and its header's ':' becomes CUT_MARK; the third value returned gives
    {header line: (first, last code line)} of those.

    With `lift_base` too (the document's base indentation, see `document_base`), such an action is
    blanked whole, header included, where that cannot change how the rest reads: inside a block whose
    header is a `robot` line at the base indentation, with no line under it indented less than its
    first member, the action's header at that member indentation, and at least one other member of the
    robot left (the grammar needs one); any top-level line not at the base indentation lifts nothing
    in the whole text. The last value returned gives {robot header line: [header lines of its actions
    so lifted]}: the parser builds those actions itself."""
    first_of: dict[int, int] = {}
    cut: dict[int, tuple[int, int]] = {}
    if not any(word in text for word in _CODE_HEADER_WORDS):  # no code block anywhere (a task file)
        return text, first_of, cut, {}
    spans: list[tuple[int, int, int]] = []  # (start, end, kind): 0 blank, 1 cut mark, 2 header of a lifted action
    lifted: dict[int, list[int]] = {}
    lift = cut_actions and lift_base is not None
    # the robot being read, for lifting: [header line, member indentation, lifting allowed, members, candidates]
    group: list | None = None

    def close(group: list | None) -> None:
        if group is not None and group[2] and group[4]:
            candidates = group[4]
            if group[3] == len(candidates):  # every member would go: keep the first for the grammar
                candidates = candidates[1:]
            if candidates:
                lifted[group[0]] = candidates

    i, n = 0, len(lines)
    while i < n:
        ln = lines[i]
        i += 1
        if ln.blank:
            continue
        if lift:
            indent = ln.indent
            if indent <= lift_base:
                close(group)
                if indent != lift_base:
                    lift, group = False, None
                    lifted.clear()
                else:
                    group = [ln.number, None, _ROBOT_HEAD_RE.match(text, ln.start, ln.end) is not None, 0, []]
            elif group is None:
                lift = False
            else:
                if group[1] is None:
                    group[1] = indent
                if indent == group[1]:
                    group[3] += 1
                elif indent < group[1]:
                    group[2] = False
        m = _CODE_HEADER_RE.match(text, ln.start, ln.end)
        if m is None or m.end() != ln.end:
            continue
        run_first = run_last = None
        count = 0
        while i < n and (lines[i].blank or lines[i].indent > ln.indent):
            if not lines[i].blank:
                if run_first is None:
                    run_first = lines[i].number
                run_last = lines[i].number
                count += 1
            i += 1
        action = _ACTION_HEADER_RE.match(text, ln.start, ln.end) if cut_actions and count else None
        if action is not None and action.end() == ln.end:
            spans.append((action.start(1), ln.number, 1))
            spans.append((lines[run_first].start, lines[run_last].end, 0))
            cut[ln.number] = (run_first, run_last)
            if lift and group is not None and ln.indent == group[1]:
                group[4].append(ln.number)
        elif count > 1:
            spans.append((lines[run_first].start, lines[run_last].start - 1, 0))  # up to the last line's '\n'
            first_of[run_last] = run_first
    if lift:
        close(group)
    if not spans:
        return text, first_of, cut, lifted
    pieces, pos = [], 0
    lifted_lines = {h for hs in lifted.values() for h in hs}
    for start, end, kind in spans:
        if kind == 1:
            if end in lifted_lines:  # blank the header line whole (its code lines follow as a span)
                ln = lines[end]
                pieces.append(text[pos:ln.start])
                pieces.append(" " * (ln.end - ln.start))
                pos = ln.end
                continue
            pieces.append(text[pos:start])
            pieces.append(CUT_MARK)
            pos = start + 1
            continue
        pieces.append(text[pos:start])
        pieces.append("\n".join([" " * len(part) for part in text[start:end].split("\n")]))
        pos = end
    pieces.append(text[pos:])
    return "".join(pieces), first_of, cut, lifted
