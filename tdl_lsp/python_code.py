"""Python intelligence inside code blocks: completion, hover, signature help, go-to-definition (jedi)
and warnings beyond syntax (pyflakes), on a virtual module that stands for what the generator emits.

For a block of robot R, the virtual module is

    from tdl_contract import node, logger, robot_name, tdl, ROBOT_NAME, PUBLISHED_DATA   (the contract)
    <R's setup: code, at module level>           (its names are module globals in robot.py too)
    def other_action(params): ...                (R's other simple actions, callable by name)
    def this_action(params):
        <the block, indented one level>

(`setup:` itself and custom rosNodes are module-level code; a rosNode is a module of its own, so it
sees the contract but not `setup:`). `tdl_contract` is the stub stubs/tdl_contract.pyi. Every line
of the block is one line of the virtual module, shifted by a fixed number of columns, so positions
map both ways exactly (`Virtual.to_virtual` / `Virtual.to_source`). jedi and pyflakes are imported
on first use: a server that never sees a code block never loads them.
"""

from __future__ import annotations

import ast
import difflib
import keyword
import logging
import re
import threading
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from lsprotocol import types as lsp

from tdl_core import CodeBlock, Diagnostic, Document, Range, Robot, Severity
from tdl_core.checks import python_syntax_error
from tdl_core.text import Position
from tdl_core.workspace import moved_ends

from .state import ServerState, path_to_uri

log = logging.getLogger("tdl_lsp")

STUBS = Path(__file__).resolve().parent / "stubs"
CONTRACT = ("node", "logger", "robot_name", "tdl", "ROBOT_NAME", "PUBLISHED_DATA")
PREAMBLE = f"from tdl_contract import {', '.join(CONTRACT)}\n"
LINT_CODE = "TDL204"
_lock = threading.RLock()  # jedi is not thread-safe: the warm-up thread and requests take turns


# ----------------------------------------------------------------------------- the virtual module


@dataclass
class Virtual:
    source: str
    block: CodeBlock
    kind: str  # "setup" | "action" | "node"
    first: int  # virtual line (0-based) of the block's first line
    shift: int  # columns added in front of every block line
    robot: Robot
    regions: list = field(default_factory=list)  # (first virtual line, block, shift) of setup when included
    stubs: dict = field(default_factory=dict)  # virtual line -> the simple action whose stub it is
    setup_ok: bool = True  # False: setup: does not parse, so it is left out (its names are unknown)

    @property
    def path(self) -> str:
        return str(STUBS / f"_tdl_{self.robot.name}_{self.kind}.py")

    def to_virtual(self, pos: Position) -> tuple[int, int]:
        """(1-based line, 0-based column) for jedi, of a source position inside the block."""
        i = max(0, min(pos.line - self.block.first_line, len(self.block.stripped) - 1))
        return self.first + i + 1, max(0, pos.column - self.block.stripped[i]) + self.shift

    def to_source(self, line0: int, col: int) -> Position | None:
        """The source position of a virtual (0-based line, column), if it is a line of a block."""
        for first, block, shift in [(self.first, self.block, self.shift)] + self.regions:
            i = line0 - first
            if 0 <= i < len(block.stripped):
                line, column = block.source_position(i, max(0, col - shift))
                return Position(line, column)
        return None


def _indent_unit(block: CodeBlock) -> str:
    return "\t" if block.dedented.startswith("\t") or "\n\t" in block.dedented else "    "


_UNKNOWN = object()  # "which simple action a block belongs to" not given: looked up


def _stub_name(name: str) -> bool:
    return name.isidentifier() and not keyword.iskeyword(name)


