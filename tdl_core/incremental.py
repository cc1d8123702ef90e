"""Incremental re-parsing for editors: only the top-level blocks whose text changed are parsed again.

A document is cut into its top-level blocks (robots, composite tasks). Each block is parsed alone
(exactly as the recovering parser would) and the result is cached by the block's text. A block that
moved up or down (lines inserted above it) is reused with its positions shifted, not re-parsed. The
result equals `parse_document` of the whole text; a test compares the two on real and edited files.
"""

from __future__ import annotations

import bisect
import dataclasses
import re

from . import layout
from .diagnostics import Diagnostic, Related
from .model import CodeBlock, Document, Robot
from .parser import parse_document
from .text import Position, Range


_COLUMN_0 = re.compile(r"^[^ \t\f\r\n#]", re.M)


def _top_level_starts(text: str) -> list[tuple[int, int]] | None:
    """(line, offset) of each top-level block, as `layout.top_level` finds them, for the usual file
    whose first item starts at column 0; found with one regular-expression scan instead of a line
    table. None otherwise (an indented first item): such a file is parsed whole."""
    starts: list[tuple[int, int]] = []
    line, pos = 0, 0
    for m in _COLUMN_0.finditer(text):
        at = m.start()
        line += text.count("\n", pos, at)
        pos = at
        end = text.find("\n", at)
        stripped = text[at: end if end != -1 else len(text)].rstrip(" \t\f\r")
        if not starts or layout._could_start_item(stripped):
            starts.append((line, at))
    if not starts:
        return None
    first_content = _FIRST_CONTENT.search(text)
    if first_content is None or first_content.start() != starts[0][1]:
        return None  # the first item is indented: let the whole-file parser decide the base level
    return starts


_FIRST_CONTENT = re.compile(r"^[ \t\f]*[^ \t\f\r\n#]", re.M)


def _common_prefix(a: str, b: str) -> int:
    """The length of the longest common prefix of a and b (a binary search of slice comparisons: a
    few memcmp over the text, not a Python loop per character)."""
    lo, hi = 0, min(len(a), len(b))
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if a[lo:mid] == b[lo:mid]:
            lo = mid
        else:
            hi = mid - 1
    return lo


def _common_suffix(a: str, b: str, limit: int) -> int:
    """The length of the longest common suffix of a and b, at most `limit`."""
    lo, hi = 0, min(limit, len(a), len(b))
    la, lb = len(a), len(b)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if a[la - mid: la - lo] == b[lb - mid: lb - lo]:
            lo = mid
        else:
            hi = mid - 1
    return lo


def _offset(start: tuple[int, int]) -> int:
    return start[1]


def _top_level_starts_after_edit(old: str, old_starts: list[tuple[int, int]], text: str) -> list[tuple[int, int]] | None:
    """`_top_level_starts(text)` from the previous text's: a line is a block start or not by its own
    content (the first one aside), so the starts before the edited lines are kept, those after them
    shifted, and only the edited lines scanned again. Equal to the whole scan (a test compares)."""
    p = _common_prefix(old, text)
    s = _common_suffix(old, text, min(len(old), len(text)) - p)
    a = text.rfind("\n", 0, p) + 1  # the start of the first edited line
    k = bisect.bisect_left(old_starts, a, key=_offset)  # starts before a: kept
    if k == 0:
        return None  # the first block's line is edited (or one comes before it): scan it all
    nl = old.find("\n", len(old) - s)  # the old text's first line wholly after the edit starts after it
    if nl == -1:
        e_old = len(old) + 1
    else:
        e_old = nl + 1
    delta = len(text) - len(old)
    e_new = e_old + delta
    starts = old_starts[:k]
    line, pos = starts[-1][0], starts[-1][1]
    line += text.count("\n", pos, a)
    pos = a
    for m in _COLUMN_0.finditer(text, a, min(e_new, len(text))):
        at = m.start()
        line += text.count("\n", pos, at)
        pos = at
        end = text.find("\n", at)
        stripped = text[at: end if end != -1 else len(text)].rstrip(" \t\f\r")
        if layout._could_start_item(stripped):
            starts.append((line, at))
    rest = bisect.bisect_left(old_starts, e_old, key=_offset)
    if rest < len(old_starts):
        dl = text.count("\n", a, e_new) - old.count("\n", a, e_old)
        if dl == 0 and delta == 0:
            starts.extend(old_starts[rest:])
        else:
            starts.extend([(ln + dl, at + delta) for ln, at in old_starts[rest:]])
    first_content = _FIRST_CONTENT.search(text)
    if first_content is None or first_content.start() != starts[0][1]:
        return None
    return starts


