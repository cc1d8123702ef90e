"""Fixtures for the end-to-end language server tests: a real `tdl-lsp` process over stdio.

`start_session(...)` copies the fixture workspace (tests/lsp/fixtures/ws) into a temporary folder and
starts a server on it (see lsp_helpers.start); `session` is one such push-diagnostics session;
`shared` and `indexed` are one read-only session per module. Every session is shut down at teardown
and must not have seen a protocol error.
"""

from __future__ import annotations

from pathlib import Path

import pytest_asyncio

from lsp_helpers import WORKSPACE_FILES, Session, copy_workspace, start, stop


@pytest_asyncio.fixture
async def start_session(tmp_path):
    """A factory: `await start_session(pull=..., encodings=...)` → a Session on a fresh copy of the
    fixture workspace (or on `root=`). Every session started is shut down at teardown."""
    sessions: list[Session] = []

    async def factory(*, root: Path | None = None, **kwargs) -> Session:
        if root is None:
            root = copy_workspace(tmp_path)
        s = await start(root, **kwargs)
        sessions.append(s)
        return s

    yield factory
    for s in sessions:
        await stop(s)


@pytest_asyncio.fixture
async def session(start_session) -> Session:
    """A push-diagnostics session (UTF-16) on a fresh copy of the fixture workspace."""
    return await start_session()


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def shared(tmp_path_factory):
    """One read-only session per module, every fixture file open (as an editor would have them), for
    the tests that only query: they must not edit. Modules using it run in the module's event loop
    (`pytestmark = pytest.mark.asyncio(loop_scope="module")`)."""
    s = await start(copy_workspace(tmp_path_factory.mktemp("shared")))
    for rel in WORKSPACE_FILES:
        s.open(rel)
    await s.diagnostics(WORKSPACE_FILES[-1], version=1)
    yield s
    await stop(s)


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def indexed(tmp_path_factory):
    """Like `shared`, but nothing is opened: everything known comes from indexing the folder. Tests
    may open scratch documents (untitled: URIs) and must close them."""
    s = await start(copy_workspace(tmp_path_factory.mktemp("indexed")))
    await s.published_for(WORKSPACE_FILES[-1])
    yield s
    await stop(s)
