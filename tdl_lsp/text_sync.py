"""pygls's TextDocument with an incremental change applied in time independent of the document's size.

pygls applies a change by splitting the whole text into lines and writing every line again (132 ms
per keystroke in a 5 MB document). `FastTextDocument` finds the two lines the change's range names
and splices the text, with pygls's own position conversion (`range_from_client_units`, its clamping
included) on a lazy sequence of those lines: the same result (a test compares the two on random
edits). Texts with line breaks other than "\\n" (which `str.splitlines` counts too) keep pygls's way.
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

    def __len__(self) -> int:
        if self._len is None:
            t = self.text
            self._len = t.count("\n") + (1 if t and not t.endswith("\n") else 0)
        return self._len

    def start(self, k: int) -> int:
        """The offset where line k starts (just after the k-th newline), k <= the newline count."""
        if k == 0:
            return 0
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


class FastTextDocument(TextDocument):
    def _apply_incremental_change(self, change) -> None:
        source = self.source
        if not (_only_lf(source) and _only_lf(change.text)):
            return super()._apply_incremental_change(change)
        lines = _Lines(source)
        rng = self._position_codec.range_from_client_units(lines, change.range)
        start, end = rng.start, rng.end
        if start.line == len(lines):  # (an edit at the very end: as pygls)
            self._source = source + change.text
            return
        if not start.line <= end.line < len(lines):
            return super()._apply_incremental_change(change)
        # pygls writes lines[start][:start column] + text + lines[end][end column:] between the
        # lines before and after: the same as one splice at those offsets.
        a = lines.start(start.line) + start.character
        b = lines.start(end.line) + end.character
        self._source = source[:a] + change.text + source[b:]


def use_fast_documents(workspace) -> None:
    """Make `workspace` (pygls's) create FastTextDocuments."""

    def create(doc_uri, source=None, version=None, language_id=None):
        return FastTextDocument(doc_uri, source=source, version=version, language_id=language_id,
                                sync_kind=workspace._sync_kind, position_codec=workspace._position_codec)

    workspace._create_text_document = create
