"""Parsing `.tdl` text into the model, with error recovery.

The whole file is parsed with the LALR grammar in `tdl.lark`. If that fails, the file is cut into its
indentation blocks and each block is parsed on its own (a robot's members one by one, a task's action
references line by line), so one syntax error never hides the rest of the file: every failing block
yields one precise diagnostic and everything that parses still reaches the model.
"""

from __future__ import annotations

import re
import threading
from functools import lru_cache
from importlib import resources

from lark import Lark, Token, Tree
from lark.exceptions import LarkError, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from . import layout
from .diagnostics import Diagnostic, diag
from .model import (ActionRef, CodeBlock, CompositeTask, Document, Parameter, PublishedTopic, Robot,
                    RosNode, SimpleAction, Task)
from .text import LineIndex, Range, indent_width, leading_whitespace

START_SYMBOLS = ["start", "robot_head", "robot_member", "published_head", "topic",
                 "composite_head", "task", "task_head", "action_ref"]

_lock = threading.Lock()


@lru_cache(maxsize=1)
def _parser() -> tuple[Lark, layout.TdlIndenter]:
    grammar = resources.files(__package__).joinpath("tdl.lark").read_text(encoding="utf-8")
    post = layout.TdlIndenter()
    lark = Lark(grammar, parser="lalr", lexer="contextual", postlex=post, start=START_SYMBOLS,
                propagate_positions=True, maybe_placeholders=True, cache=False)
    return lark, post


TERMINAL_NAMES = {
    "_NL": "end of line", "_INDENT": "an indented block", "_DEDENT": "end of block",
    "NAME": "a name", "STRING": "a string", "INT": "an integer", "FLOAT": "a number",
    "CODE_LINE": "a code line", "LPAR": "'('", "RPAR": "')'", "COLON": "':'", "COMMA": "','",
    "EQUAL": "'='", "$END": "end of file",
}


def _describe(terminal: str) -> str:
    if terminal in TERMINAL_NAMES:
        return TERMINAL_NAMES[terminal]
    lark, _ = _parser()
    for t in lark.terminals:
        if t.name == terminal and t.pattern.type == "str":
            return repr(t.pattern.value)
    return terminal


def _expected(names) -> str:
    wanted = sorted({_describe(n) for n in names if n not in ("_DEDENT",)} or {_describe("_DEDENT")})
    if len(wanted) > 6:
        wanted = wanted[:6] + ["…"]
    return ", ".join(wanted)


class _Failure(Exception):
    """A parse failure at [start, end) (offsets in the parsed fragment)."""

    def __init__(self, start: int, end: int, message: str, code: str = "TDL001") -> None:
        super().__init__(message)
        self.start, self.end, self.message, self.code = start, end, message, code


def _parse_fragment(text: str, start: str) -> tuple[Tree, list[layout.LayoutProblem]]:
    lark, post = _parser()
    text = text.rstrip()  # trailing blank lines must not open a block at the end of the input
    with _lock:
        try:
            tree = lark.parse(text, start=start)
        except UnexpectedToken as e:
            tok: Token = e.token
            if tok.type == "$END":
                raise _Failure(len(text), len(text), f"unexpected end of input; expected {_expected(e.expected)}")
            if "_INDENT" in e.expected and tok.type in ("_DEDENT", "NAME", "_NL") or (
                    tok.type in ("_DEDENT",) and e.expected <= {"_INDENT", "CODE_LINE"}):
                pos = tok.start_pos or 0
                raise _Failure(pos, pos, "expected an indented block here (a block cannot be empty)", "TDL002")
            if tok.type == "_INDENT":
                pos = tok.end_pos or 0
                raise _Failure(pos, pos, f"unexpected indent; expected {_expected(e.expected)}", "TDL002")
            if tok.type == "_DEDENT":
                pos = tok.start_pos or 0
                raise _Failure(pos, pos, f"unexpected end of block; expected {_expected(e.expected)}")
            if tok.type == "_NL":
                pos = tok.start_pos or 0
                raise _Failure(pos, pos, f"unexpected end of line; expected {_expected(e.expected)}")
            value = str(tok)
            raise _Failure(tok.start_pos, tok.end_pos or tok.start_pos + len(value),
                           f"unexpected {value!r}; expected {_expected(e.expected)}")
        except UnexpectedCharacters as e:
            end = e.pos_in_stream + 1
            raise _Failure(e.pos_in_stream, end, f"unexpected character {text[e.pos_in_stream]!r}; "
                                                 f"expected {_expected(e.allowed or [])}")
        except UnexpectedEOF as e:
            raise _Failure(len(text), len(text), f"unexpected end of input; expected {_expected(e.expected)}")
        except (UnexpectedInput, LarkError) as e:  # any other lark failure is still a syntax error
            raise _Failure(0, 0, f"syntax error: {e}")
        return tree, list(post.problems)


