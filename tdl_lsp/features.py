"""Language features, each a function of (state, uri, position) → lsprotocol result.

They read the tdl_core model and index; what is under the cursor is found from model ranges, and,
for completion (where the text is usually broken mid-typing), from the line and its enclosing headers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from lsprotocol import types as lsp

from tdl_core import ActionRef, CompositeTask, Document, Robot, SimpleAction, Task
from tdl_core.layout import split_lines
from tdl_core.text import LineIndex, Position, Range, indent_width, leading_whitespace, model_line

from .state import Lines, ServerState

# ----------------------------------------------------------------------------- what is at a position


@dataclass
class Hit:
    kind: str  # "ref" | "after" | "id" | "action" | "task" | "robot" | "composite" | "param"
    doc: Document
    range: Range
    ref: ActionRef | None = None
    task: Task | None = None
    composite: CompositeTask | None = None
    robot: Robot | None = None
    action: SimpleAction | None = None
    value: str | None = None  # id / after value


def hit_at(doc: Document, pos: Position) -> Hit | None:
    for ct in doc.composite_tasks:
        if not ct.range.contains(pos) and not ct.name_range.contains(pos):
            continue
        if ct.name_range.contains(pos):
            return Hit("composite", doc, ct.name_range, composite=ct)
        for t in ct.tasks:
            if t.name_range.contains(pos):
                return Hit("task", doc, t.name_range, task=t, composite=ct)
            for ref in t.actions:
                if not ref.range.contains(pos):
                    continue
                if ref.name_range.contains(pos):
                    return Hit("ref", doc, ref.name_range, ref=ref, task=t, composite=ct)
                if ref.id_range and ref.id_range.contains(pos):
                    return Hit("id", doc, _inner(ref.id_range), ref=ref, task=t, composite=ct, value=ref.id)
                for value, rng in zip(ref.after, ref.after_ranges):
                    if rng.contains(pos):
                        return Hit("after", doc, _inner(rng), ref=ref, task=t, composite=ct, value=value)
                return Hit("args", doc, ref.range, ref=ref, task=t, composite=ct)
    for robot in doc.robots:
        if robot.name_range.contains(pos):
            return Hit("robot", doc, robot.name_range, robot=robot)
        if not robot.range.contains(pos):
            continue
        for a in robot.simple_actions:
            if a.name_range.contains(pos):
                return Hit("action", doc, a.name_range, robot=robot, action=a)
    return None


def _inner(rng: Range) -> Range:
    """The range of a string token without its quotes."""
    return Range(Position(rng.start.line, rng.start.column + 1), Position(rng.end.line, max(rng.end.column - 1, rng.start.column + 1)))


def _markup(markdown: bool, text: str) -> lsp.MarkupContent:
    """Markdown if the client renders it, else the same text without the markup."""
    if markdown:
        return lsp.MarkupContent(kind=lsp.MarkupKind.Markdown, value=text)
    plain = re.sub(r"```\w*\n|\n```", "", text).replace("`", "")
    return lsp.MarkupContent(kind=lsp.MarkupKind.PlainText, value=plain)


def _loc(state: ServerState, uri: str, rng: Range) -> lsp.Location:
    return lsp.Location(uri=uri, range=state.lines(uri).range_to_lsp(rng))


def _id_targets(ct: CompositeTask, value: str) -> list[ActionRef]:
    return [ref for _, ref in ct.refs() if ref.id == value]


def _after_uses(ct: CompositeTask, value: str) -> list[Range]:
    return [rng for _, ref in ct.refs() for v, rng in zip(ref.after, ref.after_ranges) if v == value]


# ----------------------------------------------------------------------------- navigation


def definition(state: ServerState, uri: str, pos: Position) -> list[lsp.Location]:
    doc = state.ws.document(uri)
    hit = doc and hit_at(doc, pos)
    if not hit:
        return []
    if hit.kind == "ref":
        return [_loc(state, r.file, a.name_range) for r, a in state.ws.implementations(hit.ref.name)]
    if hit.kind in ("after", "id"):
        return [_loc(state, uri, _inner(ref.id_range)) for ref in _id_targets(hit.composite, hit.value)]
    if hit.kind == "action":
        return [_loc(state, uri, hit.action.name_range)]
    return []


def references(state: ServerState, uri: str, pos: Position, include_declaration: bool) -> list[lsp.Location]:
    doc = state.ws.document(uri)
    hit = doc and hit_at(doc, pos)
    if not hit:
        return []
    if hit.kind in ("ref", "action"):
        name = hit.ref.name if hit.ref and hit.kind == "ref" else hit.action.name
        out = [_loc(state, r.file, r.ref.name_range) for r in state.ws.references(name)]
        if include_declaration:
            out = [_loc(state, r.file, a.name_range) for r, a in state.ws.implementations(name)] + out
        return out
    if hit.kind in ("after", "id"):
        out = [_loc(state, uri, rng) for rng in map(_inner, _after_uses(hit.composite, hit.value))]
        if include_declaration:
            out = [_loc(state, uri, _inner(r.id_range)) for r in _id_targets(hit.composite, hit.value)] + out
        return out
    return []


def highlights(state: ServerState, uri: str, pos: Position) -> list[lsp.DocumentHighlight]:
    """The occurrences in this document of the action or id under the cursor: where it is defined
    (Write) and where it is used (Read)."""
    def here(locations) -> list[tuple[int, int, int, int]]:
        return [(loc.range.start.line, loc.range.start.character, loc.range.end.line, loc.range.end.character)
                for loc in locations if loc.uri == uri]

    uses = here(references(state, uri, pos, include_declaration=False))
    every = here(references(state, uri, pos, include_declaration=True))
    out = []
    for key in dict.fromkeys(every):
        kind = lsp.DocumentHighlightKind.Read if key in uses else lsp.DocumentHighlightKind.Write
        out.append(lsp.DocumentHighlight(range=lsp.Range(start=lsp.Position(line=key[0], character=key[1]),
                                                         end=lsp.Position(line=key[2], character=key[3])), kind=kind))
    return out


def hover(state: ServerState, uri: str, pos: Position) -> lsp.Hover | None:
    doc = state.ws.document(uri)
    hit = doc and hit_at(doc, pos)
    if not hit:
        return None
    ws = state.ws
    parts: list[str] = []
    if hit.kind in ("ref", "args", "task"):
        if hit.ref is not None:
            impls = ws.implementations(hit.ref.name)
            if impls:
                parts.append("```tdl\n" + "\n".join(sorted({f"simpleAction {a.signature}" for _, a in impls})) + "\n```")
                parts.append("Implemented by: " + ", ".join(f"`{r.name}`" for r, _ in impls))
            else:
                parts.append(f"No robot implements `{hit.ref.name}`.")
        capable = ws.capable_robots(hit.task)
        parts.append(f"Task `{hit.task.name}` can be performed by: "
                     + (", ".join(f"`{r.name}`" for r in capable) if capable else "no robot"))
    elif hit.kind == "action":
        uses = ws.references(hit.action.name)
        others = [r.name for r, _ in ws.implementations(hit.action.name) if r.name != hit.robot.name]
        parts.append(f"```tdl\nsimpleAction {hit.action.signature}\n```")
        parts.append(f"Robot `{hit.robot.name}`; referenced {len(uses)} time(s) in tasks."
                     + (f" Also implemented by: {', '.join(others)}." if others else ""))
    elif hit.kind == "robot":
        r = hit.robot
        parts.append(f"Robot `{r.name}`: {len(r.simple_actions)} simple action(s), {len(r.ros_nodes)} ROS node(s)")
        parts.append(", ".join(f"`{a.signature}`" for a in r.simple_actions))
    elif hit.kind == "composite":
        ct = hit.composite
        lines = [f"Composite task `{ct.name}`: {len(ct.tasks)} task(s), needs {len(ct.tasks)} robot(s) at once"]
        for t in ct.tasks:
            capable = ws.capable_robots(t)
            lines.append(f"- `{t.name}`: " + (", ".join(r.name for r in capable) or "no robot"))
        parts.append("\n".join(lines))
    elif hit.kind in ("after", "id"):
        targets = _id_targets(hit.composite, hit.value)
        parts.append(f"id `{hit.value}`: " + (", ".join(f"`{t.name}`" for t in targets) or "not defined")
                     + f"; waited for by {len(_after_uses(hit.composite, hit.value))} action(s)")
    if not parts:
        return None
    return lsp.Hover(contents=_markup(state.markdown_hover, "\n\n".join(parts)),
                     range=state.lines(uri).range_to_lsp(hit.range))


# ----------------------------------------------------------------------------- rename

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def prepare_rename(state: ServerState, uri: str, pos: Position):
    doc = state.ws.document(uri)
    hit = doc and hit_at(doc, pos)
    if not hit or hit.kind not in ("ref", "action", "id", "after"):
        return None
    placeholder = hit.value if hit.kind in ("id", "after") else (hit.ref.name if hit.kind == "ref" else hit.action.name)
    return lsp.PrepareRenamePlaceholder(range=state.lines(uri).range_to_lsp(hit.range), placeholder=placeholder)


def rename(state: ServerState, uri: str, pos: Position, new_name: str) -> lsp.WorkspaceEdit | None:
    doc = state.ws.document(uri)
    hit = doc and hit_at(doc, pos)
    if not hit:
        return None
    edits: dict[str, list[lsp.TextEdit]] = {}

    def add(file: str, rng: Range) -> None:
        edits.setdefault(file, []).append(lsp.TextEdit(range=state.lines(file).range_to_lsp(rng), new_text=new_name))

    if hit.kind in ("ref", "action"):
        if not NAME_RE.match(new_name):
            raise ValueError(f"{new_name!r} is not a valid simple action name")
        name = hit.ref.name if hit.kind == "ref" else hit.action.name
        if new_name != name:
            clash = sorted(r.name for r, _ in state.ws.implementations(name) if r.action(new_name) is not None)
            if clash:
                raise ValueError(f"robot {', '.join(clash)} already has a simple action {new_name!r}")
        for r, a in state.ws.implementations(name):
            add(r.file, a.name_range)
        for r in state.ws.references(name):
            add(r.file, r.ref.name_range)
    elif hit.kind in ("id", "after"):
        if '"' in new_name or "\n" in new_name:
            raise ValueError("an id cannot contain quotes or line breaks")
        for ref in _id_targets(hit.composite, hit.value):
            add(uri, _inner(ref.id_range))
        for rng in _after_uses(hit.composite, hit.value):
            add(uri, _inner(rng))
    else:
        return None
    return lsp.WorkspaceEdit(changes=edits)


# ----------------------------------------------------------------------------- symbols, folding


def _sym(lines: Lines, name: str, kind: lsp.SymbolKind, rng: Range, sel: Range, detail: str = "",
         children=None) -> lsp.DocumentSymbol:
    full = lines.range_to_lsp(rng)
    selection = lines.range_to_lsp(sel)
    if (selection.start.line, selection.start.character) < (full.start.line, full.start.character):
        full = lsp.Range(start=selection.start, end=full.end)
    return lsp.DocumentSymbol(name=name, kind=kind, range=full, selection_range=selection, detail=detail or None,
                              children=children or [])


def _keyword_above(lines: Lines, line: int, keyword: str) -> Range | None:
    """The range of `keyword` on the header line of the block starting at `line`, if it is there."""
    n = _header_above(lines, line)
    text = lines.line_text(n)
    col = len(text) - len(text.lstrip())
    return Range(Position(n, col), Position(n, col + len(keyword))) if text.lstrip().startswith(keyword) else None


def document_symbols(state: ServerState, uri: str) -> list[lsp.DocumentSymbol]:
    doc = state.ws.document(uri)
    if not doc:
        return []
    lines = state.lines(uri)
    out = []
    for r in doc.robots:
        kids = []
        for a in r.simple_actions:
            kids.append(_sym(lines, a.name, lsp.SymbolKind.Function, a.range, a.name_range, a.signature))
        for n in r.ros_nodes:
            detail = "custom node" if n.is_custom else f'{n.package} "{n.executable}" as {n.node_name}'
            kids.append(_sym(lines, n.name, lsp.SymbolKind.Module, n.range, n.name_range, detail))
        topics = [_sym(lines, t.name, lsp.SymbolKind.Field, t.range, t.name_range, t.topic) for t in r.published_data]
        if r.published_data:
            head = _keyword_above(lines, r.published_data[0].range.start.line, "PublishedData")
            if head is not None:
                kids.append(_sym(lines, "PublishedData", lsp.SymbolKind.Namespace,
                                 Range(head.start, r.published_data[-1].range.end), head,
                                 f"{len(topics)} topic(s)", topics))
            else:
                kids.extend(topics)
        if r.setup is not None:
            head = _keyword_above(lines, r.setup.first_line, "setup")
            if head is not None:
                kids.append(_sym(lines, "setup", lsp.SymbolKind.Constructor, Range(head.start, r.setup.range.end),
                                 head, "imports and globals"))
        kids.sort(key=lambda s: (s.range.start.line, s.range.start.character))
        out.append(_sym(lines, r.name, lsp.SymbolKind.Class, r.range, r.name_range, "robot", kids))
    for ct in doc.composite_tasks:
        tasks = []
        for t in ct.tasks:
            refs = [_sym(lines, a.name, lsp.SymbolKind.Event, a.range, a.name_range, f'id="{a.id}"' if a.id else "")
                    for a in t.actions]
            tasks.append(_sym(lines, t.name, lsp.SymbolKind.Method, t.range, t.name_range, "task", refs))
        out.append(_sym(lines, ct.name, lsp.SymbolKind.Struct, ct.range, ct.name_range, "compositeTask", tasks))
    return out


def workspace_symbols(state: ServerState, query: str) -> list[lsp.WorkspaceSymbol]:
    q = query.lower()
    out = []

    def add(name: str, kind, file: str, rng: Range, container: str | None = None) -> None:
        if q in name.lower():
            out.append(lsp.WorkspaceSymbol(name=name, kind=kind, location=_loc(state, file, rng), container_name=container))

    for r in state.ws.robots():
        add(r.name, lsp.SymbolKind.Class, r.file, r.name_range)
        for a in r.simple_actions:
            add(a.name, lsp.SymbolKind.Function, r.file, a.name_range, r.name)
    for ct in state.ws.composite_tasks():
        add(ct.name, lsp.SymbolKind.Struct, ct.file, ct.name_range)
        for t in ct.tasks:
            add(t.name, lsp.SymbolKind.Method, ct.file, t.name_range, ct.name)
    return out[:1000]


def _header_above(lines: Lines, line: int) -> int:
    """The header line of a block whose first content line is `line`: the nearest line above that is
    neither blank nor a comment (blank and comment lines may sit between a header and its block)."""
    n = line - 1
    while n > 0:
        t = lines.line_text(n).strip()
        if t and not t.startswith("#"):
            break
        n -= 1
    return max(n, 0)


def folding_ranges(state: ServerState, uri: str) -> list[lsp.FoldingRange]:
    doc = state.ws.document(uri)
    if not doc:
        return []
    lines = state.lines(uri)
    out = []

    def fold(rng: Range) -> None:
        if rng.end.line > rng.start.line:
            out.append(lsp.FoldingRange(start_line=lines.text_position(rng.start).line,
                                        end_line=lines.text_position(rng.end).line))

    def fold_block(first_line: int, end: Position) -> None:
        fold(Range(Position(_header_above(lines, first_line), 0), end))

    for r in doc.robots:
        fold(r.range)
        if r.published_data:
            fold_block(r.published_data[0].range.start.line, r.published_data[-1].range.end)
        if r.setup:
            fold_block(r.setup.range.start.line, r.setup.range.end)
        for a in r.simple_actions:
            fold(a.range)
        for n in r.ros_nodes:
            fold(n.range)
            if n.parameters:
                fold_block(n.parameters.range.start.line, n.parameters.range.end)
    for ct in doc.composite_tasks:
        fold(ct.range)
        for t in ct.tasks:
            fold(t.range)
    return out


# ----------------------------------------------------------------------------- semantic tokens

TOKEN_TYPES = ["keyword", "class", "function", "parameter", "string", "number", "variable", "struct", "method",
               "property", "namespace"]
TOKEN_MODIFIERS = ["declaration", "defaultLibrary"]
_KEYWORD_RE = re.compile(r"\b(robot|compositeTask|task|simpleAction|rosNode|setup|PublishedData|Parameters|id|sync|after|args)\b")
_STRING_RE = re.compile(r'"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'')


def _structure_only(text: str) -> str:
    """A TDL line with its string literals blanked out (same length) and its comment cut off: where
    keywords may be. A '#' inside a string does not start a comment."""
    return _STRING_RE.sub(lambda m: " " * len(m.group()), text).split("#", 1)[0]


def semantic_tokens(state: ServerState, uri: str) -> lsp.SemanticTokens:
    doc = state.ws.document(uri)
    if not doc:
        return lsp.SemanticTokens(data=[])
    lines = state.lines(uri)
    toks: list[tuple[int, int, int, int, int]] = []  # line, start, length, type, modifiers

    def add(rng: Range, ttype: str, mods: int = 0) -> None:
        if rng.start.line != rng.end.line:
            return
        s = lines.to_lsp(rng.start)
        e = lines.to_lsp(rng.end)
        if e.character > s.character:
            toks.append((s.line, s.character, e.character - s.character, TOKEN_TYPES.index(ttype), mods))

    code_lines: set[int] = set()
    for r in doc.robots:
        add(r.name_range, "class", 1)
        for a in r.simple_actions:
            add(a.name_range, "function", 1)
            for p in a.parameters:
                add(p.range, "parameter", 1)
        for n in r.ros_nodes:
            add(n.name_range, "namespace" if not n.is_custom else "function", 1)
        for t in r.published_data:
            add(t.name_range, "property", 1)
        for block in r.code_blocks():
            code_lines.update(range(block.range.start.line, block.range.end.line + 1))
    for ct in doc.composite_tasks:
        add(ct.name_range, "struct", 1)
        for p in ct.parameters:
            add(p.range, "parameter", 1)
        for t in ct.tasks:
            add(t.name_range, "method", 1)
            for a in t.actions:
                add(a.name_range, "function")
                for rng in a.positional_ranges:
                    add(rng, "parameter")
                if a.id_range:
                    add(a.id_range, "variable", 1)
                for rng in a.after_ranges:
                    add(rng, "variable")
    # keywords on structural lines (not inside code blocks)
    line_map = doc.line_map
    for ln in split_lines(doc.text):
        if ln.blank:
            continue
        n = model_line(line_map, ln.number)
        if n in code_lines:
            continue
        text = doc.text[ln.start:ln.end]
        for m in _KEYWORD_RE.finditer(_structure_only(text)):
            add(Range(Position(n, m.start()), Position(n, m.end())), "keyword")
    toks.sort()
    data: list[int] = []
    prev_line, prev_start = 0, 0
    for line, start, length, ttype, mods in toks:
        delta_line = line - prev_line
        delta_start = start - prev_start if delta_line == 0 else start
        data.extend([delta_line, delta_start, length, ttype, mods])
        prev_line, prev_start = line, start
    return lsp.SemanticTokens(data=data)


# ----------------------------------------------------------------------------- completion

ROBOT_MEMBER_SNIPPETS = [
    ("simpleAction", "simpleAction ${1:name}(${2}):\n\t${3:pass}", "a simple action with its Python code"),
    ("rosNode (custom)", "rosNode ${1:name}():\n\t${2:pass}", "a ROS node written in Python"),
    ("rosNode (package)", 'rosNode ${1:package}("${2:executable}", "${3:node_name}"):', "a node from a ROS package"),
    ("setup:", "setup:\n\t${1:import rclpy}", "imports and globals for every simple action"),
    ("PublishedData:", 'PublishedData:\n\t${1:lat}: "${2:lat}"', "topics shown in the web interface"),
]
TOP_SNIPPETS = [
    ("robot", "robot ${1:name}:\n\t", "a robot: its simple actions and ROS nodes"),
    ("compositeTask", "compositeTask ${1:Name}(lat,lng):\n\ttask ${2:name}():\n\t\t", "a team task at a map position"),
]
REF_OPTIONS = [("id=", 'id="${1}"'), ("after(", 'after("${1}")'), ("sync(", "sync(${1:1})"), ("args=(", 'args=("${1}")')]


@dataclass
class Context:
    kind: str  # "top" | "robot" | "node" | "composite" | "task" | "ref_args" | "after" | "code" | "none"
    headers: list[tuple[str, int]]  # enclosing header lines (text, line number), innermost last
    prefix: str


_CODE_HEADER_RE = re.compile(r"(setup|Parameters)\s*:|simpleAction\b|rosNode\s+\w+\s*\(\s*\)")
_AFTER_RE = re.compile(r'after\(\s*(?:"[^"]*"\s*,\s*)*"([^"]*)$')
_LINE_START_RE = re.compile(r"\s*(?:[A-Za-z_][A-Za-z0-9_]*)?")


def _keyword(header: str) -> str:
    m = re.match(r"[A-Za-z_][A-Za-z0-9_]*", header)
    return m.group(0) if m else ""


def context_at(index: LineIndex, pos: Position) -> Context:
    """What may be typed at `pos`, from the line before the cursor and the enclosing header lines
    (found by indentation, so that it works on text that does not parse while it is being typed)."""
    line = index.line_text(pos.line)
    before = line[: pos.column]
    if not line.strip() or before.strip() == "":
        width = indent_width(leading_whitespace(before))
    else:
        width = indent_width(leading_whitespace(line))
    headers: list[tuple[str, int]] = []
    limit = width
    for n in range(min(pos.line, index.line_count) - 1, -1, -1):
        if limit == 0:
            break
        t = index.line_text(n)
        s = t.strip()
        if not s or s.startswith("#"):
            continue
        w = indent_width(leading_whitespace(t))
        if w < limit:
            headers.append((s, n))
            limit = w
    headers.reverse()
    m = re.search(r"[A-Za-z_][A-Za-z0-9_]*$", before)
    prefix = m.group(0) if m else ""
    if any(_CODE_HEADER_RE.match(h) for h, _ in headers):
        return Context("code", headers, prefix)
    inner = headers[-1][0] if headers else ""
    kw = _keyword(inner)
    after = _AFTER_RE.search(before) if kw == "task" else None
    if after:
        return Context("after", headers, after.group(1))
    masked = _STRING_RE.sub(lambda mm: " " * len(mm.group()), before)
    if masked.count('"') % 2 or masked.count("'") % 2 or "#" in masked:
        return Context("none", headers, prefix)  # inside a string or a comment
    at_start = _LINE_START_RE.fullmatch(before) is not None  # where a name or keyword begins
    if kw == "task":
        if masked.count("(") > masked.count(")"):
            return Context("ref_args", headers, prefix)
        return Context("task" if at_start else "none", headers, prefix)
    if not at_start:
        return Context("none", headers, prefix)
    if kw == "compositeTask":
        return Context("composite", headers, prefix)
    if kw == "robot":
        return Context("robot", headers, prefix)
    if kw == "rosNode":
        return Context("node", headers, prefix)
    if not headers:
        return Context("top", headers, prefix)
    return Context("none", headers, prefix)


def _action_items(state: ServerState) -> list[lsp.CompletionItem]:
    """One item per simple action name. They depend only on the robots, so they are kept while the
    workspace's Robot objects stay the same ones (typing in a task file, or a request after another)."""
    robots = state.ws.robots()
    key = (state.markdown_completion, state.snippets)
    cached = state._action_items
    if cached is not None and cached[1] == key and len(cached[0]) == len(robots) \
            and all(a is b for a, b in zip(cached[0], robots)):
        return cached[2]
    items = _build_action_items(state)
    if not state.snippets:
        _plain_items(items)
    state._action_items = (tuple(robots), key, items)
    return items