def virtual_module(robot: Robot, block: CodeBlock) -> Virtual:
    """The virtual module of one of `robot`'s Python blocks."""
    lines = [PREAMBLE.rstrip("\n")]
    action = next((a for a in robot.simple_actions if a.code is block), None)
    kind = "setup" if block is robot.setup else "action" if action else "node"
    regions = []
    stubs = {}
    setup_ok = True
    if kind == "action" and robot.setup is not None:
        setup_ok = python_syntax_error(robot.setup.dedented) is None
        if setup_ok:
            regions.append((len(lines), robot.setup, 0))
            lines.extend(robot.setup.dedented.split("\n"))
    if kind != "node":
        for a in robot.simple_actions:
            if a is not action and _stub_name(a.name) and all(_stub_name(p.name) for p in a.parameters):
                stubs[len(lines)] = a
                lines.append(f"def {a.name}({', '.join(p.name for p in a.parameters)}): ...")
    shift = 0
    if kind == "action":
        params = [p.name for p in action.parameters if _stub_name(p.name)]
        name = action.name if _stub_name(action.name) else action.name + "_"
        if _LINT_ONE_NAME and name not in block.text and _LINT_NAME not in block.text and _LINT_NAME not in params:
            # The body never names its own function: what pyflakes says of its lines does not depend on
            # that name (a message about the `def` line itself is not the block's), so the function is
            # linted under one name, and the same body with the same parameters is linted once
            # whatever the action is called (lint_source's cache: 60k stubs that `pass` are one lint).
            name = _LINT_NAME
        lines.append(f"def {name}({', '.join(dict.fromkeys(params))}):")
        unit = _indent_unit(block)
        shift = len(unit)
        first = len(lines)
        lines.extend(unit + ln for ln in block.dedented.split("\n"))
    else:
        first = len(lines)
        lines.extend(block.dedented.split("\n"))
    return Virtual("\n".join(lines) + "\n", block, kind, first, shift, robot, regions, stubs, setup_ok)


def block_at(doc: Document | None, pos: Position) -> tuple[Robot, CodeBlock] | None:
    """The Python block (setup:, a simple action, a custom rosNode) holding `pos`, and its robot."""
    if doc is None:
        return None
    for robot in doc.robots:
        if not (robot.range.start.line <= pos.line <= robot.range.end.line):
            continue
        for block in robot.code_blocks():
            if block.language != "python":
                continue
            if block.range.start.line <= pos.line <= block.range.end.line:
                return robot, block
    return None


def _at(state: ServerState, uri: str, pos: Position) -> tuple[Virtual, int, int] | None:
    hit = block_at(state.ws.document(uri), pos)
    if hit is None:
        return None
    v = virtual_module(*hit)
    line, col = v.to_virtual(pos)
    # (a cursor past the end of a line's text, in its indentation: jedi wants a column on the line)
    lines = v.source.split("\n")
    if 0 < line <= len(lines):
        col = min(col, len(lines[line - 1]))
    return v, line, col


# ----------------------------------------------------------------------------- jedi


@lru_cache(maxsize=1)
def _project():
    import jedi

    return jedi.Project(path=str(STUBS), added_sys_path=[str(STUBS)], smart_sys_path=False)


def _script(v: Virtual):
    import jedi

    return jedi.Script(v.source, path=v.path, project=_project())


def warm_up() -> None:
    """Load jedi, the builtins and the contract stub once (about a second), off the request path."""
    if not available():
        return
    try:
        with _lock:
            robot_src = "robot r:\n    simpleAction a():\n        tdl.\n"
            from tdl_core import parse_document

            doc = parse_document("warm.tdl", robot_src)
            v = virtual_module(doc.robots[0], doc.robots[0].simple_actions[0].code)
            _script(v).complete(v.first + 1, 8)
            lint_source(v.source, "action")
    except Exception:  # noqa: BLE001 - warming up is an optimisation
        log.exception("warming up the Python engine failed")


_KINDS = {
    "module": lsp.CompletionItemKind.Module, "class": lsp.CompletionItemKind.Class,
    "instance": lsp.CompletionItemKind.Variable, "function": lsp.CompletionItemKind.Function,
    "param": lsp.CompletionItemKind.Variable, "path": lsp.CompletionItemKind.File,
    "keyword": lsp.CompletionItemKind.Keyword, "property": lsp.CompletionItemKind.Property,
    "statement": lsp.CompletionItemKind.Variable,
}


