"""textDocument/formatting: the canonical layout of tdl format, with the editor's indentation."""

from __future__ import annotations

from lsprotocol import types as lsp

from lsp_helpers import apply_edits

MESSY = "robot  r :\n\tsimpleAction go( a ,b ):\n\t\tpass\ncompositeTask C( ):\n\ttask t( ):\n\t\tgo(args=( 1,2 )) :\n"
CANONICAL = ("robot r:\n    simpleAction go(a, b):\n        pass\n\ncompositeTask C():\n    task t():\n"
             "        go(args=(1, 2)):\n")


async def _format(s, rel, **options):
    return await s.client.text_document_formatting_async(lsp.DocumentFormattingParams(
        text_document=s.doc(rel), options=lsp.FormattingOptions(**options)))


async def test_formatting_a_document(session):
    s = session
    s.open("scratch.tdl", MESSY)
    edits = await _format(s, "scratch.tdl", tab_size=4, insert_spaces=True)
    assert apply_edits(MESSY, edits) == CANONICAL
    edits = await _format(s, "scratch.tdl", tab_size=4, insert_spaces=False)
    assert apply_edits(MESSY, edits) == CANONICAL.replace("    ", "\t")
    s.replace("scratch.tdl", MESSY, CANONICAL)
    assert await _format(s, "scratch.tdl", tab_size=4, insert_spaces=True) in ([], ())  # already canonical
    s.replace("scratch.tdl", "go(a, b):", "go(a, b:")
    assert await _format(s, "scratch.tdl", tab_size=4, insert_spaces=True) in ([], ())  # does not parse: untouched
