"""The semantic model of TDL documents: frozen dataclasses, every element with its source range.

`range` spans the whole element; `name_range` just its name (what go-to-definition jumps to).
A parser's fast path may leave an object's ranges to be made when first read (`_LazyRanges`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .diagnostics import Diagnostic
from .text import LineMap, Range


class _LazyRanges:
    """Base of the model classes whose ranges the parser can leave to be made on first read: a task
    file has thousands of action references with six ranges each, and checking a valid workspace reads
    none of them. Such an object is made with the fields named in its class's `_LAZY` unset and
    `_lazy` = (function, arguments); the first read of any of them stores function(*arguments), the
    values of all `_LAZY` fields in order. Every other way of reading an object (equality, hashing,
    repr, copies, pickles, dataclasses.replace) reads its fields too, so it sees exactly what eager
    construction makes; an object made by its constructor has every field set and never gets here."""

    __slots__ = ("_lazy",)
    _LAZY: tuple[str, ...] = ()

    def __getattr__(self, name: str):  # only called when a field is unset (or there is no such attribute)
        cls = type(self)
        if name in cls._LAZY:
            try:
                lazy = _LAZY_SLOT.__get__(self, cls)
            except AttributeError:
                lazy = None
            if lazy is not None:
                make, args = lazy
                for key, value in zip(cls._LAZY, make(*args)):
                    object.__setattr__(self, key, value)
                object.__setattr__(self, "_lazy", None)
                return object.__getattribute__(self, name)
        raise AttributeError(f"{cls.__name__!r} object has no attribute {name!r}")


_LAZY_SLOT = _LazyRanges.__dict__["_lazy"]


@dataclass(frozen=True, slots=True)
class CodeBlock:
    """A Python (setup, simple action, custom node) or YAML (Parameters) block, kept verbatim.

    `text` is the block exactly as written; `dedented` has the block's common indentation removed
    (what Python or YAML sees). Line i of `dedented` is source line `first_line + i`, and its column c
    is source column `c + stripped[i]`.
    """

    language: str  # "python" | "yaml"
    text: str
    dedented: str
    range: Range
    first_line: int
    stripped: tuple[int, ...]

    def source_position(self, line: int, column: int) -> tuple[int, int]:
        """Source (line, column) of a 0-based (line, column) in `dedented`."""
        line = max(0, min(line, len(self.stripped) - 1)) if self.stripped else 0
        return self.first_line + line, column + (self.stripped[line] if self.stripped else 0)


@dataclass(frozen=True, slots=True)
class Parameter:
    name: str
    range: Range


@dataclass(frozen=True, slots=True)
class PublishedTopic:
    name: str
    topic: str
    range: Range
    name_range: Range
    topic_range: Range


@dataclass(frozen=True, slots=True)
class SimpleAction(_LazyRanges):
    """A simple action of a robot. One that an edit above it moved may be made with only its name
    and robot set, the rest made (moved) when first read (`incremental._lazy_action`)."""

    name: str
    parameters: tuple[Parameter, ...]
    code: CodeBlock | None
    range: Range
    name_range: Range
    header_range: Range
    robot: str

    _LAZY = ("parameters", "code", "range", "name_range", "header_range")

    def _parameters(self) -> tuple[Parameter, ...]:
        """`parameters`, without making a moved action not read yet: its origin's (a move keeps the
        parameters' names and count, only their lines differ)."""
        try:
            return _ACTION_PARAMETERS(self)
        except AttributeError:
            lazy = _LAZY_SLOT.__get__(self, SimpleAction)
            if lazy is not None and type(lazy[1][0]) is SimpleAction:
                return lazy[1][0]._parameters()
            return self.parameters

    @property
    def arity(self) -> int:
        return len(self._parameters())

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple([p.name for p in self._parameters()])

    @property
    def signature(self) -> str:
        return f"{self.name}({', '.join(self.parameter_names)})"


_ACTION_PARAMETERS = SimpleAction.__dict__["parameters"].__get__