def completion(state: ServerState, uri: str, pos: Position, trigger: str | None = None) -> lsp.CompletionList | None:
    """Completion at `pos` if it is inside a Python block (None otherwise: TDL completion applies).
    Of the trigger characters only '.' completes in Python (a space or a quote there is just typing)."""
    at = _at(state, uri, pos)
    if at is None:
        return None
    if trigger is not None and trigger != ".":
        return lsp.CompletionList(is_incomplete=False, items=[])
    v, line, col = at
    lines = state.lines(uri)
    items = []
    with _lock:
        completions = _contract_members_completion(v, line, col)
        for i, c in enumerate(completions):
            typed = len(c.name) - len(c.complete)
            start = Position(pos.line, max(0, pos.column - typed))
            rng = lines.range_to_lsp(Range(start, pos))
            items.append(lsp.CompletionItem(
                label=c.name, kind=_KINDS.get(c.type, lsp.CompletionItemKind.Text),
                detail=c.description or c.type, sort_text=f"{1 if c.name.startswith('_') else 0}{i:05d}",
                text_edit=lsp.TextEdit(range=rng, new_text=c.name)))
    return lsp.CompletionList(is_incomplete=False, items=items)


_MEMBER_RE = re.compile(r"(?<![\w.])([A-Za-z_]\w*)\.(\w*)$")
_member_cache: dict[tuple[str, str], list] = {}


def _rebinds(source: str, name: str) -> bool:
    """Whether the virtual module may bind `name` besides the contract's import (then what `name.`
    completes to depends on the code, not on the stub). Textual, so it works on broken code too."""
    body = source.split("\n", 1)[1] if "\n" in source else ""
    n = re.escape(name)
    return re.search(rf"\b{n}\s*(=(?!=)|:|\+=|-=)|\b(def|class|as|global|nonlocal|for)\s+{n}\b|import\b[^\n]*\b{n}\b"
                     rf"|[(,]\s*\*{{0,2}}{n}\s*[,)=:]", body) is not None


def _complete(v: Virtual, line: int, col: int):
    """jedi's completions, without its flow analysis (which `if` branch can bind a name: it is most
    of the time of a name completion, ~45 -> ~27 ms, and jedi skips it for references too)."""
    script = _script(v)
    state = getattr(script, "_inference_state", None)
    if state is not None and hasattr(state, "flow_analysis_enabled"):
        state.flow_analysis_enabled = False
    return script.complete(line, col)


def _contract_members_completion(v: Virtual, line: int, col: int):
    """jedi's completions at (line, col). After `tdl.`, `node.`, `logger.` (a contract name the code
    does not rebind) they depend on the stub alone, so jedi's answer is kept and reused: the first
    such completion costs what jedi costs, later ones nothing."""
    text = v.source.split("\n")[line - 1][:col] if 0 < line <= v.source.count("\n") + 1 else ""
    m = _MEMBER_RE.search(text)
    if m is None or m.group(1) not in CONTRACT or _rebinds(v.source, m.group(1)):
        return _complete(v, line, col)
    key = (m.group(1), m.group(2))
    cached = _member_cache.get(key)
    if cached is None:
        cached = [_Completion(c.name, c.complete, c.type, c.description) for c in _complete(v, line, col)]
        if len(_member_cache) > 512:
            _member_cache.clear()
        _member_cache[key] = cached
    return cached


@dataclass(frozen=True)
class _Completion:
    name: str
    complete: str
    type: str
    description: str


def hover(state: ServerState, uri: str, pos: Position) -> lsp.Hover | None | bool:
    """Hover inside a Python block; False if `pos` is not in one."""
    at = _at(state, uri, pos)
    if at is None:
        return False
    v, line, col = at
    with _lock:
        script = _script(v)
        names = script.infer(line, col) or [n for n in script.help(line, col) if n.type != "keyword"]
        if not names:
            return None
        parts = []
        for n in names[:3]:
            head = n.description if n.type != "keyword" else n.name
            doc = n.docstring()
            parts.append(f"```python\n{head}\n```" + (f"\n\n{doc}" if doc else ""))
    from .features import _markup  # Markdown if the client renders it, else the same text without markup

    return lsp.Hover(contents=_markup(state.markdown_hover, "\n\n".join(parts)))


