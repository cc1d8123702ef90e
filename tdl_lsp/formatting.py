"""textDocument/formatting: tdl_core.format's canonical layout, with the editor's indentation unit."""

from __future__ import annotations

from lsprotocol import types as lsp

from tdl_core.format import format_text
from tdl_core.text import Position, Range, model_line

from .state import ServerState


def indent_unit(options: lsp.FormattingOptions | None) -> str:
    """A tab if the editor indents with tabs, else its tab size in spaces (4 unless said otherwise)."""
    if options is None:
        return "    "
    if options.insert_spaces is False:
        return "\t"
    size = options.tab_size if isinstance(options.tab_size, int) and 1 <= options.tab_size <= 8 else 4
    return " " * size


def format_document(state: ServerState, uri: str, options: lsp.FormattingOptions | None) -> list[lsp.TextEdit]:
    """One edit replacing the whole text, or none (already formatted, or a file that does not parse)."""
    text = state.text(uri)
    result = format_text(text, indent_unit(options))
    if not result.changed:
        return []
    lines = state.lines(uri)
    last = lines.index.line_count - 1  # (a text line: its model line is what range_to_lsp takes)
    end = Position(model_line(lines.line_map, last), len(lines.index.line_text(last)))
    return [lsp.TextEdit(range=lines.range_to_lsp(Range(Position(0, 0), end)), new_text=result.text)]
