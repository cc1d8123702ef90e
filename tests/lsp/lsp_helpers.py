"""Helpers for the end-to-end language server tests (imported by conftest.py and the test modules).

`start(root, ...)` starts `python -m tdl_lsp.server` over stdio with pytest-lsp's LanguageClient and
initializes it with `root` as the workspace folder and the client capabilities asked for (push or
pull diagnostics, position encodings, Markdown, snippets). The `Session` it returns wraps the client
with the few helpers the tests need: positions of a needle in a file (computed here, client-side, in
the negotiated encoding), document sync, and waiting for diagnostics.
"""

from __future__ import annotations

import asyncio
import shutil
import sys
import time
from pathlib import Path

from lsprotocol import types as lsp
from pytest_lsp import ClientServerConfig, LanguageClient
from pytest_lsp.client import DEFAULT_CLIENT_FEATURES, register_lsp_features
from pygls.protocol import default_converter

HERE = Path(__file__).parent
FIXTURE_WS = HERE / "fixtures" / "ws"
SERVER_CMD = [sys.executable, "-m", "tdl_lsp.server"]
TIMEOUT = 10.0  # generous: the 2-core CI machine may be busy with other tests


def units(text: str, encoding: str) -> int:
    """Length of `text` in the code units of an LSP position encoding (the client's arithmetic)."""
    if encoding == "utf-8":
        return len(text.encode("utf-8"))
    if encoding == "utf-32":
        return len(text)
    return len(text.encode("utf-16-le")) // 2


def make_capabilities(*, pull: bool = False, encodings: list[str] | None = None, watch: bool = True,
                      markdown: bool = True, snippets: bool = True) -> lsp.ClientCapabilities:
    formats = [lsp.MarkupKind.Markdown, lsp.MarkupKind.PlainText] if markdown else [lsp.MarkupKind.PlainText]
    td = lsp.TextDocumentClientCapabilities(
        synchronization=lsp.TextDocumentSyncClientCapabilities(did_save=True),
        completion=lsp.CompletionClientCapabilities(
            completion_item=lsp.ClientCompletionItemOptions(snippet_support=snippets, documentation_format=formats)),
        hover=lsp.HoverClientCapabilities(content_format=formats),
        signature_help=lsp.SignatureHelpClientCapabilities(),
        definition=lsp.DefinitionClientCapabilities(link_support=False),
        references=lsp.ReferenceClientCapabilities(),
        document_symbol=lsp.DocumentSymbolClientCapabilities(hierarchical_document_symbol_support=True),
        code_action=lsp.CodeActionClientCapabilities(),
        rename=lsp.RenameClientCapabilities(prepare_support=True),
        folding_range=lsp.FoldingRangeClientCapabilities(),
        semantic_tokens=lsp.SemanticTokensClientCapabilities(
            requests=lsp.ClientSemanticTokensRequestOptions(full=True),
            token_types=["keyword", "class", "function", "parameter", "string", "number", "variable",
                         "struct", "method", "property", "namespace"],
            token_modifiers=["declaration", "defaultLibrary"], formats=[lsp.TokenFormat.Relative]),
        publish_diagnostics=lsp.PublishDiagnosticsClientCapabilities(version_support=True,
                                                                     related_information=True),
        diagnostic=lsp.DiagnosticClientCapabilities(related_document_support=True) if pull else None,
    )
    ws = lsp.WorkspaceClientCapabilities(
        workspace_folders=True,
        did_change_watched_files=lsp.DidChangeWatchedFilesClientCapabilities(dynamic_registration=True)
        if watch else None,
        diagnostics=lsp.DiagnosticWorkspaceClientCapabilities(refresh_support=True) if pull else None,
        file_operations=lsp.FileOperationClientCapabilities(did_create=True, did_delete=True, did_rename=True),
        symbol=lsp.WorkspaceSymbolClientCapabilities(),
    )
    general = lsp.GeneralClientCapabilities(position_encodings=encodings) if encodings else None
    return lsp.ClientCapabilities(text_document=td, workspace=ws, general=general)


