"""The server's view of the workspace: a tdl_core Workspace keyed by URI, fed from disk and editors.

Open documents override what is on disk; files on disk are indexed at start and followed through
file-watcher and file-operation notifications. Everything LSP-specific about positions (UTF-16
columns) is converted here, once, at the edge.
"""

from __future__ import annotations

import bisect
import gc
import json
import logging
import os
from pathlib import Path
from urllib.parse import unquote, urlparse

from lsprotocol import types as lsp
from pygls.uris import from_fs_path

from tdl_core import Diagnostic, Range, Severity, Workspace
from tdl_core.files import read_text
from tdl_core.project import in_workspace, workspace_files
from tdl_core.text import LineIndex, LineMap, Position, model_line, real_line
from tdl_core.workspace import shared_ends

log = logging.getLogger("tdl_lsp")

MAX_DIAGNOSTICS = 1000
"""The most diagnostics one file's publish (or pull report) carries, as compilers stop after so many
errors: a 5 MB file with an error in every robot has 60k (10.8 MB of JSON that the editor decodes at
every keystroke). Past it, one TDL003 says how many more there are (`tdl check` lists them all).
`tdl-lsp --max-diagnostics N` or the initialization option `maxDiagnostics` sets it (0: no limit)."""

LABELLED_ABOVE = int(os.environ.get("TDL_LSP_LABELLED_ABOVE", "2000"))
"""A document of more top-level blocks than this gets block labels (tdl_core.text.LineMap): a line
break typed in it leaves the blocks after it as they were (otherwise each of them is a new object at
its new lines, and every cache keyed on them starts again: ~1 s in a 5 MB document with an error in
every robot). The environment variable is for tests: 0 labels every document."""

SEVERITY = {
    Severity.ERROR: lsp.DiagnosticSeverity.Error,
    Severity.WARNING: lsp.DiagnosticSeverity.Warning,
    Severity.INFORMATION: lsp.DiagnosticSeverity.Information,
    Severity.HINT: lsp.DiagnosticSeverity.Hint,
}


def uri_to_path(uri: str) -> str | None:
    parsed = urlparse(uri)
    if parsed.scheme != "file":
        return None
    return unquote(parsed.path)


def path_to_uri(path: str | os.PathLike) -> str:
    return from_fs_path(str(path)) or Path(path).resolve().as_uri()


def _units(ch: str, encoding: str) -> int:
    if encoding == "utf-8":
        return len(ch.encode("utf-8"))
    if encoding == "utf-32":
        return 1
    return 2 if ord(ch) > 0xFFFF else 1


class Lines:
    """Position conversion for one document: columns to the position encoding agreed with the client
    (UTF-16 unless the client offered another; ASCII lines, the usual case, convert for free), and
    lines from the model's to the text's when its blocks are labelled (tdl_core.text.LineMap: a large
    document's). `to_lsp`/`range_to_lsp` take model positions, `from_lsp` gives one; what reads the
    text by line (`index`) takes text lines: `text_position`, `line_text` convert."""

    def __init__(self, text: str, encoding: str = "utf-16", line_map: LineMap | None = None) -> None:
        self.text = text
        self.encoding = encoding
        self.line_map = line_map
        self.ascii = text.isascii()  # then every column is its own UTF-16 (and UTF-8) column
        self._index: LineIndex | None = None

    @property
    def index(self) -> LineIndex:
        """The text's LineIndex, made on first use (converting to the client's columns in an ASCII
        text needs none: a keystroke's publish in a 5 MB document does not make one)."""
        if self._index is None:
            self._index = LineIndex(self.text)
        return self._index

    def _line(self, n: int) -> str:
        return self.index.line_text(n)

    def text_position(self, pos: Position) -> Position:
        """A model position's place in the text."""
        return pos if self.line_map is None else self.line_map.real_position(pos)

    def line_text(self, line: int) -> str:
        """The text of a model line."""
        return self.index.line_text(real_line(self.line_map, line))

    def to_lsp(self, pos: Position) -> lsp.Position:
        col = pos.column
        n = real_line(self.line_map, pos.line)
        if not self.ascii:
            line = self._line(n)
            if not line.isascii() and self.encoding != "utf-32":
                col = sum(_units(ch, self.encoding) for ch in line[:col])
        return lsp.Position(line=n, character=col)

    def range_to_lsp(self, rng: Range) -> lsp.Range:
        return lsp.Range(start=self.to_lsp(rng.start), end=self.to_lsp(rng.end))

    def from_lsp(self, pos: lsp.Position) -> Position:
        line = self._line(pos.line)
        col = pos.character
        if not line.isascii() and self.encoding != "utf-32":
            units, i = 0, 0
            while i < len(line) and units < col:
                units += _units(line[i], self.encoding)
                i += 1
            col = i
        return Position(model_line(self.line_map, pos.line), min(col, len(line)))


