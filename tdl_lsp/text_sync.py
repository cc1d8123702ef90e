"""pygls's TextDocument with an incremental change applied in time independent of the document's size.

pygls applies a change by splitting the whole text into lines and writing every line again (132 ms
per keystroke in a 5 MB document). `FastTextDocument` finds the two lines the change's range names
and splices the text, with pygls's own position conversion (`range_from_client_units`, its clamping
included) on a lazy sequence of those lines: the same result (a test compares the two on random
edits). Texts with line breaks other than "\\n" (which `str.splitlines` counts too) keep pygls's way.
A text this class spliced from such texts is known to be one (no scan of it for the next change), and
a position on an ASCII line (every character one code unit in any encoding) is converted without
pygls's loop over the line's characters (the same clamping).
"""

from __future__ import annotations

from collections.abc import Sequence

from pygls.workspace.text_document import TextDocument

_OTHER_BREAKS = ("\r", "\v", "\f", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029")


def _only_lf(text: str) -> bool:
    return not any(ch in text for ch in _OTHER_BREAKS)


class _Lines(Sequence):
    """`text.splitlines(True)` of a text whose only line break is "\\n", each line made when asked for."""

    def __init__(self, text: str) -> None:
        self.text = text
        self._len: int | None = None
        self._start: tuple[int, int] = (0, 0)  # the last line asked for, and where it starts

    def __len__(self) -> int:
        if self._len is None:
            t = self.text
            self._len = t.count("\n") + (1 if t and not t.endswith("\n") else 0)
        return self._len

    def start(self, k: int) -> int:
        """The offset where line k starts (just after the k-th newline), k <= the newline count."""
        if k == 0:
            return 0
        if self._start[0] == k:  # (a change's line is asked for again and again)
            return self._start[1]
        t = self.text
        lo, hi, below = 0, len(t), 0  # below: newlines in t[:lo] (fewer than k); t[:hi] holds k or more
        while hi - lo > 4096:
            mid = (lo + hi) // 2
            c = below + t.count("\n", lo, mid)
            if c >= k:
                hi = mid
            else:
                lo, below = mid, c
        at = lo - 1
        for _ in range(k - below):
            at = t.index("\n", at + 1)
        self._start = (k, at + 1)
        return at + 1

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        n = len(self)
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError(k)
        a = self.start(k)
        b = self.text.find("\n", a)
        return self.text[a: b + 1 if b != -1 else len(self.text)]


def _from_client(codec, lines: _Lines, position) -> tuple[int, int]:
    """`codec.position_from_client_units(lines, position)` as (line, column)."""
    n = len(lines)
    if 0 < n and position.line < n:
        line = lines[position.line]
        if line.isascii():  # one code unit per character: pygls's loop ends where the column is
            if not line:
                return position.line, 0
            if position.character > len(line):
                position.character = len(line) - 1  # (pygls's clamp, which it writes back too)
            return position.line, position.character
    p = codec.position_from_client_units(lines, position)
    return p.line, p.character


class FastTextDocument(TextDocument):
    _lf_text: str | None = None  # the source, when this class made it of texts with "\n" breaks only

    def _apply_incremental_change(self, change) -> None:
        source = self.source
        if not ((source is self._lf_text or _only_lf(source)) and _only_lf(change.text)):
            return super()._apply_incremental_change(change)
        lines = _Lines(source)
        codec = self._position_codec
        start = _from_client(codec, lines, change.range.start)
        end = _from_client(codec, lines, change.range.end)
        if start[0] == len(lines):  # (an edit at the very end: as pygls)
            self._source = self._lf_text = source + change.text
            return
        if not start[0] <= end[0] < len(lines):
            return super()._apply_incremental_change(change)
        # pygls writes lines[start][:start column] + text + lines[end][end column:] between the
        # lines before and after: the same as one splice at those offsets.
        a = lines.start(start[0]) + start[1]
        b = (a - start[1] if end[0] == start[0] else lines.start(end[0])) + end[1]
        self._source = self._lf_text = source[:a] + change.text + source[b:]


def use_fast_documents(workspace) -> None:
    """Make `workspace` (pygls's) create FastTextDocuments."""

    def create(doc_uri, source=None, version=None, language_id=None):
        return FastTextDocument(doc_uri, source=source, version=version, language_id=language_id,
                                sync_kind=workspace._sync_kind, position_codec=workspace._position_codec)

    workspace._create_text_document = create