def _shift(obj, dl: int):
    """A copy of a model object (or tuple of them) with every line number moved by `dl`."""
    if isinstance(obj, Position):
        return Position(obj.line + dl, obj.column)
    if isinstance(obj, Range):
        return Range(Position(obj.start.line + dl, obj.start.column), Position(obj.end.line + dl, obj.end.column))
    if isinstance(obj, tuple):
        return tuple(_shift(x, dl) for x in obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, (Position, Range, tuple)) or (dataclasses.is_dataclass(value) and not isinstance(value, type)):
                changes[f.name] = _shift(value, dl)
        if isinstance(obj, CodeBlock):
            changes["first_line"] = obj.first_line + dl
        return dataclasses.replace(obj, **changes)
    return obj


class _Entry:
    __slots__ = ("line", "robots", "composites", "diagnostics")

    def __init__(self, line, robots, composites, diagnostics):
        self.line, self.robots, self.composites, self.diagnostics = line, robots, composites, diagnostics


class IncrementalParser:
    """Parses documents block by block, caching each file's blocks of its latest version only (so the
    cache never holds more than the workspace itself)."""

    def __init__(self) -> None:
        self._files: dict[str, dict[str, _Entry]] = {}
        self._starts: dict[str, tuple[str, list[tuple[int, int]]]] = {}  # file -> (text, its block starts)
        # Robot members, parsed alone under their robot's header:
        # (header, member text) -> (Robot part as parsed, line shift, Robot part shifted into place).
        self._members: dict[str, dict[tuple[str, str], tuple[Robot, int, Robot]]] = {}
        self.hits = 0
        self.misses = 0
        self.member_parses = 0

    def parse(self, file: str, text: str) -> Document:
        last = self._starts.get(file)
        starts = _top_level_starts_after_edit(last[0], last[1], text) if last is not None else None
        if starts is None:
            starts = _top_level_starts(text)
        if starts is None:
            self._starts.pop(file, None)
        else:
            self._starts[file] = (text, starts)
        if starts is None:
            return parse_document(file, text)
        spans = []  # (first line, block text) per block
        for i, (line, start) in enumerate(starts):
            # A block's text runs to the start of the next one: blank lines and comments travel with it.
            end = starts[i + 1][1] if i + 1 < len(starts) else len(text)
            spans.append((line, text[start:end]))
        cache = self._files.get(file, {})
        fresh: dict[str, _Entry] = {}
        self._files[file] = fresh
        missing = sum(1 for _, key in spans if key not in cache)
        if missing > max(2, len(spans) // 5):
            return self._parse_whole(file, text, spans, fresh)
        robots, composites, diags = [], [], []
        old_members = self._members.get(file)
        new_members: dict[tuple[str, str], tuple[Robot, int, Robot]] = {}
        self._members[file] = new_members
        for line, key in spans:
            entry = cache.get(key) or fresh.get(key)
            if entry is None:
                self.misses += 1
                # The first parse of a file reads each robot whole (one parse is cheapest); from the
                # first edit on, robots are read member by member.
                entry = None if old_members is None else self._robot_by_members(file, key, old_members, new_members)
                if entry is None:
                    doc = parse_document(file, key)  # the block alone, at line 0; shifted below
                    entry = _Entry(0, doc.robots, doc.composite_tasks, doc.diagnostics)
            else:
                self.hits += 1
            if entry.line != line:
                dl = line - entry.line
                entry = _Entry(line, _shift(entry.robots, dl), _shift(entry.composites, dl),
                               tuple(_shift_diag(d, dl) for d in entry.diagnostics))
            fresh[key] = entry
            robots.extend(entry.robots)
            composites.extend(entry.composites)
            diags.extend(entry.diagnostics)
        return Document(file, text, tuple(robots), tuple(composites), tuple(diags))

    def _parse_whole(self, file: str, text: str, spans, fresh: dict) -> Document:
        """Parse the whole text at once (cheapest when most blocks are new) and cache it per block."""
        doc = parse_document(file, text)
        starts = [line for line, _ in spans]
        per_block = [([], [], []) for _ in spans]

        def slot(line: int) -> int:
            return max(bisect.bisect_right(starts, line) - 1, 0)

        for r in doc.robots:
            per_block[slot(r.range.start.line)][0].append(r)
        for c in doc.composite_tasks:
            per_block[slot(c.range.start.line)][1].append(c)
        for d in doc.diagnostics:
            per_block[slot(d.range.start.line)][2].append(d)
        for (line, key), (rs, cs, ds) in zip(spans, per_block):
            fresh[key] = _Entry(line, tuple(rs), tuple(cs), tuple(ds))
        self.misses += len(spans)
        return doc

    def _robot_by_members(self, file: str, chunk: str, old: dict, new: dict) -> _Entry | None:
        """A robot block whose members are parsed one by one (each under the robot's header), so
        typing in one simple action re-parses only that action. None when the block is not a plain,
        well-formed robot: the caller then parses it whole."""
        if not chunk.lstrip().startswith("robot"):
            return None
        lines = layout.split_lines(chunk)
        nonblank = [ln for ln in lines if not ln.blank]
        if len(nonblank) < 2 or nonblank[0].number != 0:
            return None
        members = layout.children(lines, layout.Block(0, nonblank[-1].number))
        if not members or any(lines[m.first].indent != lines[members[0].first].indent for m in members):
            return None
        header = chunk[: lines[0].end]
        parts = []
        for i, m in enumerate(members):
            start = lines[m.first].start
            end = lines[members[i + 1].first].start if i + 1 < len(members) else len(chunk)
            key = (header, chunk[start:end])
            cached = old.get(key) or new.get(key)  # (part as parsed, its shift, the part shifted)
            if cached is None:
                self.member_parses += 1
                doc = parse_document(file, header + "\n" + key[1])
                if len(doc.robots) != 1 or doc.composite_tasks or doc.diagnostics:
                    return None
                cached = (doc.robots[0], 0, doc.robots[0])
            dl = m.first - 1
            if cached[1] != dl:  # the member moved: shift it once, and keep it shifted
                cached = (cached[0], dl, _shift(cached[0], dl))
            new[key] = cached
            parts.append(cached)
        first = parts[0][0]
        published, actions, nodes, setup = [], [], [], None
        for _, _, part in parts:
            published.extend(part.published_data)
            actions.extend(part.simple_actions)
            nodes.extend(part.ros_nodes)
            setup = part.setup if part.setup is not None else setup
            last = part
        robot = Robot(first.name, file, Range(first.range.start, last.range.end), first.name_range,
                      tuple(published), setup, tuple(actions), tuple(nodes))
        return _Entry(0, (robot,), (), ())

    def forget(self, file: str) -> None:
        self._files.pop(file, None)
        self._starts.pop(file, None)
        self._members.pop(file, None)


def _shift_diag(d: Diagnostic, dl: int) -> Diagnostic:
    related = tuple(Related(r.file, _shift(r.range, dl), r.message) for r in d.related)
    return dataclasses.replace(d, range=_shift(d.range, dl), related=related)
