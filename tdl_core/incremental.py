"""Incremental re-parsing for editors: only the top-level blocks whose text changed are parsed again.

A document is cut into its top-level blocks (robots, composite tasks). Each block is parsed alone
(exactly as the recovering parser would) and the result is cached by the block's text. A block that
moved up or down (lines inserted above it) is reused with its positions shifted, not re-parsed. The
result equals `parse_document` of the whole text; a test compares the two on real and edited files.
"""

from __future__ import annotations

import bisect
import dataclasses
import operator
import re
from itertools import islice
from typing import NamedTuple

from . import layout
from .diagnostics import Diagnostic, Related, Severity
from .model import (_LAZY_SLOT, ActionRef, CodeBlock, CompositeTask, Document, Parameter, PublishedTopic, Robot,
                    RosNode, SimpleAction, Task)
from .parser import parse_document
from .text import LineMap, Position, Range


def shared_ends(old, new) -> tuple[int, int]:
    """(i, j): the first i and the last j elements of `old` and `new` are the same objects (they do
    not overlap); what lies between them is what an edit changed. (Compared in C: map(is_) and
    indexOf, about 3x a Python loop on 60k robots.)"""
    n = min(len(old), len(new))
    if old is new:
        return n, 0
    try:
        i = operator.indexOf(map(operator.is_, old, new), False)
    except ValueError:
        i = n
    try:
        j = operator.indexOf(map(operator.is_, islice(reversed(old), n - i), reversed(new)), False)
    except ValueError:
        j = n - i
    return i, j


_COLUMN_0 = re.compile(r"^[^ \t\f\r\n#]", re.M)


class _Starts:
    """The (line, offset) of each top-level block, kept as two lists of ints: a keystroke in a
    document of 60k blocks shifts the offsets after it (a list of ints), not 60k tuples that the
    next garbage collection would traverse (~35 ms per keystroke). Indexing gives a (line, offset)
    tuple; equal to another _Starts, or to a list of such tuples, with the same pairs."""

    __slots__ = ("lines", "offsets")

    def __init__(self, lines: list[int], offsets: list[int]) -> None:
        self.lines, self.offsets = lines, offsets

    def __len__(self) -> int:
        return len(self.offsets)

    def __getitem__(self, i: int) -> tuple[int, int]:
        return self.lines[i], self.offsets[i]

    def __iter__(self):
        return zip(self.lines, self.offsets)

    def __eq__(self, other) -> bool:
        if isinstance(other, _Starts):
            return self.lines == other.lines and self.offsets == other.offsets
        return list(self) == list(other)

    __hash__ = None  # (mutable, like the list it stands for)

    def __repr__(self) -> str:
        return f"_Starts({list(self)!r})"


def _top_level_starts(text: str) -> _Starts | None:
    """(line, offset) of each top-level block, as `layout.top_level` finds them, for the usual file
    whose first item starts at column 0; found with one regular-expression scan instead of a line
    table. None otherwise (an indented first item): such a file is parsed whole."""
    lines: list[int] = []
    offsets: list[int] = []
    line, pos = 0, 0
    for m in _COLUMN_0.finditer(text):
        at = m.start()
        line += text.count("\n", pos, at)
        pos = at
        end = text.find("\n", at)
        stripped = text[at: end if end != -1 else len(text)].rstrip(" \t\f\r")
        if not offsets or layout._could_start_item(stripped):
            lines.append(line)
            offsets.append(at)
    if not offsets:
        return None
    first_content = _FIRST_CONTENT.search(text)
    if first_content is None or first_content.start() != offsets[0]:
        return None  # the first item is indented: let the whole-file parser decide the base level
    return _Starts(lines, offsets)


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


def _top_level_starts_after_edit(old: str, old_starts: _Starts, text: str) -> _Starts | None:
    """`_top_level_starts(text)` from the previous text's: a line is a block start or not by its own
    content (the first one aside), so the starts before the edited lines are kept, those after them
    shifted, and only the edited lines scanned again. Equal to the whole scan (a test compares)."""
    edit = _starts_after_edit(old, old_starts, text)
    return None if edit is None else edit[0]


