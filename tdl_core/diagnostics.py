"""Diagnostics: what every stage of tdl_core returns beside its values (it never raises on user input)."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from enum import Enum
from itertools import repeat
from operator import attrgetter
from typing import Any

from .text import Range


class Severity(str, Enum):
    ERROR = "error"
    WARNING = "warning"
    INFORMATION = "information"
    HINT = "hint"


@dataclass(frozen=True, slots=True)
class Related:
    """Another place that explains a diagnostic (the first definition of a duplicate, a cycle member)."""

    file: str
    range: Range
    message: str


@dataclass(frozen=True, slots=True)
class Diagnostic:
    code: str
    severity: Severity
    message: str
    file: str
    range: Range
    related: tuple[Related, ...] = ()
    data: dict[str, Any] | None = field(default=None, compare=False, hash=False)

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR


# The stable codes, with their default severities. See docs/diagnostics.md for each one's meaning.
CODES: dict[str, tuple[Severity, str]] = {
    "TDL001": (Severity.ERROR, "syntax error"),
    "TDL002": (Severity.ERROR, "indentation error"),
    "TDL101": (Severity.ERROR, "duplicate definition"),
    "TDL102": (Severity.ERROR, "unknown simple action"),
    "TDL103": (Severity.ERROR, "argument count mismatch"),
    "TDL104": (Severity.ERROR, "after() names no id"),
    "TDL105": (Severity.ERROR, "duplicate id"),
    "TDL106": (Severity.ERROR, "dependency cycle"),
    "TDL107": (Severity.ERROR, "task no robot can perform"),
    "TDL108": (Severity.WARNING, "composite task no team can fill"),
    "TDL109": (Severity.WARNING, "bad sync group"),
    "TDL110": (Severity.ERROR, "positional argument names no parameter"),
    "TDL111": (Severity.INFORMATION, "no robot file in the workspace"),
    "TDL201": (Severity.ERROR, "Python syntax error"),
    "TDL202": (Severity.ERROR, "YAML error"),
    "TDL203": (Severity.ERROR, "invalid ROS 2 name"),
    "TDL301": (Severity.HINT, "unused simple action"),
}


def diag(code: str, message: str, file: str, rng: Range, *, severity: Severity | None = None,
         related: tuple[Related, ...] = (), data: dict[str, Any] | None = None) -> Diagnostic:
    if rng.end < rng.start:  # never end before the start, whatever the text (a last line of '\v', say)
        rng = Range(rng.start, rng.start)
    return Diagnostic(code, severity or CODES[code][0], message, file, rng, related, data)


def sort_key(d: Diagnostic) -> tuple:
    return (d.file, d.range.start, d.range.end, d.code, d.message)


_BY_CODE, _BY_RANGE, _BY_FILE = attrgetter("code", "message"), attrgetter("range"), attrgetter("file")


def sorted_diagnostics(ds) -> list[Diagnostic]:
    """`sorted(ds, key=sort_key)`, by three stable sorts on keys made in C (code and message, then the
    range, then the file): the same order, ties included, at about half the cost on 60k diagnostics."""
    out = sorted(ds, key=_BY_CODE)
    out.sort(key=_BY_RANGE)
    out.sort(key=_BY_FILE)
    return out


def sorted_after_parts(old_parts: tuple[list, ...], old_out: list[Diagnostic],
                       new_parts: tuple[list, ...]) -> list[Diagnostic] | None:
    """`sorted_diagnostics` of the concatenation of `new_parts` from `old_out`, the sorted
    concatenation of `old_parts` (a file's document diagnostics, then its workspace ones), when an
    edit replaced a few diagnostics (a keystroke): those gone are taken out of the sorted list and
    the new ones inserted where the sort puts them, instead of sorting 60k again. Each part's two
    versions share their ends (the same objects), so what an edit replaced is found part by part
    (shared ends: in C), not in the one middle from the first part's change to the last part's. The
    same list, ties included: None (sort it all) when something could order differently - an object
    twice, one both gone and new, a new one whose key equals another's, many changes."""
    from .incremental import shared_ends  # (incremental imports this module)

    old_mid: list[Diagnostic] = []
    new_mid: list[Diagnostic] = []
    part_of: dict[int, int] = {}  # id -> the part of old_mid it is in
    for k, (old, new) in enumerate(zip(old_parts, new_parts)):
        i, j = shared_ends(old, new)
        mid = old[i:len(old) - j]
        part_of.update(zip(map(id, mid), repeat(k)))
        old_mid.extend(mid)
        mid = new[i:len(new) - j]
        if any(part_of.get(id(d), k) != k for d in mid):
            return None  # one moved to another part: its place among the parts' ends differs
        new_mid.extend(mid)
    old_ids, new_ids = set(map(id, old_mid)), set(map(id, new_mid))
    if len(old_ids) != len(old_mid) or len(new_ids) != len(new_mid):
        return None
    if list(filter(new_ids.__contains__, map(id, old_mid))) != list(filter(old_ids.__contains__, map(id, new_mid))):
        return None  # the kept ones reordered: ties among them could sort otherwise
    gone = [d for d in old_mid if id(d) not in new_ids]
    came = [d for d in new_mid if id(d) not in old_ids]
    return sorted_after_splice(old_out, gone, came)


def sorted_after_splice(old_out: list[Diagnostic], gone: list[Diagnostic], came: list[Diagnostic]) -> list[Diagnostic] | None:
    """`old_out` (sorted) without `gone` and with `came` where the sort puts them; None (sort it
    all) when there are very many, or a new one ties with a kept one or another new one (the input
    order would decide). A few gone are found by bisection, more by one pass; the new ones are
    merged in one pass of slices (a line break that places a few hundred labelled blocks again
    replaces as many diagnostics: inserting them one by one moved 120k pointers each time)."""
    if len(gone) + len(came) > 8192:
        return None
    if len(gone) <= 32:
        out = list(old_out)
        at = []
        for d in gone:
            k = bisect.bisect_left(out, sort_key(d), key=sort_key)
            while k < len(out) and out[k] is not d:
                k += 1
            if k == len(out):
                return None  # (not expected: old_out is old_in sorted)
            at.append(k)
        for k in sorted(at, reverse=True):
            del out[k]
    else:
        gone_ids = {id(d) for d in gone}
        out = [d for d in old_out if id(d) not in gone_ids]
        if len(out) != len(old_out) - len(gone):
            return None  # (not expected: each of gone is once in old_out)
    if not came:
        return out
    new = sorted_diagnostics(came)  # (stable: equal keys keep their input order)
    keys = [sort_key(d) for d in new]
    if any(a == b for a, b in zip(keys, keys[1:])):
        return None
    merged, prev = [], 0
    for d, key in zip(new, keys):
        k = bisect.bisect_left(out, key, lo=prev, key=sort_key)
        if k < len(out) and sort_key(out[k]) == key:
            return None  # a tie with a kept one: the input order decides; sort it all
        merged.extend(out[prev:k])
        merged.append(d)
        prev = k
    merged.extend(out[prev:])
    return merged
