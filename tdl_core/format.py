"""`tdl format`: the one canonical layout of a `.tdl` file.

* Indentation: one unit (4 spaces by default, or a tab) per level: items at column 0, their members
  one level in, topics, action references and `Parameters:` two levels in.
* Blank lines: none at the start, one between top-level items, one between the members of a robot
  and between the tasks of a composite task, none right after a header, none between topics or
  action references; the file ends with one newline.
* Spacing inside headers and references: `simpleAction goTo(lat, lng):`, `goTo(id="1", sync(2),
  after("a", "b"), args=("x")):` (no space before `(`, `)`, `,`, `:` and around `=`; one after `,`
  and after a topic's `:`), comments after two spaces.
* Code blocks (`setup:`, simple actions, custom nodes, `Parameters:`) are re-indented as a whole:
  their common indentation is replaced, everything else in them is left as written (lines inside a
  multi-line string included). Comment lines keep their place.

A file with syntax or indentation errors is not formatted (there is no sure structure to lay out).
The result is checked before it is returned: it must parse to the same model (`model_key`), else
the text is returned unchanged with a reason. Formatting twice gives the same text.
"""

from __future__ import annotations

import ast
import re
import warnings
from dataclasses import dataclass

from . import layout
from .model import CodeBlock, Document
from .parser import parse_document


@dataclass(frozen=True)
class FormatResult:
    text: str  # the formatted text (the input itself if it could not be formatted)
    changed: bool
    problem: str | None = None  # why it was not formatted


def model_key(doc: Document) -> tuple:
    """Everything a document means, without positions: what formatting must keep."""
    def code(block: CodeBlock | None):
        if block is None:
            return None
        if block.language == "python":
            tree = _python_ast(block.dedented)
            if tree is not None:
                return ("python", tree)
        return (block.language, tuple(ln if ln.strip() else "" for ln in block.dedented.split("\n")))

    robots = tuple((r.name, tuple((t.name, t.topic) for t in r.published_data), code(r.setup),
                    tuple((a.name, tuple(p.name for p in a.parameters), code(a.code)) for a in r.simple_actions),
                    tuple((n.name, n.executable, n.node_name, n.arguments, code(n.code), code(n.parameters))
                          for n in r.ros_nodes)) for r in doc.robots)
    composites = tuple((c.name, tuple(p.name for p in c.parameters),
                        tuple((t.name, tuple((a.name, a.id, a.sync, a.after, a.args, a.positional)
                                             for a in t.actions)) for t in c.tasks))
                       for c in doc.composite_tasks)
    return robots, composites