def signature_help(state: ServerState, uri: str, pos: Position) -> lsp.SignatureHelp | None | bool:
    at = _at(state, uri, pos)
    if at is None:
        return False
    v, line, col = at
    with _lock:
        sigs = _script(v).get_signatures(line, col)
        if not sigs:
            return None
        out = []
        for s in sigs:
            params = [lsp.ParameterInformation(label=p.to_string()) for p in s.params]
            doc = s.docstring(raw=True)
            out.append(lsp.SignatureInformation(label=s.to_string(), parameters=params,
                                                documentation=doc or None))
        active = sigs[0].index
    return lsp.SignatureHelp(signatures=out, active_signature=0, active_parameter=active)


def definition(state: ServerState, uri: str, pos: Position) -> list[lsp.Location] | None:
    at = _at(state, uri, pos)
    if at is None:
        return None
    v, line, col = at
    out = []
    with _lock:
        names = _script(v).goto(line, col, follow_imports=True)
        for n in names:
            if n.line is None:
                continue
            if n.module_path is not None and str(n.module_path) == v.path:
                stub = v.stubs.get(n.line - 1)
                if stub is not None:
                    out.append(lsp.Location(uri=uri, range=state.lines(uri).range_to_lsp(stub.name_range)))
                    continue
                src = v.to_source(n.line - 1, n.column)
                if src is not None:
                    end = Position(src.line, src.column + len(n.name))
                    out.append(lsp.Location(uri=uri, range=state.lines(uri).range_to_lsp(Range(src, end))))
                continue
            if n.module_path is None:
                continue
            p = lsp.Position(line=n.line - 1, character=n.column)
            out.append(lsp.Location(uri=path_to_uri(n.module_path), range=lsp.Range(start=p, end=p)))
    return out


# ----------------------------------------------------------------------------- linting


# pyflakes messages that do not apply to a block: module-level code in the virtual module is a
# function body in the generated one (`return` is fine), and setup's imports are for the actions.
_SKIP = {
    "setup": {"UnusedImport", "ReturnOutsideFunction", "YieldOutsideFunction"},
    "node": {"ReturnOutsideFunction", "YieldOutsideFunction"},
    "action": set(),
}
_MEMBERS: dict[str, tuple[str, ...]] = {}


def _contract_members() -> dict[str, tuple[str, ...]]:
    """The members of `tdl` (class Context of the stub) and of `logger` (rclpy's logger), for the
    check of misspelt members (pyflakes does not look at attributes)."""
    if not _MEMBERS:
        tree = ast.parse((STUBS / "tdl_contract.pyi").read_text(encoding="utf-8"))
        ctx = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Context")
        names = [n.name for n in ctx.body if isinstance(n, ast.FunctionDef)]
        names += [n.target.id for n in ctx.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)]
        _MEMBERS["tdl"] = tuple(sorted(set(names)))
        _MEMBERS["logger"] = ("debug", "info", "warn", "warning", "error", "fatal", "log", "get_child",
                              "get_effective_level", "is_enabled_for", "set_level", "name")
    return _MEMBERS


