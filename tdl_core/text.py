"""Source positions.

Everything in tdl_core is 0-based and half-open: a `Position` is (line, column) with the column counted
in code points, a `Range` runs from `start` up to but not including `end`. Offsets into the text are
converted to positions exactly once, by a `LineIndex`, when the model is built. Consumers convert to
their own conventions at their edge (1-based for humans in the CLI, UTF-16 columns in the LSP), and
there too from a labelled document's model lines to its text's (`LineMap`: the language server's).
"""

from __future__ import annotations

import bisect
from itertools import accumulate
from typing import NamedTuple

TAB_WIDTH = 4
"""Width of a tab when indentation of TDL lines is compared (VS Code's default)."""


class Position(NamedTuple):
    """(line, column), both 0-based. A tuple: immutable, ordered, hashed and compared as one (and made
    at C speed by `tuple.__new__(Position, (line, column))` where the parser makes many)."""

    line: int
    column: int


class Range(NamedTuple):
    """From `start` up to but not including `end` (a tuple of two Positions, as Position is)."""

    start: Position
    end: Position

    def contains(self, pos: Position) -> bool:
        """True if `pos` lies inside the range; the end position counts as inside (cursor after a name)."""
        return self.start <= pos <= self.end

    @staticmethod
    def point(line: int, column: int) -> "Range":
        p = Position(line, column)
        return Range(p, p)


class LineIndex:
    """Maps offsets in one text to positions and back, in O(log lines)."""

    def __init__(self, text: str) -> None:
        self.text = text
        # each line's start: the running sum of the lengths of the lines before it, newlines included
        starts = list(accumulate([len(line) + 1 for line in text.split("\n")], initial=0))
        starts.pop()
        self.line_starts = starts

    @property
    def line_count(self) -> int:
        return len(self.line_starts)

    def position(self, offset: int) -> Position:
        offset = max(0, min(offset, len(self.text)))
        line = bisect.bisect_right(self.line_starts, offset) - 1
        return Position(line, offset - self.line_starts[line])

    def range(self, start: int, end: int) -> Range:
        return Range(self.position(start), self.position(end))

    def offset(self, pos: Position) -> int:
        if pos.line >= len(self.line_starts):
            return len(self.text)
        start = self.line_starts[max(pos.line, 0)]
        return min(start + max(pos.column, 0), self.line_end(pos.line))

    def line_end(self, line: int) -> int:
        """Offset of the end of `line`, before its newline."""
        if line + 1 < len(self.line_starts):
            end = self.line_starts[line + 1] - 1
            if end > 0 and self.text[end - 1] == "\r":
                end -= 1
            return end
        return len(self.text)

    def line_text(self, line: int) -> str:
        if line < 0 or line >= len(self.line_starts):
            return ""
        return self.text[self.line_starts[line]: self.line_end(line)]


def indent_width(whitespace: str) -> int:
    """Visual width of leading whitespace, a tab advancing to the next multiple of TAB_WIDTH."""
    if "\t" not in whitespace:
        return whitespace.count(" ")
    width = 0
    for ch in whitespace:
        if ch == "\t":
            width += TAB_WIDTH - width % TAB_WIDTH
        elif ch == " ":
            width += 1
    return width


def leading_whitespace(line: str) -> str:
    return line[: len(line) - len(line.lstrip(" \t\f"))]


class LineMap:
    """Where the lines of a document's model are in its text, when they are not the text's own lines.

    The language server's parser (`incremental.IncrementalParser(labelled_above=...)`) gives each
    top-level block of a large document a *label*: the line its model positions start at, with room
    between one block's label and the next. A block keeps its label while it is the same text, so a
    line break typed above 60k blocks leaves them the same objects, at the same model lines, and only
    this map changes: model line `labels[b] + k` is text line `lines[b] + k`. Labels grow with the
    blocks, as the text's lines do, so model positions compare as text positions do (sorting, ranges
    containing a position). Lines before the first block (comments) are placed as the first block's
    (that block's label may be what its line was before lines were added above it). A consumer converts at its
    edge, as it converts columns (`real`/`model`); a Document without a LineMap needs none."""

    __slots__ = ("labels", "lines")

    def __init__(self, labels: list[int], lines: list[int]) -> None:
        self.labels, self.lines = labels, lines  # block b: model line labels[b] is text line lines[b]

    def real(self, line: int) -> int:
        """The text line of a model line."""
        b = max(bisect.bisect_right(self.labels, line) - 1, 0)
        return self.lines[b] + (line - self.labels[b])

    def model(self, line: int) -> int:
        """The model line of a text line."""
        b = max(bisect.bisect_right(self.lines, line) - 1, 0)
        return self.labels[b] + (line - self.lines[b])

    def real_position(self, pos: Position) -> Position:
        return Position(self.real(pos.line), pos.column)

    def model_position(self, pos: Position) -> Position:
        return Position(self.model(pos.line), pos.column)

    def real_range(self, rng: Range) -> Range:
        return Range(self.real_position(rng.start), self.real_position(rng.end))

    def model_range(self, rng: Range) -> Range:
        return Range(self.model_position(rng.start), self.model_position(rng.end))

    def __repr__(self) -> str:
        return f"LineMap({len(self.labels)} blocks)"


def real_line(line_map: "LineMap | None", line: int) -> int:
    """`line_map.real(line)`, or `line` without a map."""
    return line if line_map is None else line_map.real(line)


def model_line(line_map: "LineMap | None", line: int) -> int:
    """`line_map.model(line)`, or `line` without a map."""
    return line if line_map is None else line_map.model(line)