_HEADER_RE = re.compile(r"\s*(robot|compositeTask|task)\s+([A-Za-z_][\w\-]*)")


class _Builder:
    """Builds model objects from parse trees of fragments starting at `base` in the document."""

    def __init__(self, file: str, text: str) -> None:
        self.file = file
        self.text = text
        self.index = LineIndex(text)
        self.lines = layout.split_lines(text)
        self.diagnostics: list[Diagnostic] = []
        self.base = 0

    # ----- positions
    def rng(self, start: int, end: int) -> Range:
        return self.index.range(self.base + start, self.base + end)

    def tok_range(self, tok: Token) -> Range:
        return self.rng(tok.start_pos, tok.end_pos)

    def tree_range(self, tree: Tree) -> Range:
        meta = tree.meta
        if getattr(meta, "empty", True):
            return self.rng(0, 0)
        return self.rng(meta.start_pos, meta.end_pos)

    # ----- parsing with recovery
    def parse(self) -> Document:
        robots: list[Robot] = []
        composites: list[CompositeTask] = []
        try:
            tree, problems = _parse_fragment(self.text, "start")
            self._layout(problems)
            for item in tree.children:
                self._item(item, robots, composites)
        except _Failure:
            self.diagnostics.clear()
            for block in layout.top_level(self.lines):
                self._recover_item(block, robots, composites)
        return Document(self.file, self.text, tuple(robots), tuple(composites), tuple(self.diagnostics))

    def _layout(self, problems: list[layout.LayoutProblem]) -> None:
        for p in problems:
            self.diagnostics.append(diag("TDL002", p.message, self.file, self.rng(p.start, p.end)))

    def _fragment(self, block: layout.Block) -> tuple[int, str]:
        start = self.lines[block.first].start
        end = self.lines[block.last].end
        return start, self.text[start:end]

    def _try(self, block: layout.Block, start_symbol: str, *, header_only: bool = False) -> Tree | None:
        """Parse one block (or just its header line) alone; record the failure as a diagnostic."""
        if header_only:
            block = layout.Block(block.first, block.first)
        offset, fragment = self._fragment(block)
        self.base = offset
        try:
            tree, problems = _parse_fragment(fragment, start_symbol)
            self._layout(problems)
            return tree
        except _Failure as f:
            self.diagnostics.append(diag(f.code, f.message, self.file, self.rng(f.start, f.end)))
            return None

    def _recover_item(self, block: layout.Block, robots: list, composites: list) -> None:
        tree = self._try_quiet(block, "start")
        if tree is not None:
            for item in tree.children:
                self._item(item, robots, composites)
            return
        header = self.lines[block.first]
        head_text = self.text[header.start:header.end]
        m = _HEADER_RE.match(head_text)
        kind = m.group(1) if m else None
        if kind == "robot":
            head = self._try(block, "robot_head", header_only=True)
            name, name_range = self._recovered_name(head, m, header)
            members = []
            for child in layout.children(self.lines, block):
                sub = self._recover_member(child)
                if sub is not None:
                    members.append((self.base, sub))
            robots.append(self._robot_from_parts(name, name_range, block, members))
        elif kind == "compositeTask":
            head = self._try(block, "composite_head", header_only=True)
            name, name_range = self._recovered_name(head, m, header)
            params = ()
            if head is not None:
                params = self._params(head.children[2])
            tasks = []
            for child in layout.children(self.lines, block):
                t = self._recover_task(child)
                if t is not None:
                    tasks.append(t)
            composites.append(CompositeTask(name, self.file, self._block_range(block), name_range,
                                            params, tuple(tasks)))
        else:
            self._try(block, "start")  # reports the error at its exact place

    def _try_quiet(self, block: layout.Block, start_symbol: str) -> Tree | None:
        offset, fragment = self._fragment(block)
        self.base = offset
        try:
            tree, problems = _parse_fragment(fragment, start_symbol)
        except _Failure:
            return None
        self._layout(problems)
        return tree

    def _recovered_name(self, head: Tree | None, m: re.Match | None, header: layout.Line) -> tuple[str, Range]:
        if head is not None:
            tok = head.children[1]
            return str(tok), self.tok_range(tok)
        if m:
            start = header.start + m.start(2)
            return m.group(2), self.index.range(start, start + len(m.group(2)))
        return "?", self.index.range(header.start, header.end)

    def _block_range(self, block: layout.Block) -> Range:
        return self.index.range(self.lines[block.first].start, self.lines[block.last].end)

    def _recover_member(self, block: layout.Block) -> Tree | None:
        tree = self._try_quiet(block, "robot_member")
        if tree is not None:
            return tree
        header = self.text[self.lines[block.first].start:self.lines[block.first].end].strip()
        if header.startswith("PublishedData"):
            head = self._try(block, "published_head", header_only=True)
            topics = []
            for child in layout.children(self.lines, block):
                t = self._try(child, "topic")
                if t is not None:
                    topics.append((self.base, t))
            if head is not None:
                return Tree("recovered_published", topics)
            return None
        self._try(block, "robot_member")
        return None

    def _recover_task(self, block: layout.Block) -> Task | None:
        tree = self._try_quiet(block, "task")
        if tree is not None:
            return self._task(tree)
        head = self._try(block, "task_head", header_only=True)
        head_base = self.base
        refs = []
        for child in layout.children(self.lines, block):
            t = self._try(child, "action_ref")
            if t is not None:
                refs.append(self._action_ref(t))
        if head is None:
            return None
        self.base = head_base
        name_tok = head.children[1]
        return Task(str(name_tok), self._block_range(block), self.tok_range(name_tok), tuple(refs))

    # ----- tree → model
    def _item(self, item: Tree, robots: list, composites: list) -> None:
        if item.data == "robot":
            head = item.children[0]
            members = [(self.base, m) for m in item.children[1:]]
            robots.append(self._robot_from_parts(str(head.children[1]), self.tok_range(head.children[1]),
                                                 None, members, self.tree_range(item)))
        elif item.data == "composite_task":
            composites.append(self._composite(item))

    def _robot_from_parts(self, name: str, name_range: Range, block: layout.Block | None,
                          members: list[tuple[int, Tree]], whole: Range | None = None) -> Robot:
        published: list[PublishedTopic] = []
        setup: CodeBlock | None = None
        actions: list[SimpleAction] = []
        nodes: list[RosNode] = []
        saved = self.base
        for base, m in members:
            self.base = base
            kind = m.data
            if kind == "published_data":
                for t in m.children[1:]:
                    published.append(self._topic(t))
            elif kind == "recovered_published":
                for tbase, t in m.children:
                    self.base = tbase
                    published.append(self._topic(t))
            elif kind == "setup":
                setup = self._code(m.children[1], "python")
            elif kind == "simple_action":
                name_tok = m.children[1]
                params = self._params(m.children[2])
                code = self._code(m.children[3], "python")
                header = self.rng(m.meta.start_pos, m.children[2].meta.end_pos + 1)
                actions.append(SimpleAction(str(name_tok), params, code, self.tree_range(m),
                                            self.tok_range(name_tok), header, name))
            elif kind == "custom_node":
                name_tok = m.children[1]
                nodes.append(RosNode(str(name_tok), self.tree_range(m), self.tok_range(name_tok),
                                     code=self._code(m.children[2], "python")))
            elif kind == "provided_node":
                name_tok, exe, node, args, params_opt = m.children[1:6]
                params_block = None
                if params_opt.children and params_opt.children[0] is not None:
                    params_block = self._code(params_opt.children[0].children[1], "yaml")
                nodes.append(RosNode(str(name_tok), self.tree_range(m), self.tok_range(name_tok),
                                     executable=_unquote(exe), node_name=_unquote(node),
                                     arguments=_unquote(args) if args is not None else None,
                                     parameters=params_block, executable_range=self.tok_range(exe),
                                     node_name_range=self.tok_range(node)))
        self.base = saved
        rng = whole if whole is not None else self._block_range(block)
        return Robot(name, self.file, rng, name_range, tuple(published), setup, tuple(actions), tuple(nodes))

    def _topic(self, t: Tree) -> PublishedTopic:
        name_tok, topic_tok = t.children
        return PublishedTopic(str(name_tok), _unquote(topic_tok), self.tree_range(t),
                              self.tok_range(name_tok), self.tok_range(topic_tok))

    def _params(self, params: Tree) -> tuple[Parameter, ...]:
        return tuple(Parameter(str(tok), self.tok_range(tok)) for tok in params.children if tok is not None)

    def _code(self, block: Tree, language: str) -> CodeBlock:
        lines = [tok for tok in block.children if isinstance(tok, Token) and tok.type == "CODE_LINE"]
        first = self.index.position(self.base + lines[0].start_pos).line
        last = self.index.position(self.base + lines[-1].start_pos).line
        start = self.index.line_starts[first]
        end = self.index.line_end(last)
        raw = self.text[start:end]
        dedented, stripped = dedent(raw)
        return CodeBlock(language, raw, dedented, self.index.range(start, end), first, stripped)

    def _composite(self, item: Tree) -> CompositeTask:
        head = item.children[0]
        name_tok = head.children[1]
        tasks = tuple(self._task(t) for t in item.children[1:])
        return CompositeTask(str(name_tok), self.file, self.tree_range(item), self.tok_range(name_tok),
                             self._params(head.children[2]), tasks)

    def _task(self, t: Tree) -> Task:
        head = t.children[0]
        name_tok = head.children[1]
        refs = tuple(self._action_ref(r) for r in t.children[1:])
        return Task(str(name_tok), self.tree_range(t), self.tok_range(name_tok), refs)

    def _action_ref(self, r: Tree) -> ActionRef:
        name_tok = r.children[0]
        fields: dict = {"after": [], "after_ranges": [], "args": [], "arg_ranges": [],
                        "positional": [], "positional_ranges": []}
        for opt in r.children[1:]:
            if opt is None:
                continue
            kind = opt.data
            if kind == "id_opt":
                fields["id"] = _unquote(opt.children[1])
                fields["id_range"] = self.tok_range(opt.children[1])
            elif kind == "sync_opt":
                fields["sync"] = int(opt.children[1])
                fields["sync_range"] = self.tree_range(opt)
            elif kind == "after_opt":
                for s in opt.children[1:]:
                    if s is not None:
                        fields["after"].append(_unquote(s))
                        fields["after_ranges"].append(self.tok_range(s))
            elif kind in ("args_opt", "bare_value"):
                for s in opt.children:
                    if isinstance(s, Token) and s.type in ("STRING", "INT", "FLOAT"):
                        fields["args"].append(_unquote(s) if s.type == "STRING" else str(s))
                        fields["arg_ranges"].append(self.tok_range(s))
            elif kind == "positional":
                fields["positional"].append(str(opt.children[0]))
                fields["positional_ranges"].append(self.tok_range(opt.children[0]))
        # The parentheses: from after the name to the closing ')'.
        end = r.meta.end_pos
        colon = self.text.rfind(")", self.base + name_tok.end_pos, self.base + end)
        args_range = self.index.range(self.base + name_tok.end_pos, colon + 1 if colon != -1 else self.base + end)
        for key in ("after", "after_ranges", "args", "arg_ranges", "positional", "positional_ranges"):
            fields[key] = tuple(fields[key])
        return ActionRef(str(name_tok), self.tree_range(r), self.tok_range(name_tok), args_range=args_range,
                         **fields)