def make_client() -> LanguageClient:
    """pytest-lsp's test client, plus: every publishDiagnostics kept (with its version), and an answer
    to client/registerCapability (pytest-lsp does not answer it by itself)."""
    client = LanguageClient(converter_factory=default_converter)
    client.published = []  # every PublishDiagnosticsParams, in arrival order
    client.registrations = []

    def publish(ls: LanguageClient, params: lsp.PublishDiagnosticsParams) -> None:
        ls.diagnostics[params.uri] = params.diagnostics
        ls.published.append(params)

    def register(ls: LanguageClient, params: lsp.RegistrationParams) -> None:
        ls.registrations.extend(params.registrations)
        return None

    features = dict(DEFAULT_CLIENT_FEATURES)
    features[lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS] = publish
    features[lsp.CLIENT_REGISTER_CAPABILITY] = register
    register_lsp_features(client, features)
    return client


class Session:
    """One running server, its workspace folder and the client talking to it."""

    def __init__(self, client: LanguageClient, root: Path, result: lsp.InitializeResult, pull: bool) -> None:
        self.client = client
        self.root = root
        self.result = result
        self.pull = pull
        enc = result.capabilities.position_encoding
        self.encoding = str(getattr(enc, "value", enc) or "utf-16")
        self.versions: dict[str, int] = {}
        self.texts: dict[str, str] = {}  # the client's copy of every open document

    # ----- paths, texts, positions
    def path(self, rel: str) -> Path:
        return self.root / rel

    def uri(self, rel: str) -> str:
        return self.path(rel).as_uri()

    def text(self, rel: str) -> str:
        uri = self.uri(rel)
        return self.texts[uri] if uri in self.texts else self.path(rel).read_text(encoding="utf-8")

    def pos(self, rel: str, needle: str, offset: int = 0, nth: int = 0) -> lsp.Position:
        """The LSP position of `needle` (its nth occurrence) in the file, `offset` code points in."""
        text = self.text(rel)
        at = -1
        for _ in range(nth + 1):
            at = text.index(needle, at + 1)
        at += offset
        line = text.count("\n", 0, at)
        line_start = text.rfind("\n", 0, at) + 1
        return lsp.Position(line=line, character=units(text[line_start:at], self.encoding))

    def rng(self, rel: str, needle: str, nth: int = 0) -> lsp.Range:
        start = self.pos(rel, needle, nth=nth)
        end = self.pos(rel, needle, len(needle), nth=nth)
        return lsp.Range(start=start, end=end)

    def rel(self, uri: str) -> str:
        """The workspace-relative path of a file URI (what the tests compare)."""
        return Path(uri_to_fs(uri)).relative_to(self.root).as_posix()

    def where(self, loc: lsp.Location) -> tuple[str, int, int, int, int]:
        r = loc.range
        return (self.rel(loc.uri), r.start.line, r.start.character, r.end.line, r.end.character)

    def doc(self, rel: str) -> lsp.TextDocumentIdentifier:
        return lsp.TextDocumentIdentifier(uri=self.uri(rel))

    # ----- document sync
    def open(self, rel: str, text: str | None = None) -> int:
        uri = self.uri(rel)
        text = self.path(rel).read_text(encoding="utf-8") if text is None else text
        self.versions[uri] = 1
        self.texts[uri] = text
        self.client.text_document_did_open(lsp.DidOpenTextDocumentParams(
            text_document=lsp.TextDocumentItem(uri=uri, language_id="tdl", version=1, text=text)))
        return 1

    def edit(self, rel: str, rng: lsp.Range, new_text: str) -> int:
        """One incremental change; the client's copy of the text is updated the way an editor would."""
        uri = self.uri(rel)
        self.texts[uri] = apply_edits(self.texts[uri], [lsp.TextEdit(range=rng, new_text=new_text)], self.encoding)
        self.versions[uri] += 1
        self.client.text_document_did_change(lsp.DidChangeTextDocumentParams(
            text_document=lsp.VersionedTextDocumentIdentifier(uri=uri, version=self.versions[uri]),
            content_changes=[lsp.TextDocumentContentChangePartial(range=rng, text=new_text)]))
        return self.versions[uri]

    def replace(self, rel: str, old: str, new: str, nth: int = 0) -> int:
        return self.edit(rel, self.rng(rel, old, nth), new)

    def close(self, rel: str) -> None:
        uri = self.uri(rel)
        self.texts.pop(uri, None)
        self.versions.pop(uri, None)
        self.client.text_document_did_close(lsp.DidCloseTextDocumentParams(
            text_document=lsp.TextDocumentIdentifier(uri=uri)))

    # ----- diagnostics
    async def diagnostics(self, rel: str, *, version: int | None = None, until=None,
                          timeout: float = TIMEOUT) -> list[lsp.Diagnostic]:
        """Diagnostics of a file once they satisfy `until` (a predicate on the list) and, for push,
        once they were published for `version`. Pull sessions ask with textDocument/diagnostic."""
        uri = self.uri(rel)
        deadline = time.monotonic() + timeout
        last = None
        while True:
            if self.pull:
                report = await self.client.text_document_diagnostic_async(
                    lsp.DocumentDiagnosticParams(text_document=lsp.TextDocumentIdentifier(uri=uri)))
                last = list(report.items)
                ok = until is None or until(last)
            else:
                entries = [p for p in self.client.published if p.uri == uri]
                if version is not None:
                    entries = [p for p in entries if p.version == version]
                last = list(entries[-1].diagnostics) if entries else None
                ok = last is not None and (until is None or until(last))
            if ok:
                return last
            if time.monotonic() > deadline:
                raise AssertionError(f"diagnostics of {rel} (version {version}) never satisfied the condition; "
                                     f"last seen: {summary(last) if last is not None else None}")
            await asyncio.sleep(0.01)

    async def published_for(self, rel: str, timeout: float = TIMEOUT) -> lsp.PublishDiagnosticsParams:
        uri = self.uri(rel)
        deadline = time.monotonic() + timeout
        while True:
            entries = [p for p in self.client.published if p.uri == uri]
            if entries:
                return entries[-1]
            if time.monotonic() > deadline:
                raise AssertionError(f"no diagnostics were ever published for {rel}")
            await asyncio.sleep(0.01)

    # ----- files on disk
    def write(self, rel: str, text: str) -> str:
        path = self.path(rel)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return path.as_uri()


