"""`tdl-lsp`: the TDL language server (pygls), stdio by default, `--tcp` or `--ws` on request.

A thin layer: it keeps tdl_core's Workspace in step with the editor and the disk, and maps core
results to LSP. Every feature handler is guarded: a failure is logged and answered with an empty
result, never a crash.
"""

from __future__ import annotations

import argparse
import asyncio
import functools
import gc
import inspect
import json
import logging
import os
import sys
import threading
import time

from lsprotocol import types as lsp
from pygls.lsp.server import LanguageServer

from . import features, framing, indexing, python_code
from .state import LABELLED_ABOVE, MAX_DIAGNOSTICS, ServerState, uri_to_path
from .text_sync import use_fast_documents

log = logging.getLogger("tdl_lsp")

# The publish after an edit waits this long: enough for the changes already queued behind it to be
# read first (a burst of keystrokes is then parsed and checked once), short enough to stay inside the
# keystroke → diagnostics budget. Edits are parsed lazily (ServerState.ws), so no parse waits for it.
DEBOUNCE_S = 0.004
# Garbage collection: the model of a large workspace is a few hundred thousand long-lived objects, and
# every full (generation 2) collection traverses all of them (~100 ms on 20k lines): a keystroke that
# triggers one misses its budget. So whatever survives a publish (the new model, index, check results)
# is frozen out of the collector (gc.freeze: cheap), and only objects made by the next edit are ever
# traversed. Acyclic garbage is freed by reference counting as usual; whatever cyclic garbage an edit
# made is collected right before the freeze by a collection that traverses only what is not frozen
# yet, i.e. what the edit made (`settle`, which also drops what pygls would keep of each keystroke):
# frozen, it would stay until the next full collection, and the server would grow while the user
# types. What becomes cyclic garbage only after being frozen is next to nothing (60 objects over 800
# mixed edits, tests/lsp/test_memory.py), while a full collection traverses every object of the server
# (40-90 ms of CPU on the 22.8k-line workspace, 175 ms once jedi is loaded, under load) and a keystroke
# typed while it runs waits for its end: so it is run only when there is garbage worth it, when the
# server has been idle for IDLE_GC_S, at most every FULL_GC_S: after `settle` froze what a large
# document's parse made without collecting it (SETTLE_COLLECT_MAX), or once FULL_GC_EDITS publishes
# were settled since the last one. (Telling frozen garbage from growth would take a walk over every
# frozen object: gc.get_freeze_count alone costs 25 ms on 300k objects.)
IDLE_GC_S = 2.0
# jedi (Python completion in code blocks) takes about a second to load: it is loaded in a thread the
# first time the server is idle (IDLE_GC_S without an edit) with robots indexed, so that neither
# start-up nor typing competes with it (a code-block request before that loads it itself).
FULL_GC_S = 30.0
FULL_GC_EDITS = 10_000
# The next round of a large document's Python warnings (python_code.LINT_BUDGET_S) after a publish.
LINT_AGAIN_S = 0.05
# `settle` freezes without collecting when more objects than this were made since the last freeze
# (a parse of a large document, or the moved robots of an Enter in one: ~150k, long-lived, whose
# collection took 100-240 ms that the next keystroke waited for; a keystroke's publish makes a few
# thousand).
SETTLE_COLLECT_MAX = 100_000


def young_objects() -> int:
    """How many objects the collector tracks outside the frozen ones: what was made since the last
    freeze. gc.get_count() alone counts allocations net of deallocations: after an Enter in a 5 MB
    document, the 1.7M objects of the moved blocks made and as many frozen ones freed read as a few
    hundred, and settle collected them all (1.2-1.9 s). Listing them is cheap next to collecting
    (C, ~20 ns an object)."""
    count = gc.get_count()[0]
    if count > SETTLE_COLLECT_MAX:
        return count
    return len(gc.get_objects())


class TdlServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__("tdl-lsp", "0.1.0", text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental)
        self.state = ServerState()
        self.pull = False  # the client asks for diagnostics itself (textDocument/diagnostic)
        self._pending: asyncio.TimerHandle | None = None
        self._debounced = False  # the pending publish is an edit's (DEBOUNCE_S), not a lint round's
        self._lint_round = False  # the pending publish is only a lint round's
        self._dirty_versions: dict[str, int | None] = {}
        self.shutdown_received = False
        self._idle: asyncio.TimerHandle | None = None
        self._last_full_gc = time.monotonic()
        self._settled = 0  # publishes settled since the last full collection
        self._frozen_uncollected = False  # something was frozen without a collection since (`settle`)
        self._warmed = False  # python_code.warm_up started
        self.warm = False  # and finished
        self.exit_code = 0  # 1 after an `exit` that no `shutdown` preceded; 0 too when stdin just closes

    # ----- diagnostics
    def schedule(self, uri: str | None = None, version: int | None = None, delay: float = DEBOUNCE_S,
                 lint_round: bool = False) -> None:
        if uri is not None:
            self._dirty_versions[uri] = version
        loop = asyncio.get_event_loop()
        if self._pending is not None:
            self._pending.cancel()
        self._pending = loop.call_later(delay, self.publish)
        self._debounced = delay == DEBOUNCE_S
        self._lint_round = lint_round  # only a round of pending Python warnings (see `_lint_again`)
        if self._idle is not None:
            self._idle.cancel()
        self._idle = loop.call_later(IDLE_GC_S, self.idle_gc)

    def input_drained(self) -> None:
        """Called by the message loop (tdl_lsp.framing.serve) when no further message has been read
        ahead: an edit's publish need not wait out the debounce, which is there to coalesce the
        messages of a burst that are already in the buffer (those are read first, then this)."""
        if self._pending is not None and self._debounced:
            self._pending.cancel()
            self.publish()

    def idle_gc(self) -> None:
        self._idle = None
        if not self._warmed and self.state.ws.robots():  # idle, and robots with code to complete in
            self._warmed = True  # load jedi (about a second) off the request path, once
            threading.Thread(target=self._warm_up, args=(asyncio.get_event_loop(),), name="tdl-python-warm-up",
                             daemon=True).start()
        if time.monotonic() - self._last_full_gc > FULL_GC_S and self.full_gc_due():
            gc.unfreeze()
            gc.collect()
            gc.freeze()
            self._last_full_gc = time.monotonic()
            self._settled, self._frozen_uncollected = 0, False

    def full_gc_due(self) -> bool:
        """Whether frozen objects may hold cyclic garbage worth a full collection (see FULL_GC_EDITS)."""
        return self._frozen_uncollected or self._settled >= FULL_GC_EDITS

    def publish(self) -> None:
        # The collector stays paused until `settle` has collected and frozen what the publish made
        # (the parse, checks and messages of the edits since the last one): enabled before that, the
        # first allocation sets off an automatic collection of all of it (after a 5 MB document's
        # first parse, millions of objects: ~0.7 s; after a keystroke in it, ~50 ms), and settle then
        # finds the count it reads reset and collects again (~1.3 s the first time).
        collecting = gc.isenabled()
        gc.disable()
        try:
            self._publish()
        finally:
            if collecting:
                gc.enable()

    def _publish(self) -> None:
        self._pending = None
        lint_round, self._lint_round = self._lint_round, False
        try:
            dirty, self._dirty_versions = self._dirty_versions, {}
            if lint_round and not dirty and not self.state.lint_more():
                # Nothing changed since the last publish but the warnings still pending, and this
                # round found none: no file's diagnostics differ (a round of a 5 MB document's 60k
                # diagnostics costs 0.5 s otherwise, and keystrokes wait behind it).
                self.settle()
                self._lint_again()
                return
            if self.pull:
                if self._refresh_supported():
                    self.workspace_diagnostic_refresh(None)
                self.settle()
                self._lint_again()
                return
            # The documents just edited are always published (with their version), even when their
            # diagnostics did not change: the client learns they are current for that version, and
            # the columns of an unchanged diagnostic may still have moved in UTF-16 units.
            collecting = gc.isenabled()
            gc.disable()  # (as in changed_diagnostics: what the messages are made of lives on; settle collects)
            try:
                for uri, diags in self.state.changed_diagnostics(force=dirty.keys()).items():
                    self.publish_diagnostics(uri, diags, dirty.get(uri))
            finally:
                if collecting:
                    gc.enable()
        except Exception:  # noqa: BLE001 - a failing publish must not take the server down
            log.exception("publishing diagnostics failed")
        # The previous versions the edits' moves held are freed now, the diagnostics sent (~30 ms
        # for 5 MB valid; kept until the server is idle, a burst of Enters in the errors document
        # held 1.4 GB).
        self.state.forget_moves()
        self.settle()
        self._lint_again()

    def publish_diagnostics(self, uri: str, diags: list[lsp.Diagnostic], version: int | None) -> None:
        """`text_document_publish_diagnostics`, the same message, with each diagnostic's JSON kept for
        the next publish (ServerState.diagnostics_json): pygls would unstructure and encode all 60k
        diagnostics of a large broken file on every keystroke (about 0.5 s)."""
        protocol = self.protocol
        writer = protocol.writer
        if writer is None:
            self.text_document_publish_diagnostics(
                lsp.PublishDiagnosticsParams(uri=uri, diagnostics=diags, version=version))
            return
        unstructure = protocol._converter.unstructure
        envelope = json.dumps(unstructure(lsp.PublishDiagnosticsNotification(
            params=lsp.PublishDiagnosticsParams(uri=uri, diagnostics=[], version=version))))
        # (a string value's quotes are escaped: the first such text is the member itself)
        body = envelope.replace('"diagnostics": []', '"diagnostics": ['
                                + ", ".join(self.state.diagnostics_json(uri, diags, unstructure)) + "]", 1)
        data = body.encode(protocol.CHARSET)
        if protocol._include_headers:  # (what pygls's JsonRPCProtocol._send_data writes)
            data = (f"Content-Length: {len(data)}\r\n"
                    f"Content-Type: {protocol.CONTENT_TYPE}; charset={protocol.CHARSET}\r\n\r\n").encode() + data
        res = writer.write(data)
        if inspect.isawaitable(res):
            asyncio.ensure_future(res)

    def _lint_again(self) -> None:
        if self._pending is None and python_code.lint_pending(self.state.open):
            # A large document's Python warnings are linted a budget at a time: publish again soon.
            self.schedule(delay=LINT_AGAIN_S, lint_round=True)

    def _warm_up(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        try:
            python_code.warm_up()
        finally:
            if loop is not None:
                try:
                    loop.call_soon_threadsafe(self._freeze_warm_up)
                except RuntimeError:  # the loop is closed: the server is ending
                    pass
            self.warm = True  # (tdl/memory reports it: what jedi loads is not growth)

    def code_request(self, fn, *args):
        """`fn(*args)`, a request inside a code block (tdl_lsp.python_code: jedi). One that comes before
        the warm-up thread loads jedi (the server not idle yet) loads it itself: what it loaded is
        frozen as the warm-up's is (`_freeze_warm_up`)."""
        loaded = "jedi" in sys.modules
        try:
            return fn(*args)
        finally:
            if not loaded and "jedi" in sys.modules:
                self._freeze_warm_up()

    def _freeze_warm_up(self) -> None:
        """What the warm-up thread (or the first code request: `code_request`) loaded (jedi, parso's
        grammar, the builtins' and the stub's inference: ~130k long-lived objects, ~700 of them garbage)
        is frozen as it is: collected, it would cost the settle of the next keystroke 30-50 ms of
        traversal (no reason for a full collection either: `full_gc_due`)."""
        gc.freeze()

    def settle(self) -> None:
        """After a publish: free the cyclic garbage made since the last freeze, then freeze what
        survived (it is long-lived: the new model, index and check results). The collection skips
        frozen objects, so it costs what the edit allocated, not what the workspace holds."""
        # pygls 2 keeps the future of every notification whose handler is a generator (its own
        # didOpen/didChange/didClose wrappers are) in _request_futures under a fresh id and never
        # removes it: one Future, Condition, RLock and their lists per keystroke, for ever. A done
        # future left there is such an orphan (a request's is removed when it completes).
        futures = getattr(self.protocol, "_request_futures", None)
        if isinstance(futures, dict):
            for key in [k for k, f in futures.items() if getattr(f, "done", lambda: False)()]:
                del futures[key]
        if young_objects() > SETTLE_COLLECT_MAX:
            # What was made since the last freeze is a large document's whole model (its first parse:
            # millions of objects, allocated with the collector paused). Collecting them would traverse
            # every one (about 2 s for 5 MB) while the user's first keystroke waits; they are long-lived,
            # so they are frozen as they are, and the little cyclic garbage among them is left to the
            # next full collection when idle (`idle_gc`).
            gc.freeze()
            self._frozen_uncollected = True
            return
        gc.collect()
        gc.freeze()
        self._settled += 1

    def _refresh_supported(self) -> bool:
        caps = self.client_capabilities.workspace
        return bool(caps and caps.diagnostics and caps.diagnostics.refresh_support)


server = TdlServer()


def guarded(default):
    """Log any exception of a feature and answer `default` instead."""

    def wrap(fn):
        @functools.wraps(fn)
        def inner(ls, params):
            try:
                return fn(ls, params)
            except Exception:  # noqa: BLE001
                log.exception("%s failed", fn.__name__)
                return default() if callable(default) else default
        return inner
    return wrap


def _pos(ls: TdlServer, uri: str, position: lsp.Position):
    return ls.state.lines(uri).from_lsp(position)


# ----------------------------------------------------------------------------- lifecycle


@server.feature(lsp.INITIALIZE)
def initialize(ls: TdlServer, params: lsp.InitializeParams) -> None:
    caps = params.capabilities.text_document
    ls.pull = bool(caps and caps.diagnostic is not None)
    markdown = lsp.MarkupKind.Markdown
    hover_formats = caps.hover.content_format if caps and caps.hover else None
    ls.state.markdown_hover = markdown in (hover_formats or ())
    item = caps.completion.completion_item if caps and caps.completion else None
    ls.state.markdown_completion = markdown in ((item.documentation_format if item else None) or ())
    ls.state.snippets = bool(item and item.snippet_support)
    roots = [f.uri for f in params.workspace_folders or []]
    if not roots and params.root_uri:
        roots = [params.root_uri]
    ls.state.roots = roots
    options = params.initialization_options
    limit = options.get("maxDiagnostics") if isinstance(options, dict) else None
    if isinstance(limit, int) and not isinstance(limit, bool) and limit >= 0:
        ls.state.max_diagnostics = limit
    elif limit is not None:
        _warn(ls, f"initializationOptions.maxDiagnostics must be a whole number >= 0 (0: no limit), not {limit!r}; "
                  f"using {ls.state.max_diagnostics}")
    use_fast_documents(ls.workspace)  # a keystroke in a 5 MB document is applied in place (tdl_lsp.text_sync)


@server.feature("tdl/memory")
def memory(ls: TdlServer, params) -> dict:
    """Internal (tests/lsp/test_memory.py, bench/bench_lsp.py): what the collector holds, tracked and
    frozen, and the resident size; with `{"collect": true}`, first how much a full collection finds
    unreachable (cyclic garbage that got frozen), then the same figures after it."""
    collect = params.get("collect") if isinstance(params, dict) else getattr(params, "collect", False)
    garbage = None
    if collect:
        gc.unfreeze()
        garbage = gc.collect()
        gc.freeze()
    types = None
    if (params.get("types") if isinstance(params, dict) else getattr(params, "types", False)):
        gc.unfreeze()
        counts: dict[str, int] = {}
        for o in gc.get_objects():
            name = type(o).__qualname__
            counts[name] = counts.get(name, 0) + 1
        types = sorted(counts.items(), key=lambda kv: -kv[1])[:40]
        gc.freeze()
    rss_kb = None
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            rss_kb = int(f.read().split()[1]) * (os.sysconf("SC_PAGE_SIZE") // 1024)
    except (OSError, ValueError, IndexError, AttributeError):
        pass
    return {"tracked": len(gc.get_objects()), "frozen": gc.get_freeze_count(), "garbage": garbage,
            "rss_kb": rss_kb, "warm": ls.warm, "types": types}


@server.feature(lsp.SHUTDOWN)
def shutdown(ls: TdlServer, params: None) -> None:
    ls.shutdown_received = True


@server.feature(lsp.EXIT)
def exit_(ls: TdlServer, params: None) -> None:
    # pygls computes this code too, but its SystemExit is swallowed by start_io: main() returns it.
    ls.exit_code = 0 if ls.shutdown_received else 1


def _encoding(ls: TdlServer) -> str:
    enc = ls.workspace.position_encoding if ls.protocol.workspace is not None else None
    return str(getattr(enc, "value", enc) or "utf-16")


def _warn(ls: TdlServer, message: str) -> None:
    log.warning("%s", message)
    ls.window_show_message(lsp.ShowMessageParams(type=lsp.MessageType.Warning, message=message))


def _progress(ls: TdlServer):
    """A `progress(done, total)` reporting `$/progress` for indexing (None when the client does not
    support work-done progress); `progress(None, None)` ends it."""
    window = ls.client_capabilities.window
    if not (window and window.work_done_progress):
        return None
    token = "tdl-index"
    try:
        ls.work_done_progress.create(token)
        ls.work_done_progress.begin(token, lsp.WorkDoneProgressBegin(title="Indexing .tdl files", percentage=0))
    except Exception:  # noqa: BLE001 - progress is a courtesy
        log.exception("work done progress unavailable")
        return None

    def report(done, total) -> None:
        try:
            if done is None:
                ls.work_done_progress.end(token, lsp.WorkDoneProgressEnd(message="indexed"))
            else:
                ls.work_done_progress.report(token, lsp.WorkDoneProgressReport(
                    message=f"{done}/{total}", percentage=int(100 * done / max(total, 1))))
        except Exception:  # noqa: BLE001
            log.exception("work done progress failed")
    return report


@server.feature(lsp.INITIALIZED)
def initialized(ls: TdlServer, params: lsp.InitializedParams) -> None:
    ls.state.encoding = _encoding(ls)
    t0 = time.perf_counter()
    count = 0
    budget = indexing.Budget()
    progress = _progress(ls)
    # Indexing allocates what it keeps: collections during it (several full ones as the heap grows)
    # would free nothing. (Were an exception to skip the enable below, each publish still collects.)
    gc.disable()
    for root in ls.state.roots:
        path = uri_to_path(root)
        if not path:
            continue
        refused = indexing.too_broad(path)
        if refused:
            _warn(ls, f"tdl-lsp: not indexing {path}: {refused}; open the folder of a TDL project instead "
                      "(open files are still checked)")
            continue
        count += ls.state.index_folder(path, budget, progress)
        if budget.exceeded:
            _warn(ls, f"tdl-lsp: indexing stopped after {count} file(s): {budget.exceeded}; files not "
                      "indexed are checked when opened")
            break
    if progress is not None:
        progress(None, None)
    log.info("indexed %d .tdl files in %.3f s", count, time.perf_counter() - t0)
    gc.freeze()  # the indexed model is long-lived: keep it out of every later collection
    gc.enable()
    ls.window_log_message(lsp.LogMessageParams(type=lsp.MessageType.Info,
                                               message=f"tdl-lsp: indexed {count} .tdl file(s)"))
    ws_caps = ls.client_capabilities.workspace
    if ws_caps and ws_caps.did_change_watched_files and ws_caps.did_change_watched_files.dynamic_registration:
        ls.client_register_capability(lsp.RegistrationParams(registrations=[lsp.Registration(
            id="tdl-watch", method=lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES,
            register_options=lsp.DidChangeWatchedFilesRegistrationOptions(
                watchers=[lsp.FileSystemWatcher(glob_pattern=g)
                          for g in ("**/*.tdl", "**/tdl.toml", "**/pyproject.toml")]))]))
    ls.schedule(delay=0)


# ----------------------------------------------------------------------------- documents


@server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
def did_open(ls: TdlServer, params: lsp.DidOpenTextDocumentParams) -> None:
    uri = params.text_document.uri
    ls.state.open.add(uri)
    ls.state.set_text(uri, params.text_document.text, lazy=True)
    ls.schedule(uri, params.text_document.version, delay=0)


@server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
def did_change(ls: TdlServer, params: lsp.DidChangeTextDocumentParams) -> None:
    uri = params.text_document.uri
    doc = ls.workspace.get_text_document(uri)  # pygls has applied the incremental changes
    ls.state.set_text(uri, doc.source, lazy=True)  # parsed when next needed: by the publish, or a request
    ls.schedule(uri, params.text_document.version)


@server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
def did_close(ls: TdlServer, params: lsp.DidCloseTextDocumentParams) -> None:
    uri = params.text_document.uri
    ls.state.open.discard(uri)
    # not on disk (any more), or outside the workspace the project file defines: forget it
    if not ls.state.in_workspace(uri) or not ls.state.load_from_disk(uri):
        ls.state.remove(uri)
    ls.schedule(uri)


@server.feature(lsp.WORKSPACE_DID_CHANGE_WATCHED_FILES)
def did_change_watched(ls: TdlServer, params: lsp.DidChangeWatchedFilesParams) -> None:
    if any(c.uri.endswith(("/tdl.toml", "/pyproject.toml")) for c in params.changes):
        ls.state.project_changed()  # the workspace is what the project file says now, as for tdl check
    for change in params.changes:
        if not change.uri.endswith(".tdl"):
            continue
        if change.type == lsp.FileChangeType.Deleted:
            if change.uri not in ls.state.open:
                ls.state.remove(change.uri)
        elif ls.state.in_workspace(change.uri):
            ls.state.load_from_disk(change.uri)
    ls.schedule()


@server.feature(lsp.WORKSPACE_DID_CHANGE_WORKSPACE_FOLDERS)
def did_change_folders(ls: TdlServer, params: lsp.DidChangeWorkspaceFoldersParams) -> None:
    for folder in params.event.removed or []:
        if folder.uri in ls.state.roots:
            ls.state.roots.remove(folder.uri)
        path = uri_to_path(folder.uri)
        if path:
            ls.state.forget_folder(path)
    for folder in params.event.added or []:
        if folder.uri not in ls.state.roots:
            ls.state.roots.append(folder.uri)
        path = uri_to_path(folder.uri)
        if path:
            ls.state.index_folder(path)
    ls.schedule()


FILE_FILTER = lsp.FileOperationRegistrationOptions(filters=[
    lsp.FileOperationFilter(pattern=lsp.FileOperationPattern(glob="**/*.tdl"))])


@server.feature(lsp.WORKSPACE_DID_CREATE_FILES, FILE_FILTER)
def did_create(ls: TdlServer, params: lsp.CreateFilesParams) -> None:
    for f in params.files:
        if ls.state.in_workspace(f.uri):
            ls.state.load_from_disk(f.uri)
    ls.schedule()


@server.feature(lsp.WORKSPACE_DID_DELETE_FILES, FILE_FILTER)
def did_delete(ls: TdlServer, params: lsp.DeleteFilesParams) -> None:
    for f in params.files:
        ls.state.remove(f.uri)
    ls.schedule()


@server.feature(lsp.WORKSPACE_DID_RENAME_FILES, FILE_FILTER)
def did_rename(ls: TdlServer, params: lsp.RenameFilesParams) -> None:
    for f in params.files:
        text = ls.state.text(f.old_uri)
        was_open = f.old_uri in ls.state.open
        ls.state.remove(f.old_uri)
        if f.new_uri.endswith(".tdl"):
            if was_open:
                ls.state.open.add(f.new_uri)
                ls.state.set_text(f.new_uri, text)
            elif ls.state.in_workspace(f.new_uri):
                ls.state.load_from_disk(f.new_uri)
    ls.schedule()


def _result_id(ls: TdlServer, uri: str) -> str:
    """Identifies one file's diagnostics: the workspace version plus the diagnostics' own key, so an
    unchanged file is answered 'unchanged' (and the client keeps what it shows)."""
    at = ls.state.lines(uri).text_position  # (a labelled document's diagnostics move with its text lines)
    key = hash(tuple((d.code, d.message, at(d.range.start), at(d.range.end), d.severity)
                     for d in ls.state.shown_diagnostics(uri)))
    return f"{key & 0xFFFFFFFFFFFF:x}"


@server.feature(lsp.TEXT_DOCUMENT_DIAGNOSTIC,
                lsp.DiagnosticOptions(identifier="tdl", inter_file_dependencies=True, workspace_diagnostics=True))
@guarded(lambda: lsp.RelatedFullDocumentDiagnosticReport(items=[]))
def pull_diagnostics(ls: TdlServer, params: lsp.DocumentDiagnosticParams):
    uri = params.text_document.uri
    result_id = _result_id(ls, uri)
    if params.previous_result_id == result_id:
        return lsp.RelatedUnchangedDocumentDiagnosticReport(result_id=result_id)
    return lsp.RelatedFullDocumentDiagnosticReport(items=ls.state.diagnostics_for(uri), result_id=result_id)


@server.feature(lsp.WORKSPACE_DIAGNOSTIC)
@guarded(lambda: lsp.WorkspaceDiagnosticReport(items=[]))
def workspace_diagnostics(ls: TdlServer, params: lsp.WorkspaceDiagnosticParams):
    """Every indexed file's diagnostics (pull clients show them for files that are not open too)."""
    previous = {p.uri: p.value for p in params.previous_result_ids or []}
    items = []
    for uri in sorted(ls.state.ws.files):
        result_id = _result_id(ls, uri)
        if previous.get(uri) == result_id:
            items.append(lsp.WorkspaceUnchangedDocumentDiagnosticReport(uri=uri, result_id=result_id, version=None))
        else:
            items.append(lsp.WorkspaceFullDocumentDiagnosticReport(
                uri=uri, items=ls.state.diagnostics_for(uri), result_id=result_id, version=None))
    return lsp.WorkspaceDiagnosticReport(items=items)


# ----------------------------------------------------------------------------- features


@server.feature(lsp.TEXT_DOCUMENT_COMPLETION,
                lsp.CompletionOptions(trigger_characters=['"', "(", ",", " ", "."], resolve_provider=False))
@guarded(lambda: lsp.CompletionList(is_incomplete=False, items=[]))
def completion(ls: TdlServer, params: lsp.CompletionParams):
    uri = params.text_document.uri
    pos = _pos(ls, uri, params.position)
    trigger = params.context.trigger_character if params.context else None
    in_code = ls.code_request(python_code.completion, ls.state, uri, pos, trigger)  # in setup:/actions/nodes: jedi
    return in_code if in_code is not None else features.completion(ls.state, uri, pos)


@server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
@guarded(list)
def definition(ls: TdlServer, params: lsp.DefinitionParams):
    uri = params.text_document.uri
    pos = _pos(ls, uri, params.position)
    in_code = ls.code_request(python_code.definition, ls.state, uri, pos)
    return in_code if in_code is not None else features.definition(ls.state, uri, pos)


@server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
@guarded(list)
def references(ls: TdlServer, params: lsp.ReferenceParams):
    uri = params.text_document.uri
    return features.references(ls.state, uri, _pos(ls, uri, params.position), params.context.include_declaration)


@server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_HIGHLIGHT)
@guarded(list)
def document_highlight(ls: TdlServer, params: lsp.DocumentHighlightParams):
    uri = params.text_document.uri
    return features.highlights(ls.state, uri, _pos(ls, uri, params.position))


@server.feature(lsp.TEXT_DOCUMENT_HOVER)
@guarded(None)
def hover(ls: TdlServer, params: lsp.HoverParams):
    uri = params.text_document.uri
    pos = _pos(ls, uri, params.position)
    in_code = ls.code_request(python_code.hover, ls.state, uri, pos)
    return in_code if in_code is not False else features.hover(ls.state, uri, pos)


@server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
@guarded(None)
def prepare_rename(ls: TdlServer, params: lsp.PrepareRenameParams):
    uri = params.text_document.uri
    return features.prepare_rename(ls.state, uri, _pos(ls, uri, params.position))


@server.feature(lsp.TEXT_DOCUMENT_RENAME, lsp.RenameOptions(prepare_provider=True))
def rename(ls: TdlServer, params: lsp.RenameParams):
    uri = params.text_document.uri
    try:
        return features.rename(ls.state, uri, _pos(ls, uri, params.position), params.new_name)
    except ValueError:
        raise  # an invalid new name: pygls answers the request with this error message
    except Exception:  # noqa: BLE001
        log.exception("rename failed")
        return None


@server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
@guarded(list)
def document_symbol(ls: TdlServer, params: lsp.DocumentSymbolParams):
    return features.document_symbols(ls.state, params.text_document.uri)


@server.feature(lsp.WORKSPACE_SYMBOL)
@guarded(list)
def workspace_symbol(ls: TdlServer, params: lsp.WorkspaceSymbolParams):
    return features.workspace_symbols(ls.state, params.query)


@server.feature(lsp.TEXT_DOCUMENT_FOLDING_RANGE)
@guarded(list)
def folding_range(ls: TdlServer, params: lsp.FoldingRangeParams):
    return features.folding_ranges(ls.state, params.text_document.uri)


@server.feature(lsp.TEXT_DOCUMENT_SEMANTIC_TOKENS_FULL,
                lsp.SemanticTokensLegend(token_types=features.TOKEN_TYPES, token_modifiers=features.TOKEN_MODIFIERS))
@guarded(lambda: lsp.SemanticTokens(data=[]))
def semantic_tokens(ls: TdlServer, params: lsp.SemanticTokensParams):
    return features.semantic_tokens(ls.state, params.text_document.uri)


@server.feature(lsp.TEXT_DOCUMENT_SIGNATURE_HELP, lsp.SignatureHelpOptions(trigger_characters=["(", ","]))
@guarded(None)
def signature_help(ls: TdlServer, params: lsp.SignatureHelpParams):
    uri = params.text_document.uri
    pos = _pos(ls, uri, params.position)
    in_code = ls.code_request(python_code.signature_help, ls.state, uri, pos)
    return in_code if in_code is not False else features.signature_help(ls.state, uri, pos)


@server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
@guarded(list)
def formatting(ls: TdlServer, params: lsp.DocumentFormattingParams):
    from .formatting import format_document

    return format_document(ls.state, params.text_document.uri, params.options)


@server.feature(lsp.TEXT_DOCUMENT_CODE_ACTION, lsp.CodeActionOptions(code_action_kinds=[lsp.CodeActionKind.QuickFix]))
@guarded(list)
def code_action(ls: TdlServer, params: lsp.CodeActionParams):
    return features.code_actions(ls.state, params.text_document.uri, params.context.diagnostics)


# ----------------------------------------------------------------------------- entry point


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"not a whole number >= 0: {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tdl-lsp", description="TDL language server")
    from tdl_core.parser import enable_grammar_cache

    enable_grammar_cache()  # start-up: the parser tables from the last run (~8 ms, not 50-150 ms)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--stdio", action="store_true", help="talk over stdin/stdout (the default)")
    mode.add_argument("--tcp", action="store_true", help="listen on a TCP port")
    mode.add_argument("--ws", action="store_true", help="listen for a WebSocket connection")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=2087)
    parser.add_argument("--log-file", help="write the server log here (stdout is the protocol channel)")
    parser.add_argument("--log-level", default="INFO")
    parser.add_argument("--max-diagnostics", type=_count, default=MAX_DIAGNOSTICS, metavar="N",
                        help="the most diagnostics sent for one file, and one more saying how many are left out "
                             f"(default {MAX_DIAGNOSTICS}; 0: all of them)")
    parser.add_argument("--labelled-above", type=_count, default=LABELLED_ABOVE, metavar="N",
                        help="documents of more top-level blocks than this are read with labelled blocks, so "
                             f"that a line break in them is as cheap as any keystroke (default {LABELLED_ABOVE})")
    args = parser.parse_args(argv)
    server.state.max_diagnostics = args.max_diagnostics
    server.state.ws.label_blocks_above(args.labelled_above)
    target = {"filename": args.log_file} if args.log_file else {"stream": sys.stderr}
    level = args.log_level.upper()
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", **target)
    if level != "DEBUG":
        # pygls logs every message it sends at INFO: noise on stderr, and costly on every keystroke.
        logging.getLogger("pygls").setLevel(logging.WARNING)
    # stdio and TCP use tdl_lsp.framing's message loop: every request answered (InvalidParams with the
    # reason included), a malformed frame ends the server with one line and EXIT_FRAMING.
    if args.tcp:
        framing.start_tcp(server, args.host, args.port)
    elif args.ws:
        server.start_ws(args.host, args.port)
    else:
        framing.start_io(server)
    return server.exit_code


if __name__ == "__main__":
    sys.exit(main())