def _build_action_items(state: ServerState) -> list[lsp.CompletionItem]:
    items = []
    for name in state.ws.action_names():
        impls = state.ws.implementations(name)
        sigs = sorted({a.signature for _, a in impls})
        robots = sorted({r.name for r, _ in impls})
        a = impls[0][1]
        params = [p.name for p in a.parameters]
        if params == ["lat", "lng"]:
            snippet = f"{name}(lat,lng):"
        elif params:
            placeholders = ", ".join(f'"${{{i + 1}:{p}}}"' for i, p in enumerate(params))
            snippet = f"{name}(args=({placeholders})):"
        else:
            snippet = f"{name}():"
        items.append(lsp.CompletionItem(
            label=name, kind=lsp.CompletionItemKind.Function, detail=" | ".join(sigs),
            documentation=_markup(state.markdown_completion, "Implemented by: " + ", ".join(f"`{r}`" for r in robots)),
            insert_text=snippet, insert_text_format=lsp.InsertTextFormat.Snippet,
            label_details=lsp.CompletionItemLabelDetails(detail=f"({', '.join(params)})",
                                                          description=", ".join(robots))))
    return items


def _snippets(entries) -> list[lsp.CompletionItem]:
    return [lsp.CompletionItem(label=label, kind=lsp.CompletionItemKind.Snippet if "\n" in body else lsp.CompletionItemKind.Keyword,
                               insert_text=body, insert_text_format=lsp.InsertTextFormat.Snippet, detail=doc)
            for label, body, doc in entries]


