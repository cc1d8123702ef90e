"""Python code from `.tdl` blocks, made ready for a generated module.

Every function here keeps the block's lines one to one: line i of the result is line i of the block's
`dedented` text, so a generated line maps back to `.tdl` line `CodeBlock.first_line + i` by a constant
offset (the source map stores one offset per block).
"""

from __future__ import annotations

import ast
import functools
import io
import keyword
import re
import tokenize
import warnings

INDENT = "    "


def _leading(line: str) -> str:
    return line[: len(line) - len(line.lstrip(" \t\f"))]


def _width(ws: str) -> int:
    """Visual width of indentation, tabs to the next multiple of 8 (what Python's tokenizer uses)."""
    w = 0
    for ch in ws:
        w = (w // 8 + 1) * 8 if ch == "\t" else w + 1
    return w


LONG_LINE = 2000
"""Lines longer than this are shortened before tokenizing (see `_tokenizable`)."""


def _tokenizable(source: str, lines: list[str]) -> str:
    """`source` with each line longer than `LONG_LINE` replaced by a short line of the same structure
    for `_reindent`: its leading whitespace, `x`, then the brackets it leaves unmatched (closers of
    earlier lines, openers of later ones), and a final backslash; a comment-only line keeps just '#'.
    CPython 3.12.0-3.12.3's tokenizer copies the whole line into every token (gh-119118, fixed in
    3.12.4): a 250 KB line took 89 s and gigabytes. The short line keeps every row, INDENT, NL/NEWLINE
    and multi-line string where they were. String literals are found with `ast` (3.12 f-strings may
    nest quotes), so brackets and '#' inside them do not count; a line holding part of a multi-line
    string is kept whole."""
    if all(len(ln) <= LONG_LINE for ln in lines):
        return source
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return source
    spans: dict[int, list[tuple[int, int]]] = {}  # 0-based line -> byte spans of one-line literals
    multi: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr) or (isinstance(node, ast.Constant) and isinstance(node.value, (str, bytes))):
            first, last = node.lineno - 1, (node.end_lineno or node.lineno) - 1
            if first == last:
                spans.setdefault(first, []).append((node.col_offset, node.end_col_offset or node.col_offset))
            else:
                multi.update(range(first, last + 1))
    pairs = {b")": b"(", b"]": b"[", b"}": b"{"}
    out = list(lines)
    for i, line in enumerate(lines):
        if len(line) <= LONG_LINE or i in multi:
            continue
        raw = line.encode("utf-8")
        lead = len(raw) - len(raw.lstrip(b" \t\f"))
        if raw[lead:lead + 1] == b"#":
            out[i] = raw[:lead].decode() + "#"
            continue
        literal = sorted(spans.get(i, ()))
        closers: list[bytes] = []
        openers: list[bytes] = []
        pos, k, tail = lead, 0, ""
        while pos < len(raw):
            while k < len(literal) and literal[k][1] <= pos:
                k += 1
            if k < len(literal) and literal[k][0] <= pos:
                pos = max(literal[k][1], pos + 1)
                continue
            ch = raw[pos:pos + 1]
            if ch == b"#":
                break
            if ch in b"([{":
                openers.append(ch)
            elif ch in pairs:
                if openers and openers[-1] == pairs[ch]:
                    openers.pop()
                else:
                    closers.append(ch)
            elif ch == b"\\" and not raw[pos + 1:].strip(b" \t\f\r"):
                tail = " \\"
                break
            pos += 1
        out[i] = raw[:lead].decode() + "x" + b"".join(closers + openers).decode() + tail
    return "\n".join(out)


def reindent(source: str, base: str = INDENT) -> list[str]:
    return list(_reindent(source, base))


