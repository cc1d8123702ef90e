"""Checks: embedded code (per document) and cross-references (per workspace)."""

from __future__ import annotations

import ast
import difflib
import re
import warnings
from functools import lru_cache
from collections import defaultdict
from typing import TYPE_CHECKING, Iterator

import yaml

from .diagnostics import Diagnostic, Related, Severity, diag
from .model import CodeBlock, CompositeTask, Document
from .incremental import shared_ends
from .parser import without_collection
from .text import TAB_WIDTH, Position, Range, real_line

if TYPE_CHECKING:
    from .workspace import Workspace


# ---------------------------------------------------------------------------- embedded code

def _code_range(block: CodeBlock, line0: int, col0: int, line1: int | None = None, col1: int | None = None) -> Range:
    """A range in the .tdl file from (line, column) positions in `block.dedented`, clamped to the
    lines' text (Python and YAML report errors at the end of input one past the last character)."""
    lines = block.dedented.split("\n")

    def clamp(line: int, col: int) -> tuple[int, int]:
        line = max(0, min(line, len(lines) - 1))
        return line, max(0, min(col, len(lines[line])))

    line0, col0 = clamp(line0, col0)
    sl, sc = block.source_position(line0, col0)
    if line1 is None or col1 is None:
        el, ec = block.source_position(line0, min(col0 + 1, len(lines[line0])))
    else:
        el, ec = block.source_position(*clamp(line1, col1))
        if (el, ec) <= (sl, sc):
            el, ec = block.source_position(line0, min(col0 + 1, len(lines[line0])))
    return Range(Position(sl, sc), Position(el, ec))


@lru_cache(maxsize=8192)
def python_syntax_error(source: str) -> tuple[str, int, int, int | None, int | None] | None:
    """The first syntax error of `source` as (message, line, column, end line, end column), 0-based,
    or None. Cached by text: while a user types, only the edited block is parsed again."""
    try:
        if _warnings_ignored:  # inside _check_python_blocks: its one catch_warnings covers this parse
            ast.parse(source)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # invalid escape sequences etc. are Python's business
                ast.parse(source)
    except SyntaxError as e:
        if e.lineno is None and "\0" in source:  # "cannot contain null bytes": point at the first one
            return _null_byte(str(e.msg or e), source)
        line = (e.lineno or 1) - 1
        end_line = (e.end_lineno - 1) if e.end_lineno else None
        end_col = (e.end_offset - 1) if e.end_offset and e.end_offset > 0 else None
        col = max((e.offset or 1) - 1, 0)
        if isinstance(e, IndentationError):
            # CPython's offsets for indentation errors point into (or past) the whitespace: mark the
            # statement whose indentation is wrong instead, from its first character.
            lines = source.split("\n")
            if 0 <= line < len(lines) and lines[line].strip():
                text = lines[line]
                col = len(text) - len(text.lstrip(" \t\f"))
                end_line, end_col = line, len(text.rstrip())
        return (e.msg or "invalid syntax", line, col, end_line, end_col)
    except (ValueError, RecursionError, MemoryError) as e:  # e.g. null bytes (older Pythons), absurd nesting
        if "\0" in source:
            return _null_byte(str(e), source)
        return (str(e), 0, 0, None, None)
    return None


def _null_byte(message: str, source: str) -> tuple[str, int, int, int, int]:
    nul = source.find("\0")
    line = source.count("\n", 0, nul)
    col = nul - (source.rfind("\n", 0, nul) + 1)
    return (message, line, col, line, col + 1)


def check_python(block: CodeBlock, file: str) -> list[Diagnostic]:
    """TDL201: a syntax error in a Python block, at its exact place in the .tdl file.

    `ast.parse` is used (not `compile`): a simple action is a function body, so `return` is legal.
    """
    error = python_syntax_error(block.dedented)
    if error is None:
        return []
    msg, line, col, end_line, end_col = error
    return [diag("TDL201", f"Python: {msg}", file, _code_range(block, line, col, end_line, end_col))]


def yaml_source(block: CodeBlock) -> str:
    """The YAML text of a Parameters block: tabs in indentation (illegal in YAML) become spaces."""
    out = []
    for ln in block.dedented.split("\n"):
        body = ln.lstrip("\t ")
        lead = ln[: len(ln) - len(body)]
        out.append(lead.replace("\t", "    ") + body)
    return "\n".join(out)


