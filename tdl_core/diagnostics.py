"""Diagnostics: what every stage of tdl_core returns beside its values (it never raises on user input)."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from enum import Enum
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

    gone: list[Diagnostic] = []
    came: list[Diagnostic] = []
    for old, new in zip(old_parts, new_parts):
        i, j = shared_ends(old, new)
        gone.extend(old[i:len(old) - j])
        came.extend(new[i:len(new) - j])
    if len({id(d) for d in gone}) != len(gone) or len({id(d) for d in came}) != len(came):
        return None
    if not gone or not came:
        return sorted_after_splice(old_out, gone, came)
    came_ids = {id(d) for d in came}
    if any(id(d) in came_ids for d in gone):
        return None  # one object in both (moved between parts, or within one): sort it all
    return sorted_after_splice(old_out, gone, came)


def sorted_after_splice(old_out: list[Diagnostic], gone: list[Diagnostic], came: list[Diagnostic]) -> list[Diagnostic] | None:
    """`old_out` (sorted) without `gone` and with `came` where the sort puts them; None (sort it
    all) when there are many, or a new one ties with a kept one (the input order would decide)."""
    if len(gone) + len(came) > 256:
        return None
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
    for d in sorted_diagnostics(came):  # (stable: equal keys keep their input order)
        key = sort_key(d)
        k = bisect.bisect_left(out, key, key=sort_key)
        if k < len(out) and sort_key(out[k]) == key:
            return None  # a tie with a kept one: the input order decides; sort it all
        out.insert(k, d)
    return out