@functools.lru_cache(maxsize=2048)
def _reindent(source: str, base: str) -> tuple[str, ...]:
    """Re-indent Python `source` with PEP 8 spaces (4 per block level), every line prefixed by `base`.

    Tabs, spaces or a mix in, 4 spaces per level out. Continuation lines (inside brackets or after a
    backslash) keep their indentation relative to their statement; lines inside a multi-line string are
    left exactly as they are (their whitespace is part of the string). Blank lines stay empty. The
    result has exactly as many lines as `source` (without a trailing newline).

    `source` must tokenize (the core's checks ran `ast.parse` on it); if it does not, the lines are only
    prefixed by `base`.
    """
    lines = source.split("\n")
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(_tokenizable(source, lines) + "\n").readline))
    except (tokenize.TokenError, IndentationError, SyntaxError):
        return tuple(base + ln if ln.strip() else "" for ln in lines)

    n = len(lines)
    verbatim = [False] * n          # line starts inside a string: leave it alone
    depth_at: dict[int, int] = {}   # 0-based line -> block depth, for lines that begin a statement
    logical_of = list(range(n))     # 0-based line -> first line of its statement
    comment_only: set[int] = set()

    depth = 0
    fstring_starts: list[int] = []
    at_statement_start = True
    current_start = 0
    for tok in tokens:
        ttype = tok.type
        srow, erow = tok.start[0] - 1, tok.end[0] - 1
        if ttype == tokenize.INDENT:
            depth += 1
            continue
        if ttype == tokenize.DEDENT:
            depth -= 1
            continue
        if ttype in (tokenize.ENDMARKER, tokenize.ENCODING):
            continue
        fstart = getattr(tokenize, "FSTRING_START", None)
        fend = getattr(tokenize, "FSTRING_END", None)
        if fstart is not None and ttype == fstart:
            fstring_starts.append(srow)
        elif fend is not None and ttype == fend and fstring_starts:
            first = fstring_starts.pop()
            for r in range(first + 1, min(erow, n - 1) + 1):
                verbatim[r] = True
        elif ttype == tokenize.STRING and erow > srow:
            for r in range(srow + 1, min(erow, n - 1) + 1):
                verbatim[r] = True
        if ttype == tokenize.COMMENT and at_statement_start:
            comment_only.add(srow)
            continue
        if ttype == tokenize.NL and at_statement_start:
            continue
        if at_statement_start:
            if srow < n:
                depth_at[srow] = depth
            current_start = srow
            at_statement_start = False
        if ttype == tokenize.NEWLINE:
            for r in range(current_start, min(erow, n - 1) + 1):
                logical_of[r] = current_start
            at_statement_start = True
    # Lines of an unterminated last statement (cannot happen for parsed code, but be safe).
    if not at_statement_start:
        for r in range(current_start, n):
            logical_of[r] = current_start

    statement_lines = sorted(depth_at)
    out: list[str] = []
    for i, line in enumerate(lines):
        if verbatim[i]:
            out.append(line)
            continue
        if not line.strip():
            out.append("")
            continue
        body = line.lstrip(" \t\f")
        ws = _leading(line)
        if i in depth_at:
            out.append(base + INDENT * depth_at[i] + body)
        elif i in comment_only:
            out.append(base + INDENT * _comment_depth(i, ws, lines, depth_at, statement_lines) + body)
        else:
            start = logical_of[i]
            start_ws = _leading(lines[start])
            new_start = base + INDENT * depth_at.get(start, 0)
            if ws.startswith(start_ws):
                extra = ws[len(start_ws):].replace("\t", INDENT)
            else:
                extra = " " * max(_width(ws) - _width(start_ws), 0)
            out.append(new_start + extra + body)
    return tuple(out)


def _comment_depth(i: int, ws: str, lines: list[str], depth_at: dict[int, int], order: list[int]) -> int:
    """Depth of a comment-only line: that of a neighbouring statement with the same indentation, else
    that of the next statement (comments usually introduce what follows), else the previous one."""
    import bisect

    k = bisect.bisect_left(order, i)
    nxt = order[k] if k < len(order) else None
    prev = order[k - 1] if k > 0 else None
    for cand in (nxt, prev):
        if cand is not None and _leading(lines[cand]) == ws:
            return depth_at[cand]
    w = _width(ws)
    if prev is not None and nxt is not None and _width(_leading(lines[nxt])) > w:
        # Less indented than the next statement: attach to the shallowest enclosing level it fits.
        best = 0
        for cand in reversed(order[:k]):
            if _width(_leading(lines[cand])) <= w:
                best = depth_at[cand]
                break
        return best
    if nxt is not None:
        return depth_at[nxt]
    return depth_at[prev] if prev is not None else 0


# ------------------------------------------------------------------------ module-level semantics