def _same_lines(a: LineMap | None, b: LineMap | None) -> bool:
    """Whether two versions' line maps put the model lines at the same text lines."""
    if a is None or b is None:
        return a is b
    return a is b or (a.lines == b.lines and a.labels == b.labels)


def _lint_key(d: Diagnostic) -> tuple:
    return (d.range.start, d.range.end, d.code)


def _merged(diags: list[Diagnostic], extra: list[Diagnostic]) -> list[Diagnostic]:
    """`sorted(diags + extra, key=_lint_key)` for `diags` of one file sorted by position (so by this
    key too): the few `extra` ones, sorted, are inserted after their equals (as the stable sort puts
    them), not 60k diagnostics sorted again."""
    if len(extra) > 64 or not diags or diags[0].file != diags[-1].file:  # (sorted by file first)
        return sorted(diags + extra, key=_lint_key)
    out = list(diags)
    for d in sorted(extra, key=_lint_key):
        out.insert(bisect.bisect_right(out, _lint_key(d), key=_lint_key), d)
    return out


def internal_error_diagnostic(uri: str, error: str) -> Diagnostic:
    """The diagnostic that says a check of this file failed inside tdl-lsp (its other diagnostics may
    be incomplete): shown at the top of the file."""
    return Diagnostic("TDL000", Severity.ERROR, f"tdl-lsp internal error while checking this file: {error} "
                      "(the diagnostics shown may be incomplete; the traceback is in the server log)",
                      uri, Range(Position(0, 0), Position(0, 0)))


_SEVERITY_JSON = {int(v): str(int(v)) for v in lsp.DiagnosticSeverity}
_MESSAGE_JSON: dict[str, str] = {}  # a message's JSON string (a large broken file repeats a few messages)


def diagnostic_json(d: lsp.Diagnostic, unstructure) -> str:
    """`json.dumps(unstructure(d))`: for the usual diagnostic (a range, message, severity, code and
    source; no tags, related places, data or description) written from a template, the fields in
    lsprotocol's order as cattrs writes them (a test compares the two), at a fraction of the cost
    (the first publish of a 5 MB broken file encodes 60k of them); any other through cattrs."""
    if (d.tags is None and d.related_information is None and d.data is None and d.code_description is None
            and type(d.code) is str and type(d.source) is str and d.severity is not None):
        message = _MESSAGE_JSON.get(d.message)
        if message is None:
            message = json.dumps(d.message)
            if len(_MESSAGE_JSON) < 4096:
                _MESSAGE_JSON[d.message] = message
        r = d.range
        st, en = r.start, r.end
        return (f'{{"range": {{"start": {{"line": {st.line}, "character": {st.character}}}, "end": {{"line": '
                f'{en.line}, "character": {en.character}}}}}, "message": {message}, "severity": '
                f'{_SEVERITY_JSON[d.severity]}, "code": {json.dumps(d.code)}, "source": {json.dumps(d.source)}}}')
    return json.dumps(unstructure(d))