@lru_cache(maxsize=2048)
def lint_source(source: str, kind: str) -> tuple[tuple[int, int, int, str, str, str], ...]:
    """(0-based line, column, end column or -1, message, pyflakes class, its first argument) of every
    warning of a virtual module; cached by its text, so typing in one action re-lints that action only."""
    from pyflakes import checker

    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return ()
    try:
        w = checker.Checker(tree, filename="<tdl>")
    except RecursionError:
        return ()
    out = []
    skip = _SKIP[kind]
    for m in w.messages:
        name = type(m).__name__
        if name in skip:
            continue
        text = m.message % m.message_args
        end = -1
        if name in ("UndefinedName", "UndefinedLocal", "UnusedVariable") and m.message_args:
            end = m.col + len(str(m.message_args[0]))
        out.append((m.lineno - 1, m.col, end, text, name, str(m.message_args[0]) if m.message_args else ""))
    members = _contract_members()
    rebound: set[str] = set()
    uses = []  # `tdl.x` / `logger.x` attributes, checked once the names the code rebinds are known
    for n in ast.walk(tree):  # one pass
        if isinstance(n, ast.Name):
            if isinstance(n.ctx, ast.Store):
                rebound.add(n.id)
        elif isinstance(n, ast.Attribute):
            if isinstance(n.value, ast.Name) and n.value.id in members:
                uses.append(n)
        elif isinstance(n, ast.arg):
            rebound.add(n.arg)
    for n in uses:
        if n.value.id not in rebound and n.attr not in members[n.value.id] and not n.attr.startswith("__"):
            close = difflib.get_close_matches(n.attr, members[n.value.id], n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            end = n.end_col_offset if n.end_lineno == n.lineno else -1
            col = (end - len(n.attr)) if end != -1 else n.col_offset
            out.append((n.lineno - 1 if end != -1 else n.end_lineno - 1, col, end,
                        f"{n.value.id!r} has no member {n.attr!r}{hint}", "UnknownMember", n.attr))
    return tuple(out)


_LINT_NAME = "_tdl_action_"  # the name an action's function is linted under when its body does not name it
_LINT_ONE_NAME = True  # (off in a test that compares both ways)


def lint_module(robot: Robot, block: CodeBlock, action=_UNKNOWN) -> Virtual:
    """The module a block is linted in: the contract and the block alone (an action as a function
    with its parameters). What setup: and the other actions define is not in it: their names are
    known instead (`known_names`), so that typing in setup: or renaming an action re-lints nothing
    else, and a module is linted once per text of its own block (lint_source's cache)."""
    if action is _UNKNOWN:
        action = next((a for a in robot.simple_actions if a.code is block), None)
    kind = "setup" if block is robot.setup else "action" if action else "node"
    lines = [PREAMBLE.rstrip("\n")]
    shift = 0
    if action is not None:
        params = [p.name for p in action.parameters if _stub_name(p.name)]
        name = action.name if _stub_name(action.name) else action.name + "_"
        if _LINT_ONE_NAME and name not in block.text and _LINT_NAME not in block.text and _LINT_NAME not in params:
            # The body never names its own function: what pyflakes says of its lines does not depend on
            # that name (a message about the `def` line itself is not the block's), so the function is
            # linted under one name, and the same body with the same parameters is linted once
            # whatever the action is called (lint_source's cache: 60k stubs that `pass` are one lint).
            name = _LINT_NAME
        lines.append(f"def {name}({', '.join(dict.fromkeys(params))}):")
        unit = _indent_unit(block)
        shift = len(unit)
        lines.extend(unit + ln for ln in block.dedented.split("\n"))
    else:
        lines.extend(block.dedented.split("\n"))
    return Virtual("\n".join(lines) + "\n", block, kind, len(lines) - len(block.stripped), shift, robot)


@lru_cache(maxsize=1024)
def module_names(source: str) -> frozenset[str] | None:
    """The names Python code binds at its top level (None if it does not parse): setup:'s globals."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return None
    names: set[str] = set()
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            continue  # their bodies bind local names
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names if a.name != "*")
            continue
        if isinstance(node, ast.Global):
            names.update(node.names)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.stmt):
                todo.append(child)
            elif isinstance(child, ast.excepthandler):
                todo.extend(child.body)
                if child.name:
                    names.add(child.name)
            else:
                names.update(n.id for n in ast.walk(child) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store))
    return frozenset(names)


def known_names(robot: Robot, kind: str) -> frozenset[str] | None:
    """Names a block may use besides its own and the contract's: setup:'s globals and the simple
    actions (for setup: and actions; a rosNode is a module of its own). None: setup: does not parse,
    so what it defines is unknown."""
    if kind == "node":
        return frozenset()
    actions = frozenset(a.name for a in robot.simple_actions)
    if robot.setup is None or kind == "setup":
        return actions
    names = module_names(robot.setup.dedented)
    return None if names is None else names | actions


def lint_block(file: str, robot: Robot, block: CodeBlock, action=_UNKNOWN) -> list[Diagnostic]:
    """TDL204 warnings of one Python block, at their `.tdl` positions (none if it has a syntax error:
    TDL201 says what is wrong). `action`: the simple action whose body it is, or None, if known."""
    if python_syntax_error(block.dedented) is not None:
        return []
    v = lint_module(robot, block, action)
    known = known_names(robot, v.kind)
    out = []
    for line0, col, end, message, name, arg in lint_source(v.source, v.kind):
        if not v.first <= line0 < v.first + len(block.stripped):
            continue  # the preamble: not this block's business
        if name == "UndefinedName" and (known is None or arg in known):
            continue  # defined by setup: or an action (or setup: does not parse: unknown)
        start = v.to_source(line0, col)
        stop = v.to_source(line0, end) if end != -1 else None
        if stop is None or stop <= start:
            stop = Position(start.line, start.column + 1)
        out.append(Diagnostic(LINT_CODE, Severity.WARNING, f"Python: {message}", file, Range(start, stop)))
    return out


class _Linted:
    """What `lint_document` keeps of a file's last lint: the document, its warnings, the warnings of each
    robot object (an unchanged robot is the same object in the next version: the incremental parser
    reuses it) and of each block by its text (a block that moved is shifted, not linted again)."""

    __slots__ = ("doc", "out", "robots", "blocks", "pending", "resume", "edits", "partial")

    def __init__(self, doc, out, robots, blocks, pending, resume=(0, 0), edits=0, partial=None) -> None:
        self.doc, self.out, self.robots, self.blocks, self.pending = doc, out, robots, blocks, pending
        # when pending: (the first robot not linted whole, the length of `out` before its warnings)
        self.resume = resume
        self.edits = edits  # versions made by `_lint_edit` since the last whole pass
        # id -> (robot, its warnings so far) of the robots not linted whole (their part of `out`)
        self.partial = partial if partial is not None else {}


_LINTED: dict[str, _Linted] = {}  # file -> its last lint
# A document with more Python blocks than this is linted within LINT_BUDGET_S per call (at least one
# block each time): the blocks left are linted by the next calls (`lint_pending`; the server publishes
# again until none is left), so that opening a 5 MB file does not wait for 70k pyflakes runs.
LINT_BUDGETED_BLOCKS = 300
LINT_BUDGET_S = 0.05  # (a keystroke that arrives during a round waits for its end; an edit itself lints only
# the robots it changed: `_lint_edit`)


def _python_blocks(robot: Robot):
    if robot.setup is not None:
        yield robot.setup, None
    for a in robot.simple_actions:
        if a.code is not None:
            yield a.code, a
    for n in robot.ros_nodes:
        if n.code is not None:
            yield n.code, None


def _shift_lines(diags: list[Diagnostic], dl: int) -> list[Diagnostic]:
    return [Diagnostic(d.code, d.severity, d.message, d.file,
                       Range(Position(d.range.start.line + dl, d.range.start.column),
                             Position(d.range.end.line + dl, d.range.end.column))) for d in diags]


def lint_document(doc: Document | None, moved=None) -> list[Diagnostic]:
    """TDL204 warnings of every Python block of a document. Remembered for the document object (a
    publish after an edit elsewhere costs nothing here), for each robot object and for each block's
    text, inputs and line (typing in one action lints that action only). A large document may come
    back incomplete: see LINT_BUDGETED_BLOCKS and `lint_pending`. `moved` (tdl_core.incremental.Moved
    of the robots): the robots at the end that an edit above them only moved keep their warnings,
    moved by as many lines."""
    if doc is None:
        return []
    import time

    cached = _LINTED.get(doc.file)
    if cached is not None and cached.doc is doc and not cached.pending:
        return cached.out
    resuming = cached is not None and cached.doc is doc  # the next round of a lint still pending
    if cached is not None and not resuming:
        out = _lint_edit(doc, cached, moved)
        if out is not None:
            return out
    old_robots = cached.robots if cached is not None else {}
    old_blocks = cached.blocks if cached is not None else {}
    robots: dict[int, tuple[Robot, list[Diagnostic], list[tuple]]] = {}  # id -> (robot, warnings, block keys)
    blocks: dict[tuple, tuple[int, list[Diagnostic]]] = {}
    deadline = None
    if resuming or sum(len(r.simple_actions) + len(r.ros_nodes) + 1 for r in doc.robots) > LINT_BUDGETED_BLOCKS:
        deadline = time.monotonic() + LINT_BUDGET_S
    linted = 0
    pending = False
    out: list[Diagnostic] = []
    partial: dict[int, tuple[Robot, list[Diagnostic]]] = {}
    start = 0
    if resuming:
        # The next round of the same document: the robots before the first one left are done (their
        # warnings are the start of `out`); the dicts go on (each robot and block is the same again).
        start, done = cached.resume
        robots, blocks, out, partial = old_robots, old_blocks, cached.out[:done], cached.partial
    resume = None
    for at, robot in enumerate(doc.robots[start:] if start else doc.robots, start):
        hit = old_robots.get(id(robot))
        if hit is not None and hit[0] is robot:
            robots[id(robot)] = hit
            out.extend(hit[1])
            for key in hit[2]:  # its blocks stay known by text too (the robot may move next time)
                blocks[key] = old_blocks[key]
            continue
        if pending:
            # This round's budget is spent (`resume` is the robot it ran out in): a robot left is kept
            # as the last round left it, or not reached yet (in neither dict: no warnings so far), for
            # the next rounds; no more work per robot than this (a round of a 60k-robot document).
            part = partial.get(id(robot))
            if part is not None and part[0] is robot:
                out.extend(part[1])
            continue
        mine: list[Diagnostic] = []
        keys: list[tuple] = []
        complete = True
        known: dict[str, frozenset[str] | None] = {}
        for block, action in _python_blocks(robot):
            kind = "setup" if block is robot.setup else "action" if action is not None else "node"
            if kind not in known:
                known[kind] = known_names(robot, kind)
            key = (kind, block.text, known[kind], action.name if action is not None else None,
                   action.parameter_names if action is not None else ())
            entry = blocks.get(key) or old_blocks.get(key)
            if entry is None:
                if deadline is not None and linted and time.monotonic() > deadline:
                    complete, pending = False, True
                    continue
                linted += 1
                entry = (block.first_line, lint_block(doc.file, robot, block, action))
            blocks[key] = entry
            keys.append(key)
            first, diags = entry
            if diags and first != block.first_line:
                diags = _shift_lines(diags, block.first_line - first)
            mine.extend(diags)
        if complete:
            robots[id(robot)] = (robot, mine, keys)
            partial.pop(id(robot), None)
        else:
            partial[id(robot)] = (robot, mine)
            if resume is None:
                resume = (at, len(out))
        out.extend(mine)
    if len(_LINTED) > 64:
        _LINTED.clear()
    _LINTED[doc.file] = _Linted(doc, out, robots, blocks, pending, resume or (0, 0),
                                cached.edits if resuming else 0, partial)
    return out


# After this many versions made by `_lint_edit` (whose block cache keeps the blocks of the robots it
# replaced), the next version is linted by the whole pass, which keeps only the blocks in use.
LINT_EDITS_MAX = 200
LINT_EDIT_ROBOTS = 1024
"""How many robots an edit may replace for `_lint_edit` (see tdl_core.workspace.FEW)."""


def _lint_edit(doc: Document, cached: _Linted, moved=None) -> list[Diagnostic] | None:
    """`lint_document` of a new version of a linted document when only a few robots differ (the same
    objects at the start and at the end: a keystroke): those robots are linted, the others' warnings
    are the previous version's parts of `out` (the robots' warnings follow one another in robot
    order). The same result as the whole pass, without reading every robot; a lint still pending
    goes on where it was (the robots linted here are done). None when it does not apply."""
    old, new = cached.doc.robots, doc.robots
    if cached.edits >= LINT_EDITS_MAX or cached.doc.file != doc.file:
        return None
    i, j, dl = moved_ends(moved, old, new)
    gone, came = old[i:len(old) - j], new[i:len(new) - j]
    if len(gone) > LINT_EDIT_ROBOTS or len(came) > LINT_EDIT_ROBOTS:
        return None
    robots, blocks, partial = cached.robots, cached.blocks, cached.partial

    def warnings_of(r: Robot) -> list[Diagnostic] | None:  # the robot's part of `out`, linted whole or in part
        for known in (robots, partial):
            hit = known.get(id(r))
            if hit is not None and hit[0] is r:
                return hit[1]
        return None

    def count(r: Robot) -> int:  # how many of `out` are the robot's
        mine = warnings_of(r)
        if mine is None:
            if cached.pending:
                return 0  # not reached yet by the lint still pending: none of `out`
            raise KeyError(id(r))
        return len(mine)

    try:
        if i <= j:
            a = sum(count(r) for r in old[:i])
            b = a + sum(count(r) for r in gone)
        else:
            b = len(cached.out) - sum(count(r) for r in old[len(old) - j:])
            a = b - sum(count(r) for r in gone)
    except KeyError:  # (a robot the last pass did not reach: cannot happen)
        return None
    if dl:  # the robots at the end moved (their blocks' texts are the same): so do their warnings
        for r, moved_robot in zip(old[len(old) - j:], new[len(new) - j:]):
            hit = robots.pop(id(r), None)
            if hit is not None and hit[0] is r:
                robots[id(moved_robot)] = (moved_robot, _shift_lines(hit[1], dl) if hit[1] else hit[1], hit[2])
                continue
            part = partial.pop(id(r), None)
            if part is not None and part[0] is r:  # linted in part by the lint still pending
                partial[id(moved_robot)] = (moved_robot, _shift_lines(part[1], dl) if part[1] else part[1])
            elif not cached.pending:
                _LINTED.pop(doc.file, None)  # (not linted: cannot happen when the lint is complete)
                return None
            # else: not reached yet by the lint still pending (none of `out` is its)
    mid: list[Diagnostic] = []
    for r in gone:
        robots.pop(id(r), None)
        partial.pop(id(r), None)
    for robot in came:
        mine: list[Diagnostic] = []
        keys: list[tuple] = []
        known: dict[str, frozenset[str] | None] = {}
        for block, action in _python_blocks(robot):
            kind = "setup" if block is robot.setup else "action" if action is not None else "node"
            if kind not in known:
                known[kind] = known_names(robot, kind)
            key = (kind, block.text, known[kind], action.name if action is not None else None,
                   action.parameter_names if action is not None else ())
            entry = blocks.get(key)
            if entry is None:
                entry = blocks[key] = (block.first_line, lint_block(doc.file, robot, block, action))
            keys.append(key)
            first, diags = entry
            if diags and first != block.first_line:
                diags = _shift_lines(diags, block.first_line - first)
            mine.extend(diags)
        robots[id(robot)] = (robot, mine, keys)
        mid.extend(mine)
    if dl:  # (the moved robots' parts, as `count` counts them)
        out = cached.out[:a] + mid + [d for r in new[len(new) - j:] for d in warnings_of(r) or ()]
    else:
        out = cached.out[:a] + mid + cached.out[b:]
    resume = (0, 0)
    if cached.pending:  # the first robot not linted whole, in the new version
        r, done = cached.resume
        if r >= i + len(gone):  # after the robots that differ
            resume = (r + len(came) - len(gone), done + len(mid) - (b - a))
        elif r < i:
            resume = (r, done)
        else:  # one of them: (those linted here are done) from the first of them on
            resume = (i, a)
    _LINTED[doc.file] = _Linted(doc, out, robots, blocks, cached.pending, resume, cached.edits + 1, partial)
    return out


def lint_more(doc: Document | None) -> bool:
    """The next round of `doc`'s pending lint (`lint_document`): whether its warnings now differ from
    what the last call returned (a round that found nothing new changes no publish)."""
    cached = _LINTED.get(doc.file) if doc is not None else None
    if cached is None or cached.doc is not doc:
        lint_document(doc)
        return True
    before = cached.out
    after = lint_document(doc)
    return len(before) != len(after) or any(a is not b for a, b in zip(before, after))


def lint_pending(files) -> bool:
    """Whether the last lint of one of `files` stopped at its budget (a later call goes on)."""
    return any(c.pending for f in files if (c := _LINTED.get(f)) is not None)


def available() -> bool:
    """Whether jedi and pyflakes can be imported here."""
    try:
        import jedi  # noqa: F401
        import pyflakes  # noqa: F401
    except ImportError:
        return False
    return True