@dataclass(frozen=True, slots=True)
class RosNode:
    """`rosNode name():` with Python code (custom), or `rosNode pkg("executable", "node"[, "args"]):`
    with an optional `Parameters:` YAML block (provided by a ROS package)."""

    name: str
    range: Range
    name_range: Range
    code: CodeBlock | None = None
    executable: str | None = None
    node_name: str | None = None
    arguments: str | None = None
    parameters: CodeBlock | None = None
    executable_range: Range | None = None
    node_name_range: Range | None = None

    @property
    def is_custom(self) -> bool:
        return self.executable is None

    @property
    def package(self) -> str | None:
        return None if self.is_custom else self.name


@dataclass(frozen=True, slots=True)
class Robot(_LazyRanges):
    """A robot. One that an edit above it moved may be made with only its name and file set, the rest
    made (moved, its simple actions lazily in turn) when first read (`incremental._lazy_moved_robot`)."""

    name: str
    file: str
    range: Range
    name_range: Range
    published_data: tuple[PublishedTopic, ...] = ()
    setup: CodeBlock | None = None
    simple_actions: tuple[SimpleAction, ...] = ()
    ros_nodes: tuple[RosNode, ...] = ()

    _LAZY = ("range", "name_range", "published_data", "setup")

    def code_blocks(self):
        """Every embedded block of the robot: setup, simple actions, custom nodes, Parameters."""
        if self.setup:
            yield self.setup
        for a in self.simple_actions:
            if a.code:
                yield a.code
        for n in self.ros_nodes:
            if n.code:
                yield n.code
            if n.parameters:
                yield n.parameters

    def action(self, name: str) -> SimpleAction | None:
        for a in self.simple_actions:
            if a.name == name:
                return a
        return None


@dataclass(frozen=True, slots=True)
class ActionRef(_LazyRanges):
    """A reference to a simple action inside a task: `name(id="x", sync(1), after("y"), args=("a")):`.

    `positional` holds bare names such as the `lat, lng` of `goTo(lat,lng):`; they are bound to the
    composite task's parameters when the mission runs.
    """

    name: str
    range: Range
    name_range: Range
    id: str | None = None
    id_range: Range | None = None
    sync: int | None = None
    sync_range: Range | None = None
    after: tuple[str, ...] = ()
    after_ranges: tuple[Range, ...] = ()
    args: tuple[str, ...] = ()
    arg_ranges: tuple[Range, ...] = ()
    positional: tuple[str, ...] = ()
    positional_ranges: tuple[Range, ...] = ()
    args_range: Range | None = None  # the parentheses of the reference, for signature help

    _LAZY = ("range", "name_range", "id_range", "sync_range", "after_ranges", "arg_ranges", "positional_ranges",
             "args_range")

    @property
    def argument_count(self) -> int:
        return len(self.args) + len(self.positional)

    @property
    def is_positional(self) -> bool:
        return bool(self.positional)


@dataclass(frozen=True, slots=True)
class Task:
    name: str
    range: Range
    name_range: Range
    actions: tuple[ActionRef, ...] = ()


@dataclass(frozen=True, slots=True)
class CompositeTask:
    name: str
    file: str
    range: Range
    name_range: Range
    parameters: tuple[Parameter, ...] = ()
    tasks: tuple[Task, ...] = ()

    def refs(self):
        """Every (task, action reference) pair, in source order."""
        for t in self.tasks:
            for a in t.actions:
                yield t, a


@dataclass(frozen=True, slots=True)
class Document:
    """One parsed `.tdl` file: what it defines, and the diagnostics that need only this file."""

    file: str
    text: str
    robots: tuple[Robot, ...] = ()
    composite_tasks: tuple[CompositeTask, ...] = ()
    diagnostics: tuple[Diagnostic, ...] = field(default=(), compare=False)
    # Where its model lines are in `text`, when the language server's parser labelled its blocks
    # (text.LineMap); None: every model line is its text line.
    line_map: LineMap | None = field(default=None, compare=False)