def load_parameters(block: CodeBlock) -> tuple[object, str | None, tuple[int, int] | None]:
    """Parse a Parameters block. Returns (value, error message, error (line, column) in `dedented`)."""
    try:
        return yaml.safe_load(yaml_source(block)), None, None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = (mark.line, mark.column) if mark else (0, 0)
        return None, f"{e.problem or e.context or 'invalid YAML'}", where
    except yaml.YAMLError as e:
        return None, str(e), (0, 0)
    except RecursionError:
        return None, YAML_TOO_DEEP, (0, 0)


@lru_cache(maxsize=4096)
def _yaml_problem(source: str) -> tuple[str | None, tuple[int, int] | None, bool]:
    """(error, where, whether the value is a mapping or empty) of a YAML text; cached by text, so
    that typing elsewhere in a file does not parse its Parameters blocks again."""
    try:
        value = yaml.safe_load(source)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = (mark.line, mark.column) if mark else (0, 0)
        return f"{e.problem or e.context or 'invalid YAML'}", where, False
    except yaml.YAMLError as e:
        return str(e), (0, 0), False
    except RecursionError:  # PyYAML's parser and composer recurse once per nesting level
        return YAML_TOO_DEEP, (0, 0), False
    return None, None, value is None or isinstance(value, dict)


YAML_TOO_DEEP = "nested too deeply to be read"


def check_yaml(block: CodeBlock, file: str) -> list[Diagnostic]:
    error, where, mapping = _yaml_problem(yaml_source(block))
    if error is not None:
        line, col = where or (0, 0)
        lines = block.dedented.split("\n")
        line = min(line, len(lines) - 1)
        # Map the column back through the tab expansion of yaml_source.
        raw = lines[line]
        lead = raw[: len(raw) - len(raw.lstrip("\t "))]
        expanded = lead.replace("\t", "    ")
        if col <= len(expanded):
            c, w = 0, 0
            while c < len(lead) and w < col:
                w += 4 if lead[c] == "\t" else 1
                c += 1
            col = c
        else:
            col = col - len(expanded) + len(lead)
        return [diag("TDL202", f"YAML: {error}", file, _code_range(block, line, col))]
    if not mapping:
        return [diag("TDL202", "YAML: parameters must be a mapping of names to values", file,
                     Range(Position(*block.source_position(0, 0)), block.range.end))]
    return []


NODE_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
TOPIC_TOKEN_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$|^\{[A-Za-z_][A-Za-z0-9_]*\}$")
PACKAGE_RE = re.compile(r"^[a-z][a-z0-9_]*$")


def topic_name_problem(name: str) -> str | None:
    """Why `name` is not a valid ROS 2 topic name (design.ros2.org/articles/topic_and_service_names)."""
    if not name:
        return "must not be empty"
    if name.endswith("/"):  # "/" too: that is a namespace, not a topic
        return "must not end with '/'"
    if "//" in name:
        return "must not contain '//'"
    body = name
    if body.startswith("~"):
        body = body[1:]
        if body and not body.startswith("/"):
            return "'~' must be followed by '/'"
    body = body.lstrip("/")
    for token in body.split("/"):
        if not token:
            continue
        if token[0].isdigit():
            return f"token {token!r} must not start with a digit"
        if not TOPIC_TOKEN_RE.match(token):
            return f"token {token!r} may only hold letters, digits and '_'"
    return None


def _duplicates(items, where: str, kind: str, f: str, out: list[Diagnostic]) -> None:
    """TDL101 for every item whose name an earlier item of the same list already has."""
    seen: dict[str, object] = {}
    for item in items:
        if item.name in seen:
            out.append(diag("TDL101", f"{kind} {item.name!r} is defined twice {where}", f, item.name_range,
                            related=(Related(f, seen[item.name].name_range, "first definition"),)))
        else:
            seen[item.name] = item


MAX_FILE_NAME = 255
"""Bytes in one file name (NAME_MAX of Linux and macOS file systems)."""
# The longest file name `tdl build` derives from each kind of name (see generator/viewmodel.py):
# launch/<robot>.launch.yaml, <package>/nodes/<node>.py, config/<node name>.yaml.
_NAME_FILES = {"robot": ".launch.yaml", "rosNode": ".py", "node": ".yaml"}


