"""Diagnostics: what every stage of tdl_core returns beside its values (it never raises on user input)."""

from __future__ import annotations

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