def completion(state: ServerState, uri: str, pos: Position) -> lsp.CompletionList:
    lines = state.lines(uri)
    ctx = context_at(lines.index, lines.text_position(pos))
    items: list[lsp.CompletionItem] = []
    if ctx.kind == "task":
        items = _action_items(state)
    elif ctx.kind == "after":
        doc = state.ws.document(uri)
        for ct in doc.composite_tasks if doc else ():
            if ct.range.start.line <= pos.line <= ct.range.end.line + 1:
                for _, ref in ct.refs():
                    if ref.id:
                        items.append(lsp.CompletionItem(label=ref.id, kind=lsp.CompletionItemKind.Reference,
                                                        detail=f"{ref.name}(id=\"{ref.id}\")"))
    elif ctx.kind == "ref_args":
        items = [lsp.CompletionItem(label=label, kind=lsp.CompletionItemKind.Keyword, insert_text=body,
                                    insert_text_format=lsp.InsertTextFormat.Snippet) for label, body in REF_OPTIONS]
    elif ctx.kind == "composite":
        items = _snippets([("task", "task ${1:name}():\n\t", "a task: a sequence of simple actions for one robot")])
    elif ctx.kind == "robot":
        items = _snippets(ROBOT_MEMBER_SNIPPETS)
    elif ctx.kind == "node":
        items = _snippets([("Parameters:", "Parameters:\n\t${1:name}: ${2:value}", "ROS parameters (YAML)")])
    elif ctx.kind == "top":
        items = _snippets(TOP_SNIPPETS)
    if not state.snippets and ctx.kind != "task":  # (the action items are converted once, when cached)
        _plain_items(items)
    return lsp.CompletionList(is_incomplete=False, items=items)