def _name_too_long(kind: str, name: str, file: str, rng) -> Diagnostic | None:
    """TDL401 (the generator's code for names its packages cannot hold, reported by `tdl check` too):
    a name whose generated file name would exceed `MAX_FILE_NAME` bytes."""
    suffix = _NAME_FILES[kind]
    size = len(name.encode("utf-8", "surrogatepass"))
    limit = MAX_FILE_NAME - len(suffix)
    if size <= limit:
        return None
    return Diagnostic("TDL401", Severity.ERROR, f"{kind} name is too long for the file `tdl build` makes of it "
                      f"('…{suffix}'): {size} bytes, at most {limit}", file, rng)


_warnings_ignored = False


def _check_python_blocks(robots) -> None:
    """Fill python_syntax_error's cache for every Python block of `robots` under one catch_warnings
    (entering it costs about as much as parsing a small block: once per block made a cold check of a
    large workspace half as slow again)."""
    global _warnings_ignored
    sources = [b.dedented for r in robots for b in r.code_blocks() if b.language == "python"]
    if len(sources) < 2 or _warnings_ignored:
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _warnings_ignored = True
        try:
            for source in sources:
                python_syntax_error(source)
        finally:
            _warnings_ignored = False


# file -> (robots, [(robot, its diagnostics)], ...) of the last check_document of that file, when an editor
# asked for it (`remember_robot_checks`): a robot object the incremental parser handed out again (its
# block's text unchanged, at the same lines) is not checked again. Off by default: a one-shot check
# would only pay its memory.
_ROBOT_CHECKS: dict[str, tuple] | None = None


def remember_robot_checks(on: bool = True) -> None:
    """Keep each robot's per-document diagnostics for the next version of its file (the language
    server: a keystroke in a 5 MB file re-checks the robot typed in, not 7000 of them)."""
    global _ROBOT_CHECKS
    _ROBOT_CHECKS = {} if on else None


@without_collection
def check_document(doc: Document, moved=None) -> list[Diagnostic]:
    """Per-document checks that need no other file: embedded code, ROS names, duplicates in a robot.
    `moved` (an incremental.Moved of the robots): the robots an edit above them only moved, whose
    remembered diagnostics are moved with them."""
    f = doc.file
    memo = _ROBOT_CHECKS
    if memo is None:
        _check_python_blocks(doc.robots)
        out: list[Diagnostic] = []
        for robot in doc.robots:
            out.extend(_check_robot(doc, robot, f))
    else:
        out = _remembered_robot_checks(doc, memo, moved)
    for ct in doc.composite_tasks:
        _duplicates(ct.tasks, f"in composite task {ct.name!r}", "task", f, out)
    return out


def _remembered_robot_checks(doc: Document, memo: dict, moved=None) -> list[Diagnostic]:
    """check_document's robot part with the file's last results (memo[file]: its robots, a (robot,
    diagnostics) per robot, their diagnostics concatenated, and how many the robots before each hold):
    the robots both versions start and end with (the same objects, incremental.shared_ends) keep their
    part of the list, sliced; only those between are looked up by identity or checked. A keystroke in
    a document of 60k robots reads one, not all of them. The robots at the end that an edit above
    them moved (`moved`, incremental.moved_ends) keep their diagnostics, moved by as many lines."""
    from .incremental import _fast_shift, moved_ends

    f = doc.file
    robots = doc.robots
    last = memo.get(f)
    if last is None:
        old_robots, old_hits, old_out, old_cum, i, j, dl = (), [], [], [0], 0, 0, 0
    else:
        old_robots, old_hits, old_out, old_cum = last
        i, j, dl = moved_ends(moved, old_robots, robots)
    n, m = len(old_robots), len(robots)
    known = {id(h[0]): h for h in old_hits[i:n - j]}
    mid = robots[i:m - j]
    _check_python_blocks([r for r in mid if (hit := known.get(id(r))) is None or hit[0] is not r])
    hits, out, cum = old_hits[:i], old_out[:old_cum[i]], old_cum[:i + 1]
    c = cum[-1]
    for robot in mid:
        hit = known.get(id(robot))
        if hit is None or hit[0] is not robot:
            hit = (robot, _check_robot(doc, robot, f))
        hits.append(hit)
        out.extend(hit[1])
        c += len(hit[1])
        cum.append(c)
    if dl:  # the robots at the end moved: their diagnostics too
        tail = [(r, [_fast_shift(d, dl) for d in h[1]] if h[1] else h[1]) for r, h in zip(robots[m - j:], old_hits[n - j:])]
        hits.extend(tail)
        out.extend(d for _, ds in tail for d in ds)
    else:
        hits.extend(old_hits[n - j:])
        out.extend(old_out[old_cum[n - j]:])
    d = c - old_cum[n - j]
    cum.extend(old_cum[n - j + 1:] if d == 0 else [x + d for x in old_cum[n - j + 1:]])
    if len(memo) > 256 and f not in memo:
        memo.clear()
    memo[f] = (robots, hits, out, cum)
    return list(out)  # (the caller appends to it)