def _unquote(tok: Token) -> str:
    s = str(tok)
    if len(s) >= 2 and s[0] in "\"'" and s[-1] == s[0]:
        s = s[1:-1]
        if "\\" in s:
            s = re.sub(r"\\(.)", r"\1", s)
    return s


def dedent(raw: str) -> tuple[str, tuple[int, ...]]:
    """Remove a block's common indentation. Returns the text and, per line, how many characters were
    removed. Blank lines become empty. If every line shares the same literal prefix (the usual case:
    all tabs, or all spaces) exactly that prefix goes, so Python sees the author's own indentation;
    otherwise lines are cut at the smallest visual width."""
    lines = raw.split("\n")
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    content = [ln for ln in lines if ln.strip()]
    if not content:
        return "", tuple(0 for _ in lines)
    prefixes = [leading_whitespace(ln) for ln in content]
    common = prefixes[0]
    for p in prefixes[1:]:
        while not p.startswith(common):
            common = common[:-1]
    min_width = min(indent_width(p) for p in prefixes)
    out, stripped = [], []
    for ln in lines:
        if not ln.strip():
            out.append("")
            stripped.append(0)
        elif indent_width(common) == min_width:
            out.append(ln[len(common):].rstrip())
            stripped.append(len(common))
        else:
            cut, width = 0, 0
            while cut < len(ln) and ln[cut] in " \t" and width < min_width:
                width = indent_width(ln[: cut + 1])
                cut += 1
            out.append(ln[cut:].rstrip())
            stripped.append(cut)
    return "\n".join(out), tuple(stripped)


def parse_document(file: str, text: str) -> Document:
    """Parse one document. Never raises on user input: problems are in `Document.diagnostics`."""
    builder = _Builder(file, text)
    return builder.parse()