class _Binder(ast.NodeVisitor):
    """Names a block binds at its own top level (not inside functions, classes or comprehensions)."""

    def __init__(self) -> None:
        self.names: dict[str, None] = {}

    def add(self, name: str) -> None:
        self.names.setdefault(name, None)

    def visit_Name(self, node: ast.Name) -> None:
        if isinstance(node.ctx, (ast.Store, ast.Del)):
            self.add(node.id)

    def visit_FunctionDef(self, node) -> None:
        for d in node.decorator_list:
            self.visit(d)
        for d in node.args.defaults + [d for d in node.args.kw_defaults if d is not None]:
            self.visit(d)
        self.add(node.name)

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        for d in node.decorator_list + node.bases + [k.value for k in node.keywords]:
            self.visit(d)
        self.add(node.name)

    def visit_Lambda(self, node: ast.Lambda) -> None:
        for d in node.args.defaults:
            self.visit(d)

    def _comprehension(self, node) -> None:
        # Only the first iterable is evaluated in the enclosing scope; walrus targets leak out.
        self.visit(node.generators[0].iter)
        for sub in ast.walk(node):
            if isinstance(sub, ast.NamedExpr) and isinstance(sub.target, ast.Name):
                self.add(sub.target.id)

    visit_ListComp = visit_SetComp = visit_GeneratorExp = visit_DictComp = _comprehension

    def visit_Import(self, node: ast.Import) -> None:
        for a in node.names:
            self.add(a.asname or a.name.split(".")[0])

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        for a in node.names:
            if a.name != "*":
                self.add(a.asname or a.name)

    def visit_ExceptHandler(self, node: ast.ExceptHandler) -> None:
        if node.name:
            self.add(node.name)
        self.generic_visit(node)

    def visit_Global(self, node: ast.Global) -> None:
        for n in node.names:
            self.add(n)

    def visit_MatchAs(self, node) -> None:
        if node.name:
            self.add(node.name)
        self.generic_visit(node)

    def visit_MatchStar(self, node) -> None:
        if node.name:
            self.add(node.name)

    def visit_MatchMapping(self, node) -> None:
        if node.rest:
            self.add(node.rest)
        self.generic_visit(node)


def parse(source: str) -> ast.Module | None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return ast.parse(source)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return None


def top_level_bindings(tree: ast.Module | None) -> list[str]:
    """Names the code binds at its top level, in first-binding order: declared `global` in the function
    that holds a setup or node block, so that they behave as module globals (as in the thesis, where
    these blocks were module-level code)."""
    if tree is None:
        return []
    b = _Binder()
    for stmt in tree.body:
        b.visit(stmt)
    return list(b.names)


def global_statements(names: list[str], base: str = INDENT, width: int = 99) -> list[str]:
    """`global a, b, c` lines, wrapped to `width` columns."""
    out: list[str] = []
    current: list[str] = []
    for name in names:
        candidate = base + "global " + ", ".join(current + [name])
        if current and len(candidate) > width:
            out.append(base + "global " + ", ".join(current))
            current = [name]
        else:
            current.append(name)
    if current:
        out.append(base + "global " + ", ".join(current))
    return out


def star_import_lines(tree: ast.Module | None) -> dict[int, str]:
    """0-based line -> module name, for `from M import *` at the block's top level (legal in a module,
    not inside the function the generator wraps the block in)."""
    if tree is None:
        return {}
    out = {}
    for stmt in tree.body:
        if isinstance(stmt, ast.ImportFrom) and any(a.name == "*" for a in stmt.names) and stmt.level == 0:
            if stmt.lineno == stmt.end_lineno:
                out[stmt.lineno - 1] = stmt.module or ""
    return out


def rewrite_star_imports(lines: list[str], stars: dict[int, str], support: str) -> list[str]:
    """Replace each top-level `from M import *` line by the equivalent call of the support module
    (same line, so the source map is unchanged)."""
    out = list(lines)
    for i, module in stars.items():
        ln = out[i]
        ws = _leading(ln)
        body = ln[len(ws):]
        comment = ""
        m = re.search(r"\s#.*$", body)
        if m:
            comment = "  " + m.group().strip()
        out[i] = f"{ws}{support}.import_star({module!r}, globals()){comment}"
    return out


def has_statements(tree: ast.Module | None, source: str) -> bool:
    if tree is not None:
        return bool(tree.body)
    return any(ln.strip() and not ln.strip().startswith("#") for ln in source.split("\n"))


def yields_at_top(tree: ast.Module | None) -> ast.AST | None:
    """A `yield` that would turn a simple action into a generator (its body would never run)."""
    if tree is None:
        return None
    stack: list[ast.AST] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            return node
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue
        stack.extend(ast.iter_child_nodes(node))
    return None


# ------------------------------------------------------------------------ names

def identifier(name: str, taken: set[str] | frozenset[str] = frozenset()) -> str:
    """A Python identifier for a TDL name: keywords and reserved names get a trailing underscore."""
    out = name
    while keyword.iskeyword(out) or out in taken:
        out += "_"
    return out


def imports(tree: ast.Module | None) -> tuple[set[str], set[str]]:
    """(ROS interface packages, top-level modules) a block imports, in one walk."""
    interfaces: set[str] = set()
    modules: set[str] = set()
    if tree is None:
        return interfaces, modules
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            parts = node.module.split(".")
            modules.add(parts[0])
            if len(parts) >= 2 and parts[1] in ("msg", "srv", "action"):
                interfaces.add(parts[0])
            elif len(parts) == 1 and any(a.name in ("msg", "srv", "action") for a in node.names):
                interfaces.add(parts[0])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                modules.add(parts[0])
                if len(parts) >= 2 and parts[1] in ("msg", "srv", "action"):
                    interfaces.add(parts[0])
    return interfaces, modules