def _check_robot(doc: Document, robot, f: str) -> list[Diagnostic]:
    """check_document's checks of one robot (its loop body, unchanged)."""
    out: list[Diagnostic] = []
    if not NODE_NAME_RE.match(robot.name):
        out.append(diag("TDL203", f"robot name {robot.name!r} is not a valid ROS 2 namespace", f, robot.name_range))
    too_long = _name_too_long("robot", robot.name, f, robot.name_range)
    if too_long:
        out.append(too_long)
    for node in robot.ros_nodes:
        too_long = (_name_too_long("rosNode", node.name, f, node.name_range) if node.is_custom else
                    _name_too_long("node", node.node_name, f, node.node_name_range)
                    if node.parameters is not None and node.node_name else None)
        if too_long:
            out.append(too_long)
    if robot.setup:
        out.extend(check_python(robot.setup, f))
    _duplicates(robot.simple_actions, f"in robot {robot.name!r}", "simple action", f, out)
    out.extend(_second_setup(doc, robot))
    _duplicates(robot.ros_nodes, f"in robot {robot.name!r}", "ROS node", f, out)
    for action in robot.simple_actions:
        names: dict[str, object] = {}
        for p in action.parameters:
            if p.name in names:
                out.append(diag("TDL101", f"parameter {p.name!r} appears twice", f, p.range,
                                related=(Related(f, names[p.name].range, "first definition"),)))
            names.setdefault(p.name, p)
        if action.code:
            out.extend(check_python(action.code, f))
    for node in robot.ros_nodes:
        if node.is_custom:
            if not NODE_NAME_RE.match(node.name):
                out.append(diag("TDL203", f"{node.name!r} is not a valid ROS 2 node name", f, node.name_range))
            if node.code:
                out.extend(check_python(node.code, f))
        else:
            if not PACKAGE_RE.match(node.name):
                out.append(diag("TDL203", f"{node.name!r} is not a valid ROS 2 package name "
                                          "(lower case letters, digits and '_', starting with a letter)",
                                f, node.name_range))
            if node.node_name is not None and not NODE_NAME_RE.match(node.node_name):
                out.append(diag("TDL203", f"{node.node_name!r} is not a valid ROS 2 node name "
                                          "(letters, digits and '_', not starting with a digit)",
                                f, node.node_name_range))
            if node.parameters:
                out.extend(check_yaml(node.parameters, f))
    for topic in robot.published_data:
        problem = topic_name_problem(topic.topic)
        if problem:
            out.append(diag("TDL203", f"topic {topic.topic!r} is not a valid ROS 2 topic name: {problem}",
                            f, topic.topic_range))
    return out


_SETUP_RE = re.compile(r"[ \t\f]*setup[ \t]*:[ \t]*(?:#.*)?\r?$")


@lru_cache(maxsize=4)
def _split_lines(text: str) -> list[str]:
    return text.split("\n")


class _Shifted:
    """A text's lines indexed by model line, for lines of one block (text line = model line + shift)."""

    __slots__ = ("lines", "shift")

    def __init__(self, lines: list[str], shift: int) -> None:
        self.lines, self.shift = lines, shift

    def __getitem__(self, n: int) -> str:
        return self.lines[n + self.shift]