def uri_to_fs(uri: str) -> str:
    from urllib.parse import unquote, urlparse
    return unquote(urlparse(uri).path)


def summary(diags) -> list[tuple]:
    """(code, line, character) of each diagnostic: compact, exact, easy to compare."""
    return [(str(d.code), d.range.start.line, d.range.start.character) for d in diags]


def apply_edits(text: str, edits: list[lsp.TextEdit], encoding: str = "utf-16") -> str:
    """Apply LSP text edits the way a client does (positions in `encoding` code units); edits are
    applied from the last to the first so that earlier ranges stay valid."""
    lines = text.split("\n")

    def offset(p: lsp.Position) -> int:
        if p.line >= len(lines):
            return len(text)
        line = lines[p.line]
        col, used = 0, 0
        while col < len(line) and used < p.character:
            used += units(line[col], encoding)
            col += 1
        return sum(len(ln) + 1 for ln in lines[: p.line]) + col

    spans = sorted(((offset(e.range.start), offset(e.range.end), e.new_text) for e in edits), reverse=True)
    for start, end, new in spans:
        text = text[:start] + new + text[end:]
    return text


def copy_workspace(dest: Path, source: Path = FIXTURE_WS) -> Path:
    n = 0
    while (dest / f"ws{n or ''}").exists():
        n += 1
    root = dest / f"ws{n or ''}"
    shutil.copytree(source, root)
    return root


async def start(root: Path, *, folders: bool = True, wait_indexed: bool = True, server_args: tuple[str, ...] = (),
                initialization_options=None, **caps) -> Session:
    """`server_args`: more command-line arguments of tdl-lsp; `initialization_options`: what the client
    sends as InitializeParams.initializationOptions."""
    client = await ClientServerConfig(server_command=SERVER_CMD + list(server_args), client_factory=make_client).start()
    params = lsp.InitializeParams(
        capabilities=make_capabilities(**caps), initialization_options=initialization_options,
        root_uri=root.as_uri(),
        workspace_folders=[lsp.WorkspaceFolder(uri=root.as_uri(), name=root.name)] if folders else None)
    result = await asyncio.wait_for(client.initialize_session(params), TIMEOUT)
    if wait_indexed:  # the server says so once it has read the workspace folder
        deadline = time.monotonic() + TIMEOUT
        while not any(m.message.startswith("tdl-lsp: indexed") for m in client.log_messages):
            assert time.monotonic() < deadline, "the server never reported indexing the workspace"
            await asyncio.sleep(0.005)
    return Session(client, root, result, caps.get("pull", False))


async def stop(session: Session) -> None:
    client = session.client
    try:
        if not client.stopped and client.error is None:
            await asyncio.wait_for(client.shutdown_session(), TIMEOUT)
    finally:
        await client.stop()
    assert client.error is None, f"the server broke the protocol: {client.error}"


WORKSPACE_FILES = ("robots/team.tdl", "robots/turtlebot.tdl", "tasks/entertain.tdl", "tasks/play.tdl")