def _starts_after_edit(old: str, old_starts: _Starts, text: str):
    """(starts, k, rest, dl, delta) for `_top_level_starts_after_edit`: the new starts, the number of
    starts kept as they were (the first k, so blocks 0 .. k-2 are unchanged; 0 when the first
    block's line is edited, or a comment above it), the first old
    start after the edited lines (old_starts[rest:] are new starts[len(starts) - (len(old_starts) -
    rest):], moved by dl lines and delta characters; their blocks' texts are unchanged). None when
    the first item is indented (scan it all)."""
    p = _common_prefix(old, text)
    s = _common_suffix(old, text, min(len(old), len(text)) - p)
    a = text.rfind("\n", 0, p) + 1  # the start of the first edited line
    old_lines, old_offsets = old_starts.lines, old_starts.offsets
    k = bisect.bisect_left(old_offsets, a)  # starts before a: kept (none: the first block's line is edited)
    nl = old.find("\n", len(old) - s)  # the old text's first line wholly after the edit starts after it
    if nl == -1:
        e_old = len(old) + 1
    else:
        e_old = nl + 1
    delta = len(text) - len(old)
    e_new = e_old + delta
    lines, offsets = old_lines[:k], old_offsets[:k]
    line, pos = (lines[-1], offsets[-1]) if k else (0, 0)
    line += text.count("\n", pos, a)
    pos = a
    for m in _COLUMN_0.finditer(text, a, min(e_new, len(text))):
        at = m.start()
        line += text.count("\n", pos, at)
        pos = at
        end = text.find("\n", at)
        stripped = text[at: end if end != -1 else len(text)].rstrip(" \t\f\r")
        if not offsets or layout._could_start_item(stripped):  # (the first item starts a block, as in _top_level_starts)
            lines.append(line)
            offsets.append(at)
    rest = bisect.bisect_left(old_offsets, e_old)
    if k == 0 and rest == 0 and offsets and old_offsets:
        # The old first block was one by being first (any column-0 line is): now it must be one
        # by its own content, as every block after the first.
        end = old.find("\n", old_offsets[0])
        if not layout._could_start_item(old[old_offsets[0]: end if end != -1 else len(old)].rstrip(" \t\f\r")):
            return None
    dl = 0
    if rest < len(old_offsets):
        dl = text.count("\n", a, e_new) - old.count("\n", a, e_old)
        if dl == 0:
            lines.extend(old_lines[rest:])
        else:
            lines.extend([ln + dl for ln in old_lines[rest:]])
        if delta == 0:
            offsets.extend(old_offsets[rest:])
        else:
            offsets.extend([at + delta for at in old_offsets[rest:]])
    first_content = _FIRST_CONTENT.search(text)
    if not offsets or first_content is None or first_content.start() != offsets[0]:
        return None
    return _Starts(lines, offsets), k, rest, dl, delta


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


class Moved(NamedTuple):
    """What an edit above the end of a document moved: the last `j` elements of `new` (a version's
    robots, or its parse diagnostics) are those of `old` (the previous version's tuple) moved by `dl`
    lines: the same blocks' texts, parsed alike, only their line numbers differ. A consumer that keeps
    per-object results (checks, warnings, index entries) takes those of the old objects, moved, for
    them, instead of reading 60k robots again after a line break (`moved_ends`)."""

    old: tuple
    new: tuple
    j: int
    dl: int


def moved_ends(moved: "Moved | None", old, new, shared: tuple[int, int] | None = None) -> tuple[int, int, int]:
    """(i, j, dl): the first i elements of `old` and `new` are the same objects; the last j are the
    same objects (dl 0), or, when `moved` describes these two tuples, old's last j moved by dl lines.
    (i and j never overlap.) `shared`: `shared_ends(old, new)` when the caller has it already."""
    i, j = shared_ends(old, new) if shared is None else shared
    if moved is not None and moved.old is old and moved.new is new and moved.j > j and moved.dl:
        return i, min(moved.j, len(old) - i, len(new) - i), moved.dl
    return i, j, 0


class _Entry:
    __slots__ = ("line", "robots", "composites", "diagnostics")

    def __init__(self, line, robots, composites, diagnostics):
        self.line, self.robots, self.composites, self.diagnostics = line, robots, composites, diagnostics


class _Last:
    """A file's latest parse, block by block: what the next version's parse splices (see
    `IncrementalParser._parse_edit`). keys[b] is block b's text, entries[b] its parse at its line;
    robots, composites and diags are the entries' concatenated, and rcum/ccum/dcum[b] how many of
    each the blocks before b hold."""

    __slots__ = ("text", "starts", "keys", "entries", "robots", "composites", "diags", "rcum", "ccum", "dcum",
                 "labels")

    def __init__(self, text, starts, keys, entries, robots=None, composites=None, diags=None, labels=None) -> None:
        self.text, self.starts, self.keys, self.entries = text, starts, keys, entries
        self.labels = labels  # each block's label (text.LineMap), or None: the blocks are at their lines
        self.robots = tuple(r for e in entries for r in e.robots) if robots is None else robots
        self.composites = tuple(c for e in entries for c in e.composites) if composites is None else composites
        self.diags = tuple(d for e in entries for d in e.diagnostics) if diags is None else diags
        self.rcum = _cumulative(entries, "robots")
        self.ccum = _cumulative(entries, "composites")
        self.dcum = _cumulative(entries, "diagnostics")