def _second_setup(doc: Document, robot) -> list[Diagnostic]:
    """TDL101 for a second `setup:` of a robot: the model keeps one, so the other would be lost."""
    if robot.setup is None:
        return []
    code: set[int] = set()  # lines inside code blocks: a `setup:` there is Python's business
    for b in robot.code_blocks():
        code.update(range(b.first_line, b.first_line + len(b.stripped)))
    text_lines = _split_lines(doc.text)  # once per document, not once per robot (that was quadratic)
    at = robot.range.start.line
    shift = real_line(doc.line_map, at) - at  # text line - model line (one robot is one block)
    lines = _Shifted(text_lines, shift)
    headers = [n for n in range(at, min(robot.range.end.line + 1, len(text_lines) - shift))
               if n not in code and _SETUP_RE.match(lines[n])]
    out = []
    for n in headers[1:]:
        col = len(lines[n]) - len(lines[n].lstrip(" \t\f"))
        first = headers[0]
        fcol = len(lines[first]) - len(lines[first].lstrip(" \t\f"))
        out.append(diag("TDL101", f"robot {robot.name!r} has a second setup: block (a robot has one: only the last "
                                  "is used; put its code in one)", doc.file, Range(Position(n, col), Position(n, col + 5)),
                        related=(Related(doc.file, Range(Position(first, fcol), Position(first, fcol + 5)),
                                         "first definition"),)))
    return out


def _indent_kind(line: str) -> str:
    lead = line[: len(line) - len(line.lstrip(" \t"))]
    return "" if not lead else "tab" if set(lead) == {"\t"} else "space" if set(lead) == {" "} else "mixed"


def explain_indentation(doc: Document, diagnostics: list[Diagnostic]) -> list[Diagnostic]:
    """`diagnostics`, where an error sits on a line indented with tabs while the line above it uses
    spaces (or the reverse), said in so many words: its TDL002 gets the explanation, and a line with
    another error (the parse or Python went wrong there) gets a TDL002 of its own. A tab counts as
    TAB_WIDTH columns, which is rarely what the author saw."""
    text = doc.text
    if not (("\n\t" in text or text.startswith("\t")) and ("\n " in text or text.startswith(" "))):
        return diagnostics  # no line indented with tabs, or none with spaces: nothing to explain
    errors = {d.range.start.line for d in diagnostics if d.is_error and "tab" not in d.message}
    if not errors:
        return diagnostics
    lines = text.split("\n")
    line_map = doc.line_map  # (model lines: `why` and the diagnostics; the text's: lines)
    why: dict[int, str] = {}
    text_line: dict[int, int] = {}
    for m in sorted(errors):
        n = text_line[m] = real_line(line_map, m)
        if not 0 < n < len(lines):
            continue
        kind = _indent_kind(lines[n])
        if kind not in ("tab", "space"):
            continue
        k = n - 1  # the nearest line above with code (scanning back, not copying lines[:n]: linear)
        while k >= 0 and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
            k -= 1
        above = lines[k] if k >= 0 else None
        other = _indent_kind(above) if above is not None else ""
        if other in ("tab", "space") and other != kind:
            tabs, spaces = ("tabs", "spaces") if kind == "tab" else ("spaces", "tabs")
            why[m] = (f"this line is indented with {tabs} but the line above it with {spaces}: indent a file "
                      f"with one or the other (a tab counts as {TAB_WIDTH} columns)")
    if not why:
        return diagnostics
    out = []
    explained = set()
    for d in diagnostics:
        n = d.range.start.line
        if n in why and d.code == "TDL002" and n not in explained:
            d = Diagnostic(d.code, d.severity, f"{d.message}; {why[n]}", d.file, d.range, d.related, d.data)
            explained.add(n)
        out.append(d)
    for n, message in why.items():
        if n not in explained:
            body = lines[text_line[n]].rstrip("\r")
            lead = len(body) - len(body.lstrip(" \t"))
            out.append(diag("TDL002", message, doc.file, Range(Position(n, lead), Position(n, len(body.rstrip())))))
    return out


# ---------------------------------------------------------------------------- cross-references

_NEEDS_ROBOTS = frozenset({"TDL102", "TDL103", "TDL107", "TDL108"})


def _accepts(action_arity: int, ref_count: int) -> bool:
    return action_arity == ref_count