class ServerState:
    def __init__(self, labelled_above: int | None = None) -> None:
        """`labelled_above`: LABELLED_ABOVE unless given."""
        from tdl_core import checks

        checks.remember_robot_checks()  # a keystroke re-checks the robots it touched, not every robot
        self._ws = Workspace(labelled_above=LABELLED_ABOVE if labelled_above is None else labelled_above)
        self._pending: dict[str, str] = {}  # editor texts not parsed yet (see `ws`)
        self._action_items: tuple | None = None  # completion items cache (see features._action_items)
        self.open: set[str] = set()  # URIs the editor has open (their text wins over disk)
        self.roots: list[str] = []
        self._lines: dict[str, tuple[int, Lines]] = {}
        self.published: dict[str, tuple] = {}  # uri -> (diagnostics, comparison key, line map, related places) last sent
        self.encoding = "utf-16"
        self.markdown_hover = True  # what the client renders (set from its capabilities)
        self.markdown_completion = True
        self.snippets = True
        self.python_warnings = True  # TDL204 in open documents (off if jedi/pyflakes are missing)
        # uri (or "*": the workspace checks) -> an internal error met while checking it; published as
        # one more diagnostic, so that a crash is never silent (see `internal_error_diagnostic`)
        self.internal_errors: dict[str, str] = {}
        # uri -> {id: (core diagnostic, its LSP form)} of the file's last publish (see `lsp_diagnostic`),
        # and uri -> {id(LSP form): (it, its JSON)} (see `diagnostics_json`)
        self._converted: dict[str, dict[int, tuple[Diagnostic, lsp.Diagnostic]]] = {}
        self._json: dict[str, dict[int, tuple[lsp.Diagnostic, str]]] = {}
        self.max_diagnostics = MAX_DIAGNOSTICS
        self._more: dict[str, tuple[int, Position, int, Diagnostic]] = {}  # uri -> its TDL003 (see `shown`)

    @property
    def ws(self) -> Workspace:
        """The workspace, with every editor text received so far parsed in. An edit only records its
        text (`set_text(..., lazy=True)`); the parse happens on the first use after it, so that a burst
        of keystrokes is parsed once, not once per keystroke."""
        if self._pending:
            pending, self._pending = self._pending, {}
            # Parsing allocates what it keeps: a collection during it frees nothing, and the full ones
            # a growing heap triggers made a 5 MB document superlinear (the publish's settle collects).
            collecting = gc.isenabled()
            gc.disable()
            try:
                for uri, text in pending.items():
                    try:
                        self._ws.set_document(uri, text)
                        self.internal_errors.pop(uri, None)
                    except Exception as e:  # noqa: BLE001 - a bug in the core: say so in the document
                        log.exception("checking %s failed", uri)
                        self.internal_errors[uri] = f"{type(e).__name__}: {e}"
            finally:
                if collecting:
                    gc.enable()
        return self._ws

    def forget_moves(self) -> None:
        """After a publish: what the last edits moved has been taken by every consumer (the checks,
        the index, the Python warnings); the previous versions it held are freed now, with the
        diagnostics sent (tdl_core Workspace.forget_moves)."""
        if not self._pending:
            self._ws.forget_moves()

    # ----- documents
    def text(self, uri: str) -> str:
        doc = self.ws.document(uri)
        return doc.text if doc else ""

    def lines(self, uri: str) -> Lines:
        doc = self.ws.document(uri)
        text = doc.text if doc else ""
        line_map = doc.line_map if doc else None
        cached = self._lines.get(uri)
        if cached is None or cached[0] != id(text) or cached[1].line_map is not line_map:
            cached = (id(text), Lines(text, self.encoding, line_map))
            self._lines[uri] = cached
        return cached[1]

    def set_text(self, uri: str, text: str, lazy: bool = False) -> None:
        if lazy:
            self._pending[uri] = text
        else:
            self._pending.pop(uri, None)
            self.ws.set_document(uri, text)

    def load_from_disk(self, uri: str) -> bool:
        if uri in self.open:
            return False
        self._pending.pop(uri, None)  # a closed document's last editor text: never parsed for nothing
        path = uri_to_path(uri)
        if path is None:
            return False
        text, err = read_text(Path(path))
        if err is not None:
            if os.path.exists(path):  # a closed untitled or deleted document is no news
                log.warning("cannot index %s: %s", path, err.message)
            self.ws.remove_document(uri)
            return True
        self.ws.set_document(uri, text)
        return True

    def remove(self, uri: str) -> None:
        self._pending.pop(uri, None)
        self.open.discard(uri)
        self.ws.remove_document(uri)
        self._lines.pop(uri, None)

    def index_folder(self, folder: str, budget=None, progress=None) -> int:
        """Index the workspace's files under `folder`: those the project file (tdl.toml or
        [tool.tdl]) names, exactly as `tdl check` finds them (tdl_core.project). A `budget`
        (tdl_lsp.indexing.Budget) stops it when the files, bytes or time run out; `progress(done,
        total)` is called as files are read."""
        count = 0
        files, _ = workspace_files(folder)
        for n, path in enumerate(files):  # sorted: definitions and symbols come out the same every run
            if budget is not None and not budget.take(str(path)):
                break
            if progress is not None and n % 100 == 0:
                progress(n, len(files))
            uri = path_to_uri(path)
            if uri not in self.open and self.load_from_disk(uri):
                count += 1
        return count

    def project_changed(self) -> None:
        """A project file (tdl.toml, pyproject.toml) changed: the workspace is what it says now.
        Documents it no longer names are dropped (unless open), those it now names are read."""
        wanted: set[str] = set()
        for root in filter(None, map(uri_to_path, self.roots)):
            wanted.update(path_to_uri(p) for p in workspace_files(root)[0])
        for uri in list(self.ws.files):
            if uri not in wanted and uri not in self.open and uri_to_path(uri) is not None:
                self.remove(uri)
        for uri in sorted(wanted - set(self.ws.files)):
            self.load_from_disk(uri)

    def in_workspace(self, uri: str) -> bool:
        """Whether a file that appeared on disk belongs to the workspace of one of the roots (an
        open document always does)."""
        path = uri_to_path(uri)
        if uri in self.open or path is None or not self.roots:
            return True
        return any(in_workspace(root, path) for root in filter(None, map(uri_to_path, self.roots)))

    def forget_folder(self, folder: str) -> None:
        """Drop the documents under a folder that left the workspace, unless an editor has them open
        or another workspace folder still holds them."""
        prefix = os.path.join(os.path.abspath(folder), "")
        others = [os.path.join(os.path.abspath(p), "") for p in map(uri_to_path, self.roots) if p]
        for uri in list(self._ws.files) + list(self._pending):
            path = uri_to_path(uri)
            if path is None or uri in self.open or not path.startswith(prefix):
                continue
            if any(path.startswith(o) for o in others):
                continue
            self.remove(uri)

    # ----- diagnostics
    def lsp_diagnostic(self, d: Diagnostic, lines: Lines, reuse: tuple[dict, dict] | None = None) -> lsp.Diagnostic:
        """`d` for the client. Without related places, in an ASCII text, the result depends on `d` alone:
        with `reuse` (the publishes: the file's conversions of its last publish, and the dict of this
        one's) it is kept for the same Diagnostic object (the parser and the checks hand out the same
        objects for what an edit did not touch), so that a keystroke in a file with 60k diagnostics
        converts the few that changed, not all of them."""
        if reuse is not None and lines.ascii and not d.related:
            last, now = reuse
            hit = last.get(id(d))
            if hit is not None and hit[0] is d:
                now[id(d)] = hit
                return hit[1]
            out = self._lsp_diagnostic(d, lines)
            now[id(d)] = (d, out)
            return out
        return self._lsp_diagnostic(d, lines)

    def diagnostics_json(self, uri: str, diags: list[lsp.Diagnostic], unstructure) -> list[str]:
        """The JSON text of each of `diags` (as `json.dumps(unstructure(d))`), kept for the file's next
        publish: a keystroke in a file with 60k diagnostics encodes the few it changed (`lsp_diagnostic`
        hands out the same objects for the others). The pieces of the objects both lists start and end
        with are the last publish's, sliced (no per-diagnostic work for them)."""
        last = self._json.get(uri)
        if last is None:
            old, pieces, i, j = [], [], 0, 0
        else:
            old, pieces = last
            i, j = shared_ends(old, diags)
        known = {id(d): (d, text) for d, text in zip(old[i:len(old) - j], pieces[i:len(pieces) - j])}
        mid = []
        for d in diags[i:len(diags) - j]:
            hit = known.get(id(d))
            mid.append(hit[1] if hit is not None and hit[0] is d else diagnostic_json(d, unstructure))
        out = pieces[:i] + mid + pieces[len(pieces) - j:]
        self._json[uri] = (list(diags), out)
        return out

    def _converted_list(self, uri: str, diags: list[Diagnostic]) -> list[lsp.Diagnostic]:
        """`[lsp_diagnostic(d, lines, reuse) for d in diags]` with the file's last publish's
        conversions: in an ASCII text (then, without related places, a diagnostic's LSP form depends
        on it alone) the LSP objects of the diagnostics both lists start and end with are the last
        ones, sliced; those between are looked up by identity or converted; those with related
        places (their other files may have changed) are converted again wherever they are. What this
        publish converts is what the file's next one may reuse."""
        lines = self.lines(uri)
        last = self._converted.get(uri)
        if last is not None and (last[3] is None) != (lines.line_map is None):
            last = None  # labelled then, not now (or the other way round): the same objects at other lines
        if lines.line_map is not None and lines.ascii:
            return self._converted_labelled(uri, diags, lines, last)
        if last is None or not lines.ascii:
            reuse = ({}, {})
            out = [self.lsp_diagnostic(d, lines, reuse) for d in diags]
            if lines.ascii:
                self._converted[uri] = (list(diags), out, [k for k, d in enumerate(diags) if d.related], None)
            else:
                self._converted.pop(uri, None)
            return out
        old, converted, unstable, _ = last
        i, j = shared_ends(old, diags)
        n, m = len(old), len(diags)
        known = {id(d): (d, c) for d, c in zip(old[i:n - j], converted[i:n - j]) if not d.related}
        mid = []
        for d in diags[i:m - j]:
            hit = known.get(id(d))
            mid.append(hit[1] if hit is not None and hit[0] is d else self._lsp_diagnostic(d, lines))
        out = converted[:i] + mid + converted[n - j:]
        again = [k for k in unstable if k < i] + [k + m - n for k in unstable if k >= n - j]
        for k in again:
            out[k] = self._lsp_diagnostic(diags[k], lines)
        again.extend(i + k for k, d in enumerate(diags[i:m - j]) if d.related)
        self._converted[uri] = (list(diags), out, sorted(again), None)
        return out

    def _converted_labelled(self, uri: str, diags: list[Diagnostic], lines: Lines, last) -> list[lsp.Diagnostic]:
        """`_converted_list` of a document with labelled blocks: there the same Diagnostic object is
        at other text lines once a line break above it moved its block (tdl_core.text.LineMap), so a
        conversion is reused only while the diagnostic's lines are where they were."""
        real = lines.line_map.real
        known = {} if last is None else {id(d): (d, c) for d, c in zip(last[0], last[1]) if not d.related}
        out = []
        for d in diags:
            hit = known.get(id(d))
            if hit is not None and hit[0] is d:
                r = hit[1].range
                if r.start.line == real(d.range.start.line) and r.end.line == real(d.range.end.line):
                    out.append(hit[1])
                    continue
            out.append(self._lsp_diagnostic(d, lines))
        self._converted[uri] = (list(diags), out, [k for k, d in enumerate(diags) if d.related], lines.line_map)
        return out

    def _lsp_diagnostic(self, d: Diagnostic, lines: Lines) -> lsp.Diagnostic:
        related = None
        if d.related:
            related = [lsp.DiagnosticRelatedInformation(
                location=lsp.Location(uri=r.file, range=self.lines(r.file).range_to_lsp(r.range)),
                message=r.message) for r in d.related]
        tags = [lsp.DiagnosticTag.Unnecessary] if d.code == "TDL301" else None
        return lsp.Diagnostic(range=lines.range_to_lsp(d.range), message=d.message,
                              severity=SEVERITY[d.severity], code=d.code, source="tdl",
                              related_information=related, data=d.data, tags=tags)

    def shown(self, uri: str, diags: list[Diagnostic]) -> list[Diagnostic]:
        """What the client is sent of a file's diagnostics (sorted by position): all of them, or the
        first `max_diagnostics` and a TDL003 at the place of the first one left out, saying how many
        more there are. The TDL003 is the same object while its text and place are (the publishes
        reuse what they converted by identity)."""
        limit = self.max_diagnostics
        if limit <= 0 or len(diags) <= limit:
            self._more.pop(uri, None)
            return diags
        more, at = len(diags) - limit, diags[limit].range.start
        hit = self._more.get(uri)
        if hit is None or hit[0] != more or hit[1] != at or hit[2] != limit:
            note = Diagnostic("TDL003", Severity.INFORMATION,
                              f"{more:,} more diagnostics from here on are not shown (the editor is sent at most "
                              f"{limit:,} per file); `tdl check` lists them all", uri, Range(at, at))
            hit = self._more[uri] = (more, at, limit, note)
        return diags[:limit] + [hit[3]]

    def shown_diagnostics(self, uri: str) -> list[Diagnostic]:
        """`shown(file_diagnostics(uri))`, plus the internal error diagnostic when a check failed."""
        try:
            diags = self.shown(uri, self.file_diagnostics(uri))
        except Exception as e:  # noqa: BLE001
            log.exception("the checks of %s failed", uri)
            self.internal_errors["*"] = f"{type(e).__name__}: {e}"
            diags = self.shown(uri, self.ws.document_diagnostics(uri))
        return self._with_internal_error(uri, diags)

    def _with_internal_error(self, uri: str, diags: list[Diagnostic]) -> list[Diagnostic]:
        """`diags`, plus the diagnostic that names an internal error met while checking the file."""
        error = self.internal_errors.get(uri) or self.internal_errors.get("*")
        return diags + [internal_error_diagnostic(uri, error)] if error else diags

    def diagnostics_for(self, uri: str) -> list[lsp.Diagnostic]:
        lines = self.lines(uri)
        diags = self.shown_diagnostics(uri)
        return [self.lsp_diagnostic(d, lines) for d in diags]

    def file_diagnostics(self, uri: str, core: list[Diagnostic] | None = None) -> list[Diagnostic]:
        """The core's diagnostics of a file, plus, for a document open in the editor, the Python
        warnings of its code blocks (TDL204, tdl_lsp.python_code: pyflakes on the virtual modules)."""
        diags = self.ws.diagnostics(uri).get(uri, []) if core is None else core
        if uri in self.open and self.python_warnings:
            from . import python_code

            moved = self.ws.moves(uri)
            extra = python_code.lint_document(self.ws.document(uri), moved[0] if moved else None)
            if extra:
                diags = _merged(diags, extra)
        return diags

    def lint_more(self) -> bool:
        """A round of the open documents' pending Python warnings: whether any of them changed (else
        no file's diagnostics did, and there is nothing to publish)."""
        from . import python_code

        changed = False
        for uri in sorted(self.open):
            if self.python_warnings and python_code.lint_pending([uri]):
                changed |= python_code.lint_more(self.ws.document(uri))
        return changed

    def _all_diagnostics(self) -> dict[str, list[Diagnostic]]:
        """Every file's diagnostics; if the workspace checks fail, each file's own (per-document)
        ones, and the failure is recorded for every file. A document whose check failed is listed
        too, with what is known of it."""
        ws = self.ws
        try:
            result = ws.diagnostics()
            self.internal_errors.pop("*", None)
        except Exception as e:  # noqa: BLE001
            log.exception("the workspace checks failed")
            self.internal_errors["*"] = f"{type(e).__name__}: {e}"
            result = {f: ws.document_diagnostics(f) for f in ws.files}
        for uri in self.internal_errors:
            if uri != "*" and uri not in result:
                result[uri] = []
        return result

    def changed_diagnostics(self, force=()) -> dict[str, list[lsp.Diagnostic]]:
        """Diagnostics of every file whose set differs from what was last published, and of the
        files in `force` in any case."""
        # As for the parse (see `ws`): the checks and conversions allocate what the publish keeps, and
        # with the model of a 5 MB document not frozen yet (its first publish), the collections they
        # trigger traverse all of it (valid 5 MB document: 2.9 s, not 0.6). The publish's settle collects.
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._changed_diagnostics(force)
        finally:
            if collecting:
                gc.enable()

    def _related_places(self, diags: list[Diagnostic]) -> tuple:
        """(index, related places at their text positions) of each diagnostic with related places."""
        out = []
        for k, d in enumerate(diags):
            if d.related:
                places = []
                for r in d.related:
                    at = self.lines(r.file).text_position
                    places.append((r.file, at(r.range.start), at(r.range.end), r.message))
                out.append((k, tuple(places)))
        return tuple(out)

    def _changed_diagnostics(self, force) -> dict[str, list[lsp.Diagnostic]]:
        out = {}
        all_diags = self._all_diagnostics()
        for uri, diags in all_diags.items():
            diags = self._with_internal_error(uri, self.shown(uri, self.file_diagnostics(uri, diags)))
            last = self.published.get(uri)  # (the diagnostics, their comparison key, line map) last published
            doc = self._ws.document(uri)
            line_map = doc.line_map if doc is not None else None
            if last is not None and not _same_lines(last[2], line_map):  # (the same objects at other lines)
                last = None
            if last is not None:
                # A keystroke keeps most diagnostic objects, at both ends: their key entries are the last ones.
                i, j = shared_ends(last[0], diags)
                mid = [(d.code, d.message, d.range, d.severity) for d in diags[i:len(diags) - j]]
                n = len(last[1])
                key = last[1][:i] + mid + last[1][n - j:]
                same = len(last[0]) == len(diags) and last[1][i:n - j] == mid
            else:
                key = [(d.code, d.message, d.range, d.severity) for d in diags]
                same = False
            # Related places are in other files, whose lines may have moved while this file's
            # diagnostics stayed the same objects: compared where they are in their texts.
            related = self._related_places(diags)
            if last is not None and related != last[3]:
                same = False
            if not same or uri in force:
                out[uri] = self._converted_list(uri, diags)
            self.published[uri] = (diags, key, line_map, related)
        for uri in list(self.published):
            if uri not in all_diags:
                del self.published[uri]
                self._more.pop(uri, None)
                self._converted.pop(uri, None)
                self._json.pop(uri, None)
                out[uri] = []
        return out