def _cumulative(entries, attr: str) -> list[int]:
    out, c = [0], 0
    for e in entries:
        c += len(getattr(e, attr))
        out.append(c)
    return out


def _spliced_cumulative(old: list[int], lo: int, old_hi: int, mid, attr: str) -> list[int]:
    """The cumulative counts of the blocks old[:lo] + mid + the old blocks from old_hi on."""
    out = old[:lo + 1]
    c = out[-1]
    for e in mid:
        c += len(getattr(e, attr))
        out.append(c)
    d = c - old[old_hi]
    out.extend(old[old_hi + 1:] if d == 0 else [x + d for x in old[old_hi + 1:]])
    return out


LABEL_ROOM = 4
"""The lines a labelled block can grow by, when its document is first parsed, before it and the blocks
after it are placed again (see `_labels_for`)."""


class IncrementalParser:
    """Parses documents block by block, caching each file's blocks of its latest version only (so the
    cache never holds more than the workspace itself).

    `labelled_above`: a document of more top-level blocks than this gets block labels (text.LineMap):
    its model lines are not its text's, so that a line break leaves the blocks after it as they
    were, the same objects at the same model lines (only the document's LineMap changes). None: every
    model line is its text line (what `parse_document` gives)."""

    def __init__(self, labelled_above: int | None = None) -> None:
        self.labelled_above = labelled_above
        self._last: dict[str, _Last] = {}  # file -> its latest parse, block by block
        # Robot members, parsed alone under their robot's header:
        # (header, member text) -> (Robot part as parsed, line shift, Robot part shifted into place).
        self._members: dict[str, dict[tuple[str, str], tuple[Robot, int, Robot]]] = {}
        self.hits = 0
        self.misses = 0
        self.member_parses = 0
        # file -> (robots, diagnostics): what its last parse moved (`Moved`), until `forget_moves`
        self.moves: dict[str, tuple[Moved, Moved]] = {}
        self._replaced: list = []  # moves a newer parse replaced, until forget_moves

    def forget_moves(self) -> None:
        """Drop the previous versions the move descriptors hold (called once their consumers have
        run: the old objects are freed then, not on the next keystroke's path)."""
        self.moves.clear()
        self._replaced.clear()

    def parse(self, file: str, text: str) -> Document:
        gone = self.moves.pop(file, None)
        if gone is not None and not self._replaced:  # (freed by forget_moves, off the keystroke's path)
            self._replaced.append(gone)
        last = self._last.get(file)
        starts = None
        if last is not None:
            edit = _starts_after_edit(last.text, last.starts, text)
            if edit is not None:
                doc = self._parse_edit(file, text, last, *edit)
                if doc is not None:
                    return doc
                starts = edit[0]
        if starts is None:
            starts = _top_level_starts(text)
        self._last.pop(file, None)
        if starts is None:
            return parse_document(file, text)
        # (first line, block text) per block. A block's text runs to the start of the next one: blank
        # lines and comments travel with it.
        offsets = starts.offsets
        spans = list(zip(starts.lines, [text[a:b] for a, b in zip(offsets, offsets[1:] + [len(text)])]))
        cache = dict(zip(last.keys, last.entries)) if last is not None else {}
        fresh: dict[str, _Entry] = {}
        missing = sum(1 for _, key in spans if key not in cache)
        if missing > max(2, len(spans) // 5):
            return self._parse_whole(file, text, starts, spans)
        labels = self._labels(starts)
        robots, composites, diags, entries = [], [], [], []
        old_members = self._members.get(file)
        new_members: dict[tuple[str, str], tuple[Robot, int, Robot]] = {}
        self._members[file] = new_members
        for b, (line, key) in enumerate(spans):
            entry = cache.get(key) or fresh.get(key)
            if entry is None:
                self.misses += 1
                entry = self._parse_block(file, key, old_members, new_members)
            else:
                self.hits += 1
            at = line if labels is None else labels[b]
            if entry.line != at:
                entry = _shifted(entry, at - entry.line)
            fresh[key] = entry
            entries.append(entry)
            robots.extend(entry.robots)
            composites.extend(entry.composites)
            diags.extend(entry.diagnostics)
        robots, composites, diags = tuple(robots), tuple(composites), tuple(diags)
        self._last[file] = _Last(text, starts, [key for _, key in spans], entries, robots, composites, diags, labels)
        return Document(file, text, robots, composites, diags, _line_map(labels, starts))

    def _labels(self, starts: _Starts) -> list[int] | None:
        """The labels of a document's blocks when it gets them (see the class): LABEL_ROOM lines
        between one block's start and the next one's more than in the text. None: not labelled."""
        if self.labelled_above is None or len(starts) <= self.labelled_above:
            return None
        return [line + b * LABEL_ROOM for b, line in enumerate(starts.lines)]

    def _window_labels(self, text: str, starts: _Starts, last: _Last, lo: int, new_hi: int, old_hi: int):
        """(labels, w) for `_parse_edit`'s blocks new [lo, new_hi + w), which replace old [lo, old_hi
        + w): w = 0 when the room between old labels lo and old_hi holds the edited blocks; else the w
        blocks after them are placed again too (moved within the room they and the edited ones have
        together), w doubled until that is room enough (the last block's room is unbounded)."""
        n_old, offsets, w = len(last.starts), starts.offsets, 0
        while True:
            end = new_hi + w
            counts = [text.count("\n", offsets[b], offsets[b + 1] if b + 1 < len(offsets) else len(text))
                      for b in range(lo, end)]
            # (a window must leave room: half of what the first parse gave each block, on average)
            labels = _labels_for(last.labels, lo, old_hi + w, counts, 0 if w == 0 else len(counts) * LABEL_ROOM // 2)
            if labels is not None:
                return labels, w
            w = min(max(1, 2 * w), n_old - old_hi)

    def _parse_block(self, file: str, key: str, old_members, new_members) -> _Entry:
        # The first parse of a file reads each robot whole (one parse is cheapest); from the
        # first edit on, robots are read member by member.
        entry = None if old_members is None else self._robot_by_members(file, key, old_members, new_members)
        if entry is None:
            doc = parse_document(file, key)  # the block alone, at line 0; shifted by the caller
            entry = _Entry(0, doc.robots, doc.composite_tasks, doc.diagnostics)
        return entry

    def _parse_edit(self, file: str, text: str, last: _Last, starts, k: int, rest: int, dl: int,
                    delta: int) -> Document | None:
        """The parse of an edited text from the previous version's (`_starts_after_edit`): the blocks before the edited lines are the
        previous version's (the same objects), those after them too (shifted when lines were added or
        removed: their texts are the same), and only the blocks between are looked up or parsed. The
        same Document as the whole loop of `parse` gives; the counts of the previous version's
        robots, composite tasks and diagnostics per block (_Last) say where to cut its tuples, so a
        keystroke in a document of 60k blocks reads a few blocks, not all of them. None when many
        blocks differ (the caller parses as before)."""
        n_old, n_new = len(last.starts), len(starts)
        tail = n_old - rest  # blocks after the edited lines: the same texts
        # the blocks that may differ: new [lo, new_hi), old [lo, old_hi) (from the first: its line was edited)
        lo, new_hi, old_hi = max(k - 1, 0), n_new - tail, rest
        if new_hi - lo > max(2, n_new // 5) or old_hi < lo:
            return None
        labels = None
        if last.labels is not None:
            if self.labelled_above is None or n_new <= self.labelled_above // 2:
                return None  # (it shrank: parsed whole, unlabelled)
            labels, w = self._window_labels(text, starts, last, lo, new_hi, old_hi)
            new_hi, old_hi = new_hi + w, old_hi + w
            dl = 0  # the blocks after these keep their labels: the same objects
        elif self.labelled_above is not None and n_new > 2 * self.labelled_above:
            return None  # it grew: parsed whole, labelled
        old_keys, old_entries = last.keys, last.entries
        known = {old_keys[b]: old_entries[b] for b in range(lo, old_hi)}
        old_members = self._members.get(file)
        new_members: dict[tuple[str, str], tuple[Robot, int, Robot]] = {}
        self._members[file] = new_members
        mid_keys, mid = [], []
        for b in range(lo, new_hi):
            line, start = starts[b]
            if labels is not None:
                line = labels[b - lo]
            end = starts[b + 1][1] if b + 1 < n_new else len(text)
            key = text[start:end]
            entry = known.get(key)
            if entry is None:
                self.misses += 1
                entry = self._parse_block(file, key, old_members, new_members)
                known[key] = entry
            else:
                self.hits += 1
            if entry.line != line:
                entry = _shifted(entry, line - entry.line)
            mid_keys.append(key)
            mid.append(entry)
        self.hits += n_new - len(mid)
        head = old_entries[:lo]
        r0, c0, d0 = last.rcum[lo], last.ccum[lo], last.dcum[lo]
        r1, c1, d1 = last.rcum[old_hi], last.ccum[old_hi], last.dcum[old_hi]
        mid_r = tuple(r for e in mid for r in e.robots)
        mid_c = tuple(c for e in mid for c in e.composites)
        mid_d = tuple(d for e in mid for d in e.diagnostics)
        if dl == 0:
            suffix = old_entries[old_hi:]
            robots = last.robots[:r0] + mid_r + last.robots[r1:]
            composites = last.composites[:c0] + mid_c + last.composites[c1:]
            diags = last.diags[:d0] + mid_d + last.diags[d1:]
        else:  # the blocks after the edit moved: shifted (their texts are the same)
            suffix = [_shifted(e, dl) for e in old_entries[old_hi:]]
            moved_r = tuple(r for e in suffix for r in e.robots)
            moved_d = tuple(d for e in suffix for d in e.diagnostics)
            robots = last.robots[:r0] + mid_r + moved_r
            composites = last.composites[:c0] + mid_c + tuple(c for e in suffix for c in e.composites)
            diags = last.diags[:d0] + mid_d + moved_d
            self.moves[file] = (Moved(last.robots, robots, len(moved_r), dl), Moved(last.diags, diags, len(moved_d), dl))
        state = _Last.__new__(_Last)
        state.text, state.starts = text, starts
        state.keys = old_keys[:lo] + mid_keys + old_keys[old_hi:]
        state.entries = head + mid + suffix
        state.robots, state.composites, state.diags = robots, composites, diags
        state.rcum = _spliced_cumulative(last.rcum, lo, old_hi, mid, "robots")
        state.ccum = _spliced_cumulative(last.ccum, lo, old_hi, mid, "composites")
        state.dcum = _spliced_cumulative(last.dcum, lo, old_hi, mid, "diagnostics")
        state.labels = None if labels is None else last.labels[:lo] + labels + last.labels[old_hi:]
        self._last[file] = state
        return Document(file, text, robots, composites, diags, _line_map(state.labels, starts))

    def _parse_whole(self, file: str, text: str, starts, spans) -> Document:
        """Parse the whole text at once (cheapest when most blocks are new) and cache it per block.
        Labelled, the text parsed has LABEL_ROOM blank lines after each block but the last (so its
        lines are the labels: a blank line after a block is the block's, as if typed in it)."""
        labels = self._labels(starts)
        if labels is None:
            doc = parse_document(file, text)
            lines = [line for line, _ in spans]
        else:
            # (what comes before the first block - comments, blank lines - is read as it is)
            doc = parse_document(file, text[:starts.offsets[0]] + ("\n" * LABEL_ROOM).join([key for _, key in spans]))
            lines = labels
        per_block = [([], [], []) for _ in spans]

        def slot(line: int) -> int:
            return max(bisect.bisect_right(lines, line) - 1, 0)

        for r in doc.robots:
            per_block[slot(r.range.start.line)][0].append(r)
        for c in doc.composite_tasks:
            per_block[slot(c.range.start.line)][1].append(c)
        for d in doc.diagnostics:
            per_block[slot(d.range.start.line)][2].append(d)
        entries = [_Entry(line, tuple(rs), tuple(cs), tuple(ds)) for line, (rs, cs, ds) in zip(lines, per_block)]
        self.misses += len(spans)
        if labels is not None:
            last = self._last[file] = _Last(text, starts, [key for _, key in spans], entries, doc.robots,
                                            doc.composite_tasks, labels=labels)
            return Document(file, text, doc.robots, doc.composite_tasks, last.diags, _line_map(labels, starts))
        self._last[file] = _Last(text, starts, [key for _, key in spans], entries, doc.robots, doc.composite_tasks)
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
                cached = (cached[0], dl, _fast_shift(cached[0], dl))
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
        self.moves.pop(file, None)
        self._last.pop(file, None)
        self._members.pop(file, None)


def _line_map(labels: list[int] | None, starts: _Starts) -> LineMap | None:
    return None if labels is None else LineMap(labels, starts.lines)


def _labels_for(old: list[int], lo: int, old_hi: int, lines: list[int], slack: int = 0) -> list[int] | None:
    """Labels for the blocks an edit replaced old[lo:old_hi] with, block i holding lines[i] line
    breaks: between old[lo] and old[old_hi] (the first block after the edit keeps its label), each
    block's label at least its line breaks + 1 above the one before (a block's model lines then never
    reach the next one's). The old labels where they fit (same blocks: the same labels), else the room
    shared out. None when there is not room enough, with `slack` lines to spare."""
    if not lines:
        return []
    start = old[lo]
    if old_hi < len(old):
        end = old[old_hi]
    else:
        end = start + sum(lines) + len(lines) * (LABEL_ROOM + 1)
    if old_hi - lo == len(lines):
        same = old[lo:old_hi]
        if all(a + n < b for a, n, b in zip(same, lines, same[1:] + [end])):
            return same
    free = end - start - sum(lines) - len(lines)
    if free < slack:
        return None
    # The first block (where the edit is, and where the next keystrokes go) gets half the room, the
    # others share the rest: the next time it runs out, the window that holds room enough is about
    # twice as wide, so that typing line after line in one block moves O(1) blocks per line.
    first = free // 2 if len(lines) > 1 else free
    room = (free - first) // max(1, len(lines) - 1)
    out, at = [], start
    for k, n in enumerate(lines):
        out.append(at)
        at += n + 1 + (first if k == 0 else room)
    return out


def _shifted(entry: _Entry, dl: int) -> _Entry:
    robots, composites, diags = entry.robots, entry.composites, entry.diagnostics
    # (a block is mostly one robot with a diagnostic or none: no comprehension for those)
    return _Entry(entry.line + dl,
                  (_lazy_moved_robot(robots[0], dl),) if len(robots) == 1 else
                  tuple([_lazy_moved_robot(r, dl) for r in robots]),
                  _fast_shift(composites, dl) if composites else composites,
                  () if not diags else (_SHIFT_DIAGNOSTIC(diags[0], dl),) if len(diags) == 1 else
                  tuple([_fast_shift(d, dl) for d in diags]))


def _shift_diag(d: Diagnostic, dl: int) -> Diagnostic:
    related = tuple(Related(r.file, _shift(r.range, dl), r.message) for r in d.related)
    return dataclasses.replace(d, range=_shift(d.range, dl), related=related)


# `_fast_shift`: what `_shift` (and `_shift_diag`) make, at a fraction of the cost. Every block after a
# line break typed in a 5 MB document moves (60k robots: `_shift`'s dataclasses.fields/replace took
# ~3.5 s). Each model class's fields are read and written through their slots (as the parser makes
# objects: no frozen __init__), values dispatched on their exact type; an ActionRef whose ranges were
# never read stays lazy (its ranges are made, shifted, when first read).
_tnew = tuple.__new__
_onew = object.__new__


def _shift_range(r: Range, dl: int) -> Range:
    s, e = r
    return _tnew(Range, (_tnew(Position, (s[0] + dl, s[1])), _tnew(Position, (e[0] + dl, e[1]))))


def _shift_value(v, dl: int):
    t = type(v)
    if t is Range:
        return _shift_range(v, dl)
    if t is tuple:
        if not v or type(v[0]) in _PLAIN:
            return v
        return tuple([_shift_value(x, dl) for x in v])
    if t in _PLAIN:
        return v
    if t is Position:
        return _tnew(Position, (v[0] + dl, v[1]))
    shifter = _SHIFTERS.get(t)
    return shifter(v, dl) if shifter is not None else _shift(v, dl)


_PLAIN = frozenset({str, int, type(None), bool, float, Severity})


def _fast_shift(obj, dl: int):
    """`_shift(obj, dl)` (a Diagnostic: `_shift_diag`), made faster (an equal result)."""
    return _shift_value(obj, dl)


def _make_shifter(cls):
    """The shifter of one model class, written out field by field from its annotations (a field of
    a kind not listed here is shifted by `_shift_value`)."""
    names = {"Range": "range", "Range | None": "range", "tuple[Range, ...]": "ranges",
             "CodeBlock | None": "CodeBlock", "tuple[int, ...]": "plain", "tuple[str, ...]": "plain",
             "str": "plain", "str | None": "plain", "int | None": "plain", "Severity": "plain",
             "dict[str, Any] | None": "plain"}
    env = {"cls": cls, "new": _onew, "tnew": _tnew, "Range": Range, "Position": Position, "value": _shift_value,
           "LAZY_GET": _LAZY_SLOT.__get__, "LAZY_SET": _LAZY_SLOT.__set__, "lazy_shift": _shifted_lazy}
    lazy_names = set(getattr(cls, "_LAZY", ()))
    body = []
    for k, f in enumerate(dataclasses.fields(cls)):
        env[f"g{k}"], env[f"s{k}"] = cls.__dict__[f.name].__get__, cls.__dict__[f.name].__set__
        kind = names.get(f.type)
        if kind is None and f.type.startswith("tuple[") and f.type.endswith(", ...]"):
            kind = ("tuple", f.type[6:-6])
        if cls is CodeBlock and f.name == "first_line":
            code = f"s{k}(out, g{k}(o) + dl)"
        elif kind == "plain":
            code = f"s{k}(out, g{k}(o))"
        elif kind == "range":
            code = (f"v = g{k}(o)\n    if v is not None:\n        a, b = v\n        v = tnew(Range, (tnew(Position, "
                    f"(a[0] + dl, a[1])), tnew(Position, (b[0] + dl, b[1]))))\n    s{k}(out, v)")
        elif kind == "ranges":
            code = (f"v = g{k}(o)\n    s{k}(out, tuple([tnew(Range, (tnew(Position, (a[0] + dl, a[1])), "
                    f"tnew(Position, (b[0] + dl, b[1])))) for a, b in v]) if v else v)")
        elif kind == "CodeBlock":
            code = f"v = g{k}(o)\n    s{k}(out, v if v is None else SH_CodeBlock(v, dl))"
        elif isinstance(kind, tuple) and kind[1] in _SHIFTER_CLASSES:
            code = f"v = g{k}(o)\n    s{k}(out, tuple([SH_{kind[1]}(x, dl) for x in v]) if v else v)"
        else:
            code = f"s{k}(out, value(g{k}(o), dl))"
        if f.name in lazy_names:
            code = "if lazy is None:\n        " + code.replace("\n    ", "\n        ")
        body.append(code)
    lazy_head = lazy_tail = ""
    if lazy_names:
        lazy_head = "    try:\n        lazy = LAZY_GET(o, cls)\n    except AttributeError:\n        lazy = None\n"
        lazy_tail = ("    if lazy is not None:  # its ranges made when first read: the original's, shifted\n"
                     "        inner, total = (lazy[1][0], lazy[1][1] + dl) if lazy[0] is lazy_shift else (lazy, dl)\n"
                     "        LAZY_SET(out, (lazy_shift, (inner, total)))\n")
    source = (f"def shift(o, dl):\n    out = new(cls)\n{lazy_head}" + "".join(f"    {c}\n" for c in body)
              + lazy_tail + "    return out\n")
    return source, env


def _shifted_lazy(lazy: tuple, dl: int) -> tuple:
    make, args = lazy
    return tuple([_shift_value(v, dl) for v in make(*args)])


_SHIFTER_CLASSES = {cls.__name__: cls for cls in (Robot, SimpleAction, CodeBlock, Parameter, PublishedTopic, RosNode,
                                                  CompositeTask, Task, ActionRef, Diagnostic, Related)}


def _shifters() -> dict:
    made = {}
    refs = {f"SH_{name}": None for name in _SHIFTER_CLASSES}
    envs = []
    for name, cls in _SHIFTER_CLASSES.items():
        source, env = _make_shifter(cls)
        env.update(refs)
        exec(compile(source, f"<shift {name}>", "exec"), env)
        made[cls] = env["shift"]
        envs.append(env)
    for env in envs:  # each shifter calls the others by name
        env.update({f"SH_{cls.__name__}": fn for cls, fn in made.items()})
    return made


_SHIFTERS = _shifters()
_SHIFT_DIAGNOSTIC = _SHIFTERS[Diagnostic]


# Moved robots are made lazily: a line break typed near the top of a 5 MB document moves 7k robots
# with 72k simple actions (1.7M objects made by `_fast_shift`: ~0.7 s), and the consumers that know
# what moved (`Moved`: the checks, the index's names, the Python warnings) read none of them. A moved
# robot holds its name and file; the rest is made, moved, when first read (`model._LazyRanges`), its
# simple actions lazily in turn (the index reads their names only). Moving a robot that is still lazy
# moves its origin further: never a chain.
_R_NAME, _R_FILE = Robot.__dict__["name"].__set__, Robot.__dict__["file"].__set__
_R_ACTIONS, _R_NODES = Robot.__dict__["simple_actions"].__set__, Robot.__dict__["ros_nodes"].__set__
_A_NAME, _A_ROBOT = SimpleAction.__dict__["name"].__set__, SimpleAction.__dict__["robot"].__set__
_LAZY_GET, _LAZY_SET = _LAZY_SLOT.__get__, _LAZY_SLOT.__set__


def _moved_robot_fields(robot: Robot, dl: int) -> tuple:
    """Robot._LAZY of `robot` moved by dl lines."""
    setup = robot.setup
    return (_shift_range(robot.range, dl), _shift_range(robot.name_range, dl),
            _shift_value(robot.published_data, dl), None if setup is None else _SHIFTERS[CodeBlock](setup, dl))


def _moved_action_fields(action: SimpleAction, dl: int) -> tuple:
    """SimpleAction._LAZY of `action` moved by dl lines."""
    code = action.code
    return (_shift_value(action.parameters, dl), None if code is None else _SHIFTERS[CodeBlock](code, dl),
            _shift_range(action.range, dl), _shift_range(action.name_range, dl), _shift_range(action.header_range, dl))


def _origin(obj, cls, make, dl: int) -> tuple:
    """(object, dl) to make a lazy move of `obj` from: obj's own origin when it is a lazy move still."""
    try:
        lazy = _LAZY_GET(obj, cls)
    except AttributeError:
        return obj, dl
    if lazy is None:
        return obj, dl
    if lazy[0] is make:
        origin, d0 = lazy[1]
        return origin, d0 + dl
    getattr(obj, cls._LAZY[0])  # lazy otherwise (not made by this module): made now
    return obj, dl


def _lazy_moved_robot(robot: Robot, dl: int) -> Robot:
    """`_fast_shift(robot, dl)`, made when first read; its simple actions (what the index reads: their
    names and parameter counts) are moved lazily now, its ROS nodes moved now."""
    out = _onew(Robot)
    _R_NAME(out, robot.name)
    _R_FILE(out, robot.file)
    nodes = robot.ros_nodes  # (usually none; the Python warnings count them)
    _R_NODES(out, _shift_value(nodes, dl) if nodes else nodes)
    try:
        lazy = _LAZY_GET(robot, Robot)
    except AttributeError:  # a robot as parsed: so are its simple actions (never lazy)
        lazy = None
        _R_ACTIONS(out, tuple([_lazy_action(_moved_action_fields, a, dl) for a in robot.simple_actions]))
    else:
        if lazy is not None and lazy[0] is _moved_robot_fields:
            # A move not read yet: so much moved from its origin, whose simple actions these are
            # moves of too (moved by as much: made from those directly, with no look at each one).
            origin, d0 = lazy[1]
            total = d0 + dl
            _R_ACTIONS(out, tuple([_lazy_action(_moved_action_fields, a, total) for a in origin.simple_actions]))
            _LAZY_SET(out, (_moved_robot_fields, (origin, total)))
            return out
        # a move that was read: its simple actions are moves too (each made or not)
        _R_ACTIONS(out, tuple([_lazy_moved_action(a, dl) for a in robot.simple_actions]))
    _LAZY_SET(out, (_moved_robot_fields, _origin(robot, Robot, _moved_robot_fields, dl)))
    return out


def _lazy_action(make, action: SimpleAction, dl: int) -> SimpleAction:
    """A lazy move of `action`, which is no lazy move itself (its fields are made by make(action, dl))."""
    out = _onew(SimpleAction)
    _A_NAME(out, action.name)
    _A_ROBOT(out, action.robot)
    _LAZY_SET(out, (make, (action, dl)))
    return out


def _lazy_moved_action(action: SimpleAction, dl: int) -> SimpleAction:
    """`_fast_shift(action, dl)`, made when first read (from its origin, if it is a move itself)."""
    return _lazy_action(_moved_action_fields, *_origin(action, SimpleAction, _moved_action_fields, dl))


def at_text_lines(doc: Document) -> Document:
    """`doc` with its model at its text's lines: what `parse_document` gives, for a document whose
    blocks are labelled (Document.line_map); `doc` itself otherwise. Each robot, composite task and
    diagnostic is one block's, moved by that block's label-to-line difference."""
    line_map = doc.line_map
    if line_map is None:
        return doc

    def moved(obj):
        at = obj.range.start.line
        dl = line_map.real(at) - at
        return obj if dl == 0 else _fast_shift(obj, dl)

    return Document(doc.file, doc.text, tuple(map(moved, doc.robots)), tuple(map(moved, doc.composite_tasks)),
                    tuple(map(moved, doc.diagnostics)))