@without_collection
def check_workspace(ws: "Workspace") -> list[Diagnostic]:
    """Checks that relate files: duplicates across files, references, allocation feasibility."""
    out: list[Diagnostic] = []
    # TDL101 robots and composite tasks across the workspace
    for kind, groups in (("robot", ws.robots_by_name), ("composite task", ws.composites_by_name)):
        for name, items in groups.items():
            for dup in items[1:]:
                first = items[0]
                out.append(diag("TDL101", f"{kind} {name!r} is defined more than once", dup.file, dup.name_range,
                                related=(Related(first.file, first.name_range, "first definition"),)))
    if not ws.robots():
        # A task file checked without any robot file: one note, not a "no robot implements" per reference.
        composites = ws.composite_tasks()
        for ct in composites:
            out.extend(d for d in ws.composite_diagnostics(ct) if d.code not in _NEEDS_ROBOTS)
        refs = sum(1 for ct in composites for _ in ct.refs())
        if refs:
            first = composites[0]
            out.append(diag("TDL111", f"no robot file in this workspace: the {refs} reference(s) to simple "
                                      "actions are not checked (check the project's folder, or add its robot "
                                      "files)", first.file, first.name_range))
        return out
    out.extend(ws.all_composite_diagnostics())
    # TDL301 unused actions (only meaningful when the workspace defines tasks at all)
    if any(True for _ in ws.composite_tasks()):
        out.extend(ws.unused_action_diagnostics())
    return out


def unused_actions(robot, used) -> list[Diagnostic]:
    """TDL301 for each simple action of `robot` whose name is not in `used` (the referenced names)."""
    return [diag("TDL301", f"simple action {action.name!r} is used by no task", robot.file, action.name_range)
            for action in robot.simple_actions if action.name not in used]


def check_composite(ws: "Workspace", ct: CompositeTask) -> list[Diagnostic]:
    """Every check of one composite task (structure first, then its references to the robots)."""
    return check_composite_structure(ct) + check_composite_references(ws, ct)


SUGGEST_POOL = 300
"""A "did you mean" compares a word with at most this many candidates (those nearest in length)."""
SUGGEST_BUDGET = 300_000
"""Comparisons one Suggester may make in all (about 0.7 s); then words get no suggestion."""