def _plain_items(items: list[lsp.CompletionItem]) -> None:
    """For a client without snippet support, which would insert "${1:name}" literally."""
    for item in items:
        if item.insert_text_format == lsp.InsertTextFormat.Snippet:
            item.insert_text = _plain_snippet(item.insert_text or item.label)
            item.insert_text_format = lsp.InsertTextFormat.PlainText


def _plain_snippet(body: str) -> str:
    """A snippet's text with its placeholders filled in by their defaults and its tab stops removed."""
    body = re.sub(r"\$\{\d+:([^}]*)\}", r"\1", body)
    return re.sub(r"\$\{\d+\}|\$\d+", "", body)


# ----------------------------------------------------------------------------- signature help


def signature_help(state: ServerState, uri: str, pos: Position) -> lsp.SignatureHelp | None:
    before = state.lines(uri).line_text(pos.line)[: pos.column]
    m = re.match(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*\((.*)$", before)
    if not m:
        return None
    name, inside = m.group(1), m.group(2)
    impls = state.ws.implementations(name)
    if not impls:
        return None
    args_at = inside.rfind("args=(")
    active = inside[args_at + 6:].count(",") if args_at != -1 else (inside.count(",") if re.match(r"\s*\w+\s*(,|$)", inside) else 0)
    sigs = []
    for robot, a in impls:
        label = f"{a.name}({', '.join(p.name for p in a.parameters)})"
        if any(s.label == label for s in sigs):
            continue
        params = [lsp.ParameterInformation(label=p.name) for p in a.parameters]
        sigs.append(lsp.SignatureInformation(label=label, parameters=params,
                                             documentation=f"implemented by {robot.name}"))
    return lsp.SignatureHelp(signatures=sigs, active_signature=0, active_parameter=active)


# ----------------------------------------------------------------------------- code actions


def code_actions(state: ServerState, uri: str, diagnostics: list[lsp.Diagnostic]) -> list[lsp.CodeAction]:
    out: list[lsp.CodeAction] = []
    for d in diagnostics:
        if d.code == "TDL104" and isinstance(d.data, dict):  # after("x") names no id: did you mean
            for s in d.data.get("suggestions", []):
                out.append(lsp.CodeAction(title=f"Change to '{s}'", kind=lsp.CodeActionKind.QuickFix,
                                          diagnostics=[d], is_preferred=True, edit=lsp.WorkspaceEdit(
                                              changes={uri: [lsp.TextEdit(range=d.range, new_text=f'"{s}"')]})))
        if d.code != "TDL102" or not isinstance(d.data, dict):
            continue
        for s in d.data.get("suggestions", []):
            out.append(lsp.CodeAction(title=f"Change to '{s}'", kind=lsp.CodeActionKind.QuickFix, diagnostics=[d],
                                      is_preferred=True,
                                      edit=lsp.WorkspaceEdit(changes={uri: [lsp.TextEdit(range=d.range, new_text=s)]})))
        name = d.data.get("name")
        params = d.data.get("arguments", [])
        for robot in state.ws.robots():
            edit = _stub_edit(state, robot, name, params)
            out.append(lsp.CodeAction(title=f"Create simpleAction '{name}' in robot {robot.name}",
                                      kind=lsp.CodeActionKind.QuickFix, diagnostics=[d], edit=edit))
    return out


def _stub_edit(state: ServerState, robot: Robot, name: str, params: list[str]) -> lsp.WorkspaceEdit:
    text_lines = state.lines(robot.file)
    member_indent = "\t"
    body_indent = "\t\t"
    members = [m.range for m in robot.simple_actions] + [n.range for n in robot.ros_nodes]
    if members:
        first = min(members, key=lambda r: r.start).start.line
        member_indent = leading_whitespace(text_lines.line_text(first))
        code = next((a.code for a in robot.simple_actions if a.code), None)
        if code is not None:
            body_indent = leading_whitespace(text_lines.line_text(code.first_line))
        else:
            body_indent = member_indent * 2 if member_indent else "    "
    else:
        robot_indent = leading_whitespace(text_lines.line_text(robot.name_range.start.line))
        member_indent = robot_indent + "    "
        body_indent = member_indent + "    "
    end_line = robot.range.end.line
    # After the robot's last line, separated by a blank line like the thesis's members; the newline
    # that ended that line now ends the stub (no stray blank lines left behind).
    stub = f"\n\n{member_indent}simpleAction {name}({', '.join(params)}):\n{body_indent}pass"
    at = text_lines.to_lsp(Position(end_line, len(text_lines.line_text(end_line))))
    return lsp.WorkspaceEdit(changes={robot.file: [lsp.TextEdit(range=lsp.Range(start=at, end=at), new_text=stub)]})