def _python_ast(source: str) -> str | None:
    """The AST of Python code (without positions), or None if it does not parse."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return ast.dump(ast.parse(source))
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return None


def _code_lines(block: CodeBlock, unit: str) -> list[str]:
    """The lines of a code block without its common indentation; in Python, a leading run of tabs
    becomes that many indentation units, if the code's AST stays the same (not so in a multi-line
    string, say: then the block is kept as written)."""
    lines = block.dedented.split("\n")
    if block.language != "python" or unit == "\t" or not any(ln.startswith("\t") for ln in lines):
        return lines
    out = []
    for ln in lines:
        body = ln.lstrip("\t")
        tabs = len(ln) - len(body)
        out.append(unit * tabs + body if not body.startswith((" ", "\f")) else ln)
    before, after = _python_ast(block.dedented), _python_ast("\n".join(out))
    return out if before is not None and before == after else lines


_TOKEN = re.compile(r'"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'|[A-Za-z0-9_.\-]+|#.*|\S')


def normalize_line(content: str) -> str:
    """One structural line (no indentation) with the canonical spacing."""
    out: list[str] = []
    prev = None
    for tok in _TOKEN.findall(content):
        if tok.startswith("#"):
            out.append(("  " if out else "") + tok.rstrip())
            break
        if prev is None:
            sep = ""
        elif tok in (")", ",", ":") or prev == "(" or tok == "=" or prev == "=":
            sep = ""
        elif tok == "(":
            sep = " " if prev == "," else ""
        else:
            sep = " "
        out.append(sep + tok)
        prev = tok
    return "".join(out)


def format_text(text: str, indent: str = "    ") -> FormatResult:
    """The canonical layout of `text` (see the module's documentation)."""
    doc = parse_document("<format>", text)
    errors = [d for d in doc.diagnostics if d.is_error and d.code in ("TDL001", "TDL002")]
    if errors:
        return FormatResult(text, False, f"{len(errors)} syntax or indentation error(s): not formatted")
    newline = "\r\n" if text.count("\r\n") > text.count("\n") / 2 else "\n"
    lines = text.split("\n")
    raw = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    info = layout.split_lines(text)

    # Lines of code blocks: line -> (block, index in the block, depth of the block's lines)
    code: dict[int, tuple[CodeBlock, str]] = {}
    for r in doc.robots:
        for block in r.code_blocks():
            for i, content in enumerate(_code_lines(block, indent)):
                code[block.first_line + i] = (block, content)

    # Depth of each structural line, from its indentation (the file parses, so it is consistent). The
    # first line is at depth 0 whatever its indentation (layout.document_base).
    levels = [layout.document_base(info)]
    depth: dict[int, int] = {}
    for ln in info:
        if ln.blank or ln.number in code:
            continue
        if not depth:
            depth[ln.number] = 0
            continue
        if ln.indent > levels[-1]:
            levels.append(ln.indent)
        else:
            while len(levels) > 1 and ln.indent < levels[-1]:
                levels.pop()
        depth[ln.number] = len(levels) - 1

    out: list[str] = []
    pending: list[tuple[int, str]] = []  # (original indent, text) of the comment lines waiting
    prev_depth: int | None = None  # depth of the last structural line written
    block_depth: dict[int, int] = {}  # id(block) -> depth of its header
    last_block: tuple[CodeBlock, int] | None = None  # the code block just written, and its depth

    def blank_lines_before(d: int) -> int:
        if prev_depth is None:
            return 0
        if d == 0:
            return 1
        if d == 1 and prev_depth >= 1:
            return 1  # a member (robot) or a task (composite task), after the previous one
        return 0

    def emit_blank(n: int) -> None:
        while out and out[-1] == "":
            out.pop()
        out.extend([""] * n)

    for ln in info:
        body = raw[ln.number]
        if ln.number in code:
            block, content = code[ln.number]
            d = block_depth.setdefault(id(block), prev_depth if prev_depth is not None else 0)
            out.append(indent * (d + 1) + content if content.strip() else "")
            last_block = (block, d)
            continue
        stripped = body.strip()
        if not stripped:
            if pending and pending[-1][1]:
                pending.append((-1, ""))  # a blank line after comments stays (one at most)
            continue  # other blank lines outside code: the layout decides where they go
        if stripped.startswith("#"):
            pending.append((ln.indent, stripped))
            continue
        d = depth[ln.number]
        # Comment lines right after a code block and indented deeper than this line stay with the
        # block (at its indentation); the others go with this line, above it.
        while pending and last_block is not None and pending[0][0] > ln.indent:
            out.append(indent * (last_block[1] + 1) + pending.pop(0)[1])
        while pending and not pending[0][1]:
            pending.pop(0)
        emit_blank(blank_lines_before(d))
        out.extend(indent * d + c if c else "" for _, c in pending)
        pending = []
        out.append(indent * d + normalize_line(stripped))
        prev_depth = d
        last_block = None
    for w, c in pending:  # comments at the end of the file
        if not c:
            out.append("")
        elif last_block is not None and w > 0:
            out.append(indent * (last_block[1] + 1) + c)
        else:
            out.append(c)
    while out and out[-1] == "":
        out.pop()
    while out and out[0] == "":
        out.pop(0)
    result = newline.join(out) + newline if out else ""
    if result == text:
        return FormatResult(text, False)
    after = parse_document("<format>", result)
    if any(d.is_error and d.code in ("TDL001", "TDL002") for d in after.diagnostics) \
            or model_key(after) != model_key(doc):
        return FormatResult(text, False, "the formatted text would not mean the same (a bug in tdl format): "
                                         "not formatted")
    return FormatResult(result, True)