class Suggester:
    """difflib's close matches for "did you mean", bounded so that a file full of unknown names stays
    linear: each word is looked up once (memoized), against at most SUGGEST_POOL candidates nearest to
    it in length, within a budget of comparisons; past the budget a word gets no suggestion. Below
    SUGGEST_POOL candidates the result is exactly difflib.get_close_matches over all of them."""

    def __init__(self, candidates, cutoff: float, budget: int = SUGGEST_BUDGET) -> None:
        self.cutoff = cutoff
        self.pool = sorted(set(candidates), key=lambda c: (len(c), c))
        self.lengths = [len(c) for c in self.pool]
        self.memo: dict[str, list[str]] = {}
        self.left = budget

    def __call__(self, word: str, n: int = 3) -> list[str]:
        found = self.memo.get(word)
        if found is not None:
            return found
        pool = self.pool
        if len(pool) > SUGGEST_POOL:
            import bisect
            i = bisect.bisect_left(self.lengths, len(word))
            lo = max(0, min(i - SUGGEST_POOL // 2, len(pool) - SUGGEST_POOL))
            pool = pool[lo:lo + SUGGEST_POOL]
        if len(pool) > self.left:
            return []
        self.left -= len(pool)
        found = self.memo[word] = difflib.get_close_matches(word, pool, n=n, cutoff=self.cutoff)
        return found


def check_composite_structure(ct: CompositeTask) -> list[Diagnostic]:
    """TDL104/105/106/109/110: what a composite task says about itself; no robot is involved."""
    out: list[Diagnostic] = []
    f = ct.file
    ids: dict[str, object] = {}
    for _, ref in ct.refs():
        if ref.id is not None:
            if ref.id in ids:
                out.append(diag("TDL105", f"id {ref.id!r} is used twice in composite task {ct.name!r}", f,
                                ref.id_range, related=(Related(f, ids[ref.id].id_range, "first use"),)))
            else:
                ids[ref.id] = ref
    suggest = None
    # (a reference's ranges are read only for a diagnostic: the parser may make them when first read)
    for _, ref in ct.refs():
        for i, after in enumerate(ref.after):
            if after not in ids:
                if suggest is None:  # a budget in proportion to the composite task: linear in all
                    suggest = Suggester(ids, 0.5, budget=max(20_000, 20 * len(ids)))
                close = suggest(after)
                hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
                out.append(diag("TDL104", f"after({after!r}) names no id in composite task {ct.name!r}{hint}",
                                f, ref.after_ranges[i], data={"suggestions": close}))
    params = {p.name for p in ct.parameters}
    for _, ref in ct.refs():
        for i, name in enumerate(ref.positional):
            if name not in params:
                known = ", ".join(p.name for p in ct.parameters) or "none"
                out.append(diag("TDL110", f"{name!r} is not a parameter of composite task {ct.name!r} "
                                          f"(its parameters: {known})", f, ref.positional_ranges[i]))
    out.extend(_check_sync(ct))
    out.extend(_check_cycles(ct))
    return out


def check_composite_references(ws: "Workspace", ct: CompositeTask) -> list[Diagnostic]:
    """TDL102/103/107/108: whether the robots of the workspace can perform the composite task."""
    out: list[Diagnostic] = []
    f = ct.file
    for task, ref in ct.refs():
        impls = ws.implementations(ref.name)
        if not impls:
            close = ws.close_action_names(ref.name)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            out.append(diag("TDL102", f"no robot implements simple action {ref.name!r}{hint}", f, ref.name_range,
                            data={"name": ref.name, "suggestions": close,
                                  "arguments": list(ref.positional) or [f"arg{i + 1}" for i in range(len(ref.args))]}))
        elif not ws.implements(ref.name, ref.argument_count):
            sigs = sorted({f"{a.signature} in {r.name}" for r, a in impls})
            out.append(diag("TDL103", f"{ref.name!r} is given {ref.argument_count} argument(s), but every "
                                      f"implementation takes another number: {', '.join(sigs)}",
                            f, ref.args_range or ref.name_range))
    out.extend(_check_allocatable(ws, ct))
    return out


def _check_sync(ct: CompositeTask) -> list[Diagnostic]:
    out = []
    groups: dict[int, list] = defaultdict(list)
    for task, ref in ct.refs():
        if ref.sync is not None:
            groups[ref.sync].append((task, ref))
    for n, members in groups.items():
        if len(members) == 1:
            out.append(diag("TDL109", f"sync({n}) has a single member: nothing to synchronise with",
                            ct.file, members[0][1].sync_range))
        per_task: dict[str, list] = defaultdict(list)
        for task, ref in members:
            per_task[task.name].append(ref)
        for task_name, refs in per_task.items():
            for ref in refs[1:]:
                out.append(diag("TDL109", f"sync({n}) appears twice in task {task_name!r}: one robot cannot "
                                          "wait for itself", ct.file, ref.sync_range, severity=Severity.ERROR))
    return out


def _check_cycles(ct: CompositeTask) -> list[Diagnostic]:
    """TDL106: the `after` edges, each task's sequence, and sync groups (merged nodes) form a cycle."""
    pairs = list(ct.refs())
    refs = [ref for _, ref in pairs]
    by_id = {r.id: i for i, r in enumerate(refs) if r.id is not None}
    # The usual composite task, answered at once: no sync group of two, and every `after` names an
    # earlier reference; then every edge (each task's sequence, each after) runs forward in source
    # order, and there is no cycle for the search below to find.
    syncs = [r.sync for r in refs if r.sync is not None]
    if len(syncs) == len(set(syncs)) and all(by_id[a] < i for i, r in enumerate(refs) for a in r.after if a in by_id):
        return []
    return _cycle_search(ct)


def _cycle_search(ct: CompositeTask) -> list[Diagnostic]:
    """`_check_cycles` without its quick answer (the tests compare the two)."""
    pairs = list(ct.refs())
    refs = [ref for _, ref in pairs]
    by_id = {r.id: i for i, r in enumerate(refs) if r.id is not None}
    task_of = {id(ref): task.name for task, ref in pairs}
    index = {id(r): i for i, r in enumerate(refs)}
    parent = list(range(len(refs)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    by_sync: dict[int, int] = {}
    for i, r in enumerate(refs):
        if r.sync is not None:
            if r.sync in by_sync:
                parent[find(i)] = find(by_sync[r.sync])
            else:
                by_sync[r.sync] = i
    edges: dict[int, set[int]] = defaultdict(set)
    for task in ct.tasks:
        for a, b in zip(task.actions, task.actions[1:]):
            u, v = find(index[id(a)]), find(index[id(b)])
            if u != v:
                edges[u].add(v)
    for i, r in enumerate(refs):
        for after in r.after:
            if after in by_id:
                u, v = find(by_id[after]), find(i)
                if u != v:
                    edges[u].add(v)
                else:
                    edges[u].add(u)
    # Find one cycle with an iterative DFS.
    color: dict[int, int] = {}
    for root in sorted({find(i) for i in range(len(refs))}):
        if color.get(root):
            continue
        stack = [(root, iter(sorted(edges.get(root, ()))))]
        path = [root]
        color[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                color[node] = 2
                stack.pop()
                path.pop()
                continue
            if color.get(nxt) == 1:
                cycle = set(path[path.index(nxt):])
                members = [refs[j] for j in range(len(refs)) if find(j) in cycle]
                names = ", ".join(f"{m.name}" + (f'(id="{m.id}")' if m.id else "") + f" in task {task_of[id(m)]!r}"
                                  for m in members)
                first = members[0]
                return [diag("TDL106", f"dependency cycle in composite task {ct.name!r}: {names} wait for each "
                                       "other (the mission would deadlock)", ct.file, first.range,
                             related=tuple(Related(ct.file, m.range, "part of the cycle") for m in members[1:]))]
            if not color.get(nxt):
                color[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(sorted(edges.get(nxt, ())))))
    return []


def max_matching(options: list[list[str]]) -> int:
    """Size of a maximum matching of tasks (rows) to distinct robots: Hopcroft-Karp, iterative (no
    recursion however long an augmenting path is), O(E·√V), after a greedy start."""
    n = len(options)
    match_row: list[str | None] = [None] * n
    owner: dict[str, int] = {}
    for i, opts in enumerate(options):  # greedy: most rows find a free robot at once
        for r in opts:
            if r not in owner:
                owner[r] = i
                match_row[i] = r
                break
    inf = n + 1
    while True:
        # BFS from the free rows: layers of rows reachable through alternating paths.
        dist = [inf] * n
        queue = [i for i in range(n) if match_row[i] is None]
        for i in queue:
            dist[i] = 0
        found = False
        head = 0
        while head < len(queue):
            i = queue[head]
            head += 1
            for r in options[i]:
                j = owner.get(r)
                if j is None:
                    found = True
                elif dist[j] == inf:
                    dist[j] = dist[i] + 1
                    queue.append(j)
        if not found:
            break
        # DFS along the layers from each free row, with an explicit stack.
        progress = False
        pos = [0] * n
        for root in range(n):
            if match_row[root] is not None:
                continue
            stack = [root]
            while stack:
                i = stack[-1]
                opts = options[i]
                advanced = False
                while pos[i] < len(opts):
                    r = opts[pos[i]]
                    pos[i] += 1
                    j = owner.get(r)
                    if j is None:
                        # augment along the stack: each row takes the robot it went through
                        for k in range(len(stack) - 1, -1, -1):
                            row = stack[k]
                            r_k = r if k == len(stack) - 1 else options[row][pos[row] - 1]
                            owner[r_k] = row
                            match_row[row] = r_k
                        stack.clear()
                        progress = advanced = True
                        break
                    if dist[j] == dist[i] + 1:
                        stack.append(j)
                        advanced = True
                        break
                if not advanced:
                    dist[i] = inf  # a dead end for this phase
                    stack.pop()
        if not progress:
            break
    return sum(1 for r in match_row if r is not None)


def _check_allocatable(ws: "Workspace", ct: CompositeTask) -> list[Diagnostic]:
    out = []
    options = []
    for task in ct.tasks:
        names = ws.capable_robot_names(task)  # (tasks with the same actions share one tuple)
        options.append(names)
        # Only when each action on its own has an implementation taking its arguments (otherwise
        # TDL102 or TDL103 already says what is wrong).
        if not names and task.actions and all(ws.implements(r.name, r.argument_count) for r in task.actions):
            out.append(diag("TDL107", f"no single robot implements every action of task {task.name!r} "
                                      f"({', '.join(sorted({r.name for r in task.actions}))})",
                            ct.file, task.name_range))
    if all(options) and ct.tasks:
        k = len(ct.tasks)
        # A task that k robots can do always finds one free, whatever the others took (at most k-1):
        # only the others need the matching.
        narrow = [o for o in options if len(o) < k]
        m = max_matching(narrow) + (k - len(narrow))
        if m < k:
            out.append(diag("TDL108", f"composite task {ct.name!r} needs {k} robots at once, but at most {m} "
                                      "distinct robots can fill its tasks", ct.file, ct.name_range))
    return out




def all_code_blocks(doc: Document) -> Iterator[CodeBlock]:
    """Every embedded block of a document, robot by robot."""
    for r in doc.robots:
        yield from r.code_blocks()
