"""A workspace: a set of documents and the index that answers cross-file questions.

Documents are parsed when set (and only when their text changed); cross-file checks are recomputed
lazily, once per change, from the index. Nothing here does I/O: callers hand in the text
(`tdl_core.files` reads folders for the CLI).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from functools import cached_property

from . import checks
from .diagnostics import Diagnostic, sort_key
from .model import ActionRef, CompositeTask, Document, Robot, SimpleAction, Task
from .incremental import IncrementalParser


@dataclass(frozen=True)
class Reference:
    file: str
    composite: CompositeTask
    task: Task
    ref: ActionRef


class _Index:
    """Derived views of one version of the workspace; rebuilt after any change."""

    def __init__(self, docs: dict[str, Document]) -> None:
        self.robots: list[Robot] = [r for d in docs.values() for r in d.robots]
        self.composites: list[CompositeTask] = [c for d in docs.values() for c in d.composite_tasks]
        self.robots_by_name: dict[str, list[Robot]] = defaultdict(list)
        for r in self.robots:
            self.robots_by_name[r.name].append(r)
        self.composites_by_name: dict[str, list[CompositeTask]] = defaultdict(list)
        for c in self.composites:
            self.composites_by_name[c.name].append(c)
        self.impls: dict[str, list[tuple[Robot, SimpleAction]]] = defaultdict(list)
        self.capability: dict[tuple[str, int], set[str]] = defaultdict(set)
        for r in self.robots:
            for a in r.simple_actions:
                self.impls[a.name].append((r, a))
                self.capability[(a.name, a.arity)].add(r.name)
        self.refs: dict[str, list[Reference]] = defaultdict(list)
        for c in self.composites:
            for t, a in c.refs():
                self.refs[a.name].append(Reference(c.file, c, t, a))
        self.capable_cache: dict[tuple, list[Robot]] = {}
        self.capability_fingerprint = tuple(sorted(
            (r.name, a.name, tuple(p.name for p in a.parameters)) for r in self.robots for a in r.simple_actions))


class Workspace:
    def __init__(self) -> None:
        self._docs: dict[str, Document] = {}
        self._doc_diags: dict[str, list[Diagnostic]] = {}
        self._version = 0
        self._parser = IncrementalParser()
        # check_composite results, reused while the composite task object and the robots' capabilities
        # (names, actions, parameters) are unchanged: typing in a Python block re-checks nothing here.
        self._composite_cache: dict[int, tuple[CompositeTask, tuple, list[Diagnostic]]] = {}

    # ----- documents
    def set_document(self, file: str, text: str) -> Document:
        old = self._docs.get(file)
        if old is not None and old.text == text:
            return old
        doc = self._parser.parse(file, text)
        self._docs[file] = doc
        self._doc_diags[file] = list(doc.diagnostics) + checks.check_document(doc)
        self._changed()
        return doc

    def remove_document(self, file: str) -> None:
        if self._docs.pop(file, None) is not None:
            self._doc_diags.pop(file, None)
            self._parser.forget(file)
            self._changed()

    def document(self, file: str) -> Document | None:
        return self._docs.get(file)

    @property
    def files(self) -> list[str]:
        return list(self._docs)

    def _changed(self) -> None:
        self._version += 1
        self.__dict__.pop("_index", None)
        self.__dict__.pop("_workspace_diagnostics", None)

    @property
    def version(self) -> int:
        return self._version

    @cached_property
    def _index(self) -> _Index:
        return _Index(self._docs)

    # ----- queries
    def robots(self) -> list[Robot]:
        return self._index.robots

    def composite_tasks(self) -> list[CompositeTask]:
        return self._index.composites

    @property
    def robots_by_name(self) -> dict[str, list[Robot]]:
        return self._index.robots_by_name

    @property
    def composites_by_name(self) -> dict[str, list[CompositeTask]]:
        return self._index.composites_by_name

    def implementations(self, action: str) -> list[tuple[Robot, SimpleAction]]:
        """Which robots implement simple action `action`, and how (their parameters)."""
        return self._index.impls.get(action, [])

    def action_names(self) -> list[str]:
        return sorted(self._index.impls)

    def references(self, action: str) -> list[Reference]:
        """Where simple action `action` is referenced in tasks."""
        return self._index.refs.get(action, [])

    def referenced_action_names(self) -> set[str]:
        return set(self._index.refs)

    def capable_robots(self, task: Task) -> list[Robot]:
        """Which robots can perform `task`: they implement each of its actions with matching arity."""
        key = tuple((a.name, a.argument_count) for a in task.actions)
        cache = self._index.capable_cache
        if key not in cache:
            names: set[str] | None = None
            for k in set(key):
                have = self._index.capability.get(k, set())
                names = set(have) if names is None else names & have
            names = names or set()
            cache[key] = [r for r in self._index.robots if r.name in names]
        return cache[key]

    # ----- diagnostics
    def composite_diagnostics(self, ct: CompositeTask) -> list[Diagnostic]:
        fingerprint = self._index.capability_fingerprint
        cached = self._composite_cache.get(id(ct))
        if cached is not None and cached[0] is ct and cached[1] == fingerprint:
            return cached[2]
        result = checks.check_composite(self, ct)
        self._composite_cache[id(ct)] = (ct, fingerprint, result)
        return result

    @cached_property
    def _workspace_diagnostics(self) -> dict[str, list[Diagnostic]]:
        live = {id(c) for c in self._index.composites}
        for key in [k for k in self._composite_cache if k not in live]:
            del self._composite_cache[key]
        result: dict[str, list[Diagnostic]] = defaultdict(list)
        for d in checks.check_workspace(self):
            result[d.file].append(d)
        return result

    def diagnostics(self, file: str | None = None) -> dict[str, list[Diagnostic]]:
        """Diagnostics per file (every document gets an entry, possibly empty), sorted by position."""
        files = [file] if file is not None else list(self._docs)
        out = {}
        for f in files:
            ds = self._doc_diags.get(f, []) + self._workspace_diagnostics.get(f, [])
            out[f] = sorted(ds, key=sort_key)
        return out

    def all_diagnostics(self) -> list[Diagnostic]:
        return [d for ds in self.diagnostics().values() for d in ds]
