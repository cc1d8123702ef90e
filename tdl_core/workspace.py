"""A workspace: a set of documents and the index that answers cross-file questions.

Documents are parsed when set (and only when their text changed); cross-file checks are recomputed
lazily, once per change, from the index. Nothing here does I/O: callers hand in the text
(`tdl_core.files` reads folders for the CLI).
"""

from __future__ import annotations

import bisect
from collections import defaultdict
from itertools import repeat
from typing import NamedTuple
from functools import cached_property

from . import checks
from .diagnostics import Diagnostic, sorted_after_parts, sorted_diagnostics
from .model import ActionRef, CompositeTask, Document, Robot, SimpleAction, Task
from .incremental import IncrementalParser, _fast_shift, moved_ends, shared_ends  # noqa: F401 (shared_ends: tdl_lsp imports it from here)
from .parser import normalize_line_breaks, parse_document


FEW = 1024
"""How many robots of a document an edit may replace for the index to splice its lists, not build
them again (a keystroke replaces one; a line break in a labelled document may place a few dozen
again: incremental.IncrementalParser._window_labels)."""


def _entry_start(entry: tuple) -> object:
    return entry[0].range.start


def _same(a: tuple, b: tuple) -> bool:
    """Equal tuples of interned signatures: identity decides for each element."""
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


class Reference(NamedTuple):
    """Where an action is referenced (a named tuple: the index makes thousands of them)."""

    file: str
    composite: CompositeTask
    task: Task
    ref: ActionRef


class _DocIndex:
    """What one document contributes to the index; computed once per parsed Document."""

    def __init__(self, doc: Document, previous: "_DocIndex | None" = None, moved=None) -> None:
        self.file = doc.file
        self._moved = moved  # (incremental.Moved of the robots: see changes_since)
        self._sigs: dict[str, tuple] = {}
        self._changes: tuple | None = None  # (before, names, changed, gone, came) of changes_since
        self.robots = doc.robots
        self.composites = doc.composite_tasks
        # (previous, i, j): the first i and last j robots are those of `previous` (see `_edit_of`)
        self._edit: tuple | None = None
        impls = self._impls_after_edit(previous) if previous is not None and previous.file == doc.file else None
        if impls is None:
            impls = defaultdict(list)
            for r in doc.robots:
                for a in r.simple_actions:
                    impls[a.name].append((r, a))
        self.impls: dict[str, list[tuple[Robot, SimpleAction]]] = impls
        self.refs: dict[str, list[Reference]] = defaultdict(list)
        self._plain_refs: dict[str, list[Reference]] | None = None
        # The references of each composite task, kept for the next version of the document: typing in
        # a task file makes one composite task anew, and the incremental parser keeps the others.
        if previous is not None and self._splice(previous, doc.composite_tasks):
            return
        old = previous._composite_refs if previous is not None else {}
        self._composite_refs: dict[int, tuple[CompositeTask, list[Reference]]] = {}
        for c in doc.composite_tasks:
            entry = old.get(id(c))
            if entry is None or entry[0] is not c:
                entry = (c, [Reference(c.file, c, t, a) for t, a in c.refs()])
            self._composite_refs[id(c)] = entry
            for ref in entry[1]:
                self.refs[ref.ref.name].append(ref)

    def _edit_of(self, before: "_DocIndex") -> tuple[int, int]:
        """(i, j): the first i and the last j robots of `before` are those of this version (the same
        objects), the robots between them differ."""
        edit = self._edit
        if edit is not None and edit[0] is before:
            return edit[1], edit[2]
        i, j = shared_ends(before.robots, self.robots)
        self._edit = (before, i, j)
        return i, j

    def _impls_after_edit(self, previous: "_DocIndex") -> dict | None:
        """`impls` from the previous version's when only a few robots differ (a keystroke): the lists
        of only those robots' action names are made again (the robots between the parts both versions
        share, in the order the whole build gives). None when more differ."""
        i, j = self._edit_of(previous)
        old, new = previous.robots, self.robots
        gone, came = old[i:len(old) - j], new[i:len(new) - j]
        if len(gone) > FEW or len(came) > FEW:
            return None
        names = {a.name for r in gone for a in r.simple_actions} | {a.name for r in came for a in r.simple_actions}
        impls = defaultdict(list, previous.impls)
        gone_ids = {id(r) for r in gone}
        prefix_ids = None
        # The robots that differ follow the first i robots in the document: each list (in document
        # order) holds their entries in one run, found by bisection on the robots' starts (a name like
        # `go` may have 60k entries: no scan of it), checked at its ends; else the scan.
        first = old[i].range.start if i < len(old) else None
        last = gone[-1].range.start if gone else None
        for name in names:
            was = previous.impls.get(name, [])
            lo = len(was) if first is None else bisect.bisect_left(was, first, key=_entry_start)
            hi = lo if last is None else bisect.bisect_right(was, last, key=_entry_start, lo=lo)
            if not (all(id(r) in gone_ids for r, _ in was[lo:hi]) and (lo == 0 or id(was[lo - 1][0]) not in gone_ids)
                    and (hi == len(was) or id(was[hi][0]) not in gone_ids)):
                at = next((k for k, (r, _) in enumerate(was) if id(r) in gone_ids), None)
                kept = [e for e in was if id(e[0]) not in gone_ids]
                if at is None:  # none of the robots that differ had it: after those of the first i robots
                    if prefix_ids is None:
                        prefix_ids = {id(r) for r in old[:i]}
                    at = next((k for k, (r, _) in enumerate(kept) if id(r) not in prefix_ids), len(kept))
                lo, hi, was = at, at, kept
            lst = was[:lo] + [(r, a) for r in came for a in r.simple_actions if a.name == name] + was[hi:]
            if lst:
                impls[name] = lst
            else:
                impls.pop(name, None)
        return impls

    def _splice(self, previous: "_DocIndex", composites: tuple[CompositeTask, ...]) -> bool:
        """`refs` from the previous version's when at most a few composite tasks, at the same places,
        are new (a keystroke in a task file): only the lists of the action names those reference are
        made again, with the new composite task's references where the old one's were (the order the
        full build gives: composite tasks in order, each one's references in order). False (nothing
        done) otherwise."""
        old = previous.composites
        if len(old) != len(composites):
            return False
        changed = [k for k, (a, b) in enumerate(zip(old, composites)) if a is not b]
        if len(changed) > 3:
            return False
        refs = dict(previous.refs)
        entries = dict(previous._composite_refs)
        order = {id(c): k for k, c in enumerate(composites)} if changed else {}
        order.update((id(old[k]), k) for k in changed)  # those not replaced yet
        for k in changed:
            gone, new = old[k], composites[k]
            mine = [Reference(new.file, new, t, a) for t, a in new.refs()]
            entries.pop(id(gone), None)
            entries[id(new)] = (new, mine)
            for name in {r.ref.name for r in previous._composite_refs[id(gone)][1]} | {r.ref.name for r in mine}:
                lst = [r for r in refs.get(name, ()) if r.composite is not gone]
                at = next((i for i, r in enumerate(lst) if order[id(r.composite)] > k), len(lst))
                lst[at:at] = [r for r in mine if r.ref.name == name]
                if lst:
                    refs[name] = lst
                else:
                    refs.pop(name, None)
        self.refs.update(refs)
        self._composite_refs = entries
        return True

    def plain_refs(self) -> dict[str, list[Reference]]:
        """`refs` as a plain dict (shared between versions: a lookup must never insert)."""
        if self._plain_refs is None:
            self._plain_refs = dict(self.refs)
        return self._plain_refs

    def changes_since(self, before: "_DocIndex") -> tuple[set[str], set[str]]:
        """(action names whose implementations may differ, those whose signature differs) from
        `before`, an earlier version of the same file, to this one. The robots both versions share
        (the same objects) at the start and at the end are skipped: only the robots between them
        (a keystroke's one) are compared, which is exact (each name's list, and signature, is those
        robots' part between identical parts)."""
        cached = self._changes
        if cached is not None and cached[0] is before:
            return cached[1], cached[2]
        old, new = before.robots, self.robots
        i, j = self._edit_of(before)
        # The robots at the end that an edit above them only moved (incremental.moved_ends) implement
        # what they did: their names are touched (their entries hold new objects), none changed.
        _, k, dl = moved_ends(self._moved, old, new, (i, j))
        moved_names = set()
        if dl and k > j:
            moved_names = {a.name for r in old[len(old) - k:len(old) - j] for a in r.simple_actions}
            j = k

        def contributions(robots) -> dict[str, list]:
            out: dict[str, list] = {}
            for r in robots:
                for a in r.simple_actions:
                    out.setdefault(a.name, []).append((r.name, a.parameter_names))
            return out

        gone, came = old[i:len(old) - j], new[i:len(new) - j]
        was, now = contributions(gone), contributions(came)
        names = was.keys() | now.keys()
        changed = {name for name in names if was.get(name) != now.get(name)}
        names |= moved_names
        self._changes = (before, names, changed, gone, came)
        return names, changed

    def edited_robots(self, before: "_DocIndex") -> tuple[tuple, tuple]:
        """(gone, came): the robots of `before` and of this version that `changes_since` compared
        (those an edit replaced; none that it only moved)."""
        self.changes_since(before)
        return self._changes[3], self._changes[4]

    def signature(self, name: str) -> tuple:
        """This document's part of an action name's signature (see `_Index.signature`)."""
        sig = self._sigs.get(name)
        if sig is None:
            sig = self._sigs[name] = tuple((r.name, a.parameter_names)
                                           for r, a in self.impls.get(name, ()))
        return sig


SIGNATURE_VERSIONS = 8
"""How many versions back `_Index.signature` looks for a signature of a name they did not change."""


def _signature_of(impls) -> tuple:
    """What the reference checks read of an action name's implementations (see `_Index.signature`)."""
    return tuple((r.name, a.name, a.parameter_names) for r, a in impls)


class _Index:
    """Derived views of one version of the workspace, merged from the documents' own indexes.

    `signature(name)` describes everything the reference checks read about an action name (which
    robots implement it, with which parameters); it is interned across versions, so a check whose
    inputs did not change can be recognised by identity.
    """

    def __init__(self, parts: list[_DocIndex], previous: "_Index | None") -> None:
        robot_parts = tuple(p for p in parts if p.robots)
        task_parts = tuple(p for p in parts if p.composites)
        self.robot_parts, self.task_parts = robot_parts, task_parts
        # The robot side and the task side are rebuilt only when one of their documents changed.
        replaced = _replaced(previous.robot_parts, robot_parts) if previous is not None else None
        # The robots' names in order: the same token while they are the same (Workspace.capable_robot_names).
        self.order_token = object()
        if replaced == []:
            self.robots, self.robots_by_name = previous.robots, previous.robots_by_name
            self.impls, self.capability = previous.impls, previous.capability
            self.name_parts = previous.name_parts
            self.order_token = previous.order_token
        elif replaced is not None and len(replaced) <= 3:
            self._update_robots(previous, robot_parts, replaced)
        else:
            self.robots = [r for p in robot_parts for r in p.robots]
            self.robots_by_name = defaultdict(list)
            for r in self.robots:
                self.robots_by_name[r.name].append(r)
            self.impls = defaultdict(list)
            name_parts = defaultdict(list)
            for j, p in enumerate(robot_parts):
                for name, lst in p.impls.items():
                    self.impls[name].extend(lst)
                    name_parts[name].append(j)
            self.name_parts = {name: tuple(js) for name, js in name_parts.items()}  # which parts implement it
            self.capability = defaultdict(set)
            for name, lst in self.impls.items():
                for r, a in lst:
                    self.capability[(name, a.arity)].add(r.name)
            # plain dicts: they are shared with later versions, so a lookup must never insert
            self.robots_by_name, self.impls, self.capability = \
                dict(self.robots_by_name), dict(self.impls), dict(self.capability)
        if previous is not None and _same(previous.task_parts, task_parts):
            self.composites, self.composites_by_name, self.refs = \
                previous.composites, previous.composites_by_name, previous.refs
        else:
            self.composites = [c for p in task_parts for c in p.composites]
            self.composites_by_name = defaultdict(list)
            for c in self.composites:
                self.composites_by_name[c.name].append(c)
            if len(task_parts) == 1:  # the usual project: one task file
                self.refs = task_parts[0].plain_refs()
            else:
                self.refs = defaultdict(list)
                for p in task_parts:
                    for name, lst in p.refs.items():
                        self.refs[name].extend(lst)
                self.refs = dict(self.refs)
            self.composites_by_name = dict(self.composites_by_name)
        self.capable_cache: dict[tuple, list[Robot]] = {}
        self._robot_order: dict[int, int] | None = None
        self._previous = previous
        self._signatures: dict[str, tuple] = {}
        self._history: tuple[tuple[dict, set], ...] = ()
        # The same parts implement the same names (a keystroke that adds or removes none): the same keys.
        names = previous.action_names if previous is not None and self.name_parts is previous.name_parts \
            else self._names_after_edit(previous)
        self.action_names = previous.action_names if previous is not None and previous.action_names == names else names
        # Action names whose implementations may differ from the previous version's: those of the
        # documents that are new or gone. Every other name keeps its signature object.
        self.parts = parts
        self.changed_names: set[str] | None = None
        if previous is not None:
            old, new = {id(p) for p in previous.parts}, {id(p) for p in parts}
            old_by_file = {p.file: p for p in previous.parts if id(p) not in new}
            changed = set()
            for p in parts:
                if id(p) not in old:
                    before = old_by_file.pop(p.file, None)
                    if before is None:
                        changed.update(p.impls)
                    else:  # the same file, edited: only names whose implementations differ
                        changed.update(p.changes_since(before)[1])
            for p in old_by_file.values():
                changed.update(p.impls)
            self.changed_names = changed
            for p in parts:
                p._changes = p._edit = p._moved = None  # (they hold the previous version's part: versions must not chain)
            # The signatures the last versions made, newest first, each with the names changed since:
            # a name none of them changed keeps its object (a rename after a few keystrokes in code,
            # which ask for none, finds those of the versions before them: not made again).
            self._history = ((previous._signatures, changed),) + previous._history[:SIGNATURE_VERSIONS - 1]

    def _update_robots(self, previous: "_Index", robot_parts: tuple, replaced: list[int]) -> None:
        """The robot side from the previous version's when only the documents at `replaced` are new
        versions of the same files (a keystroke): what the full build makes, with only the action
        names of those documents looked up again (the other names keep their lists and sets)."""
        self.robots = [r for p in robot_parts for r in p.robots]
        by_name = self._robots_by_name_after_edit(previous, robot_parts, replaced)
        if by_name is None:
            by_name = defaultdict(list)
            for r in self.robots:
                by_name[r.name].append(r)
            by_name = dict(by_name)
        self.robots_by_name = by_name
        same_order = True  # each robot that differs in place of one of the same name: the same names in order
        for k in replaced:
            before, part = previous.robot_parts[k], robot_parts[k]
            i, j = part._edit_of(before)
            gone, came = before.robots[i:len(before.robots) - j], part.robots[i:len(part.robots) - j]
            if len(gone) != len(came) or any(a.name != b.name for a, b in zip(gone, came)):
                same_order = False
        if same_order:
            self.order_token = previous.order_token
        names: set[str] = set()
        changed: set[str] = set()  # names whose robots or parameters differ (typing in code changes none)
        touched = {}
        for i in replaced:
            mine, differ = robot_parts[i].changes_since(previous.robot_parts[i])
            touched[i] = mine
            names |= mine
            changed |= differ
        name_parts = previous.name_parts
        for i in replaced:
            before, after = previous.robot_parts[i].impls, robot_parts[i].impls
            # An action added or removed (only a name of the robots that differ can be): which parts
            # implement those names.
            gone = {name for name in touched[i] if name in before and name not in after}
            came = {name for name in touched[i] if name in after and name not in before}
            if gone or came:
                name_parts = dict(name_parts) if name_parts is previous.name_parts else name_parts
                for name in gone:
                    name_parts[name] = tuple(j for j in name_parts[name] if j != i)
                    if not name_parts[name]:
                        del name_parts[name]
                for name in came:
                    name_parts[name] = tuple(sorted(name_parts.get(name, ()) + (i,)))
        self.name_parts = name_parts
        if name_parts is not previous.name_parts:  # names the workspace gained or lost (see action_names)
            candidates = {name for k in replaced for name in touched[k]}
            self._names_edit = ({n for n in candidates if n in previous.name_parts and n not in name_parts},
                                {n for n in candidates if n in name_parts and n not in previous.name_parts})
        impls = dict(previous.impls)
        for name in names:
            js = name_parts.get(name, ())
            if len(js) == 1:  # one document implements it: its list (never changed once made)
                found = robot_parts[js[0]].impls[name]
            else:
                found = [x for j in js for x in robot_parts[j].impls[name]]
            if found:
                impls[name] = found
            else:
                impls.pop(name, None)
        capability = previous.capability  # (name, arity) -> robot names: the signatures decide it
        edited = [robot_parts[k].edited_robots(previous.robot_parts[k]) for k in replaced]
        gone = [r for g, _ in edited for r in g]
        came = [r for _, c in edited for r in c]
        if changed and len(gone) + len(came) <= 2 * FEW:
            # A few robots replaced (a keystroke): each changed name's sets from the previous ones,
            # with only those robots' names taken out or put in (`go` may have 60k implementations:
            # no pass over them); a set no edited robot touches stays the same object.
            capability = _capability_after_edit(capability, changed, gone, came, self.robots_by_name)
        elif changed:
            capability = dict(capability)
            for name in changed:
                for _, a in previous.impls.get(name, ()):
                    capability.pop((name, a.arity), None)
            for name in changed:
                for r, a in impls.get(name, ()):
                    key = (name, a.arity)
                    have = capability.get(key)
                    if have is None:
                        have = capability[key] = set()
                    have.add(r.name)
        self.impls, self.capability = impls, capability

    def _names_after_edit(self, previous: "_Index | None") -> tuple[str, ...]:
        """`tuple(sorted(self.impls))`; after a keystroke that added or removed a few names
        (`_update_robots`), the previous version's with those taken out and put in by bisection
        (60k action names are not sorted again)."""
        edit = self.__dict__.get("_names_edit")
        if previous is None or edit is None or len(edit[0]) + len(edit[1]) > 64:
            return tuple(sorted(self.impls))
        names = list(previous.action_names)
        for name in edit[0]:
            k = bisect.bisect_left(names, name)
            if k < len(names) and names[k] == name:
                del names[k]
        for name in edit[1]:
            bisect.insort(names, name)
        return tuple(names)

    @staticmethod
    def _robots_by_name_after_edit(previous: "_Index", robot_parts: tuple, replaced: list[int]) -> dict | None:
        """`robots_by_name` from the previous version's when a few robots of the documents at
        `replaced` differ (a keystroke): only those robots' names' lists are made again. A robot
        in place of one of its name takes its place; one of a name none of those had goes where the
        whole build puts it, in workspace order (the documents in order, each one's robots by
        position). None when many differ."""
        by_name = dict(previous.robots_by_name)
        part_of = None  # file -> its part's place (for the workspace order)
        for k in replaced:
            before, part = previous.robot_parts[k], robot_parts[k]
            i, j = part._edit_of(before)
            gone, came = before.robots[i:len(before.robots) - j], part.robots[i:len(part.robots) - j]
            if len(gone) > FEW or len(came) > FEW:
                return None
            gone_ids = {id(r) for r in gone}
            for name in {r.name for r in gone} | {r.name for r in came}:
                was = by_name.get(name, ())
                at = next((n for n, r in enumerate(was) if id(r) in gone_ids), None)
                if at is None:  # a name no robot of those had: after the robots before them
                    if part_of is None:
                        part_of = {p.file: n for n, p in enumerate(robot_parts)}
                    first = came[0].range.start if came else None
                    at = len(was) if first is None else bisect.bisect_left(
                        was, (k, first), key=lambda r: (part_of.get(r.file, -1), r.range.start))
                kept = [r for r in was if id(r) not in gone_ids]
                lst = kept[:at] + [r for r in came if r.name == name] + kept[at:]
                if lst:
                    by_name[name] = lst
                else:
                    del by_name[name]
        return by_name

    def signature(self, name: str) -> tuple:
        sig = self._signatures.get(name)
        if sig is None:
            for signatures, changed in self._history:  # the versions before, while the name is the same
                if name in changed:
                    break
                sig = signatures.get(name)
                if sig is not None:
                    break
            if sig is None:
                sig = _signature_of(self.impls.get(name, ()))
                prev = self._previous._signatures.get(name) if self._previous is not None else None
                if prev == sig:
                    sig = prev
            self._signatures[name] = sig
        return sig

    @property
    def robot_order(self) -> dict[int, int]:
        """Position of each robot (by identity) in `robots`."""
        if self._robot_order is None:
            self._robot_order = {id(r): i for i, r in enumerate(self.robots)}
        return self._robot_order

    def release_previous(self, graveyard: list | None = None) -> None:
        """Called when the next version exists, so that versions do not chain in memory. With a
        `graveyard`, the version this one held is put there (freed when the caller empties it: the
        language server, after its publish; freeing a 5 MB document's index takes ~150 ms)."""
        if graveyard is not None and self._previous is not None:
            graveyard.append(self._previous)
        self._previous = None


def _implements(robot: Robot, key: tuple[str, int]) -> bool:
    name, arity = key
    return any(a.name == name and a.arity == arity for a in robot.simple_actions)


def _capability_after_edit(capability: dict, changed: set[str], gone: list, came: list, by_name: dict) -> dict:
    """The capability map ((action name, arity) -> names of the robots implementing it) after an edit
    that replaced the robots `gone` by `came` (every other robot the same, or moved): what the whole
    build gives. A name leaves a set only when no robot of that name implements it any more
    (`by_name`: the new version's robots by name)."""
    out = dict(capability)
    for name in changed:
        keys = {(name, a.arity) for r in (*gone, *came) for a in r.simple_actions if a.name == name}
        for key in keys:
            have = set(out.get(key, ()))
            for r in gone:
                if r.name in have and _implements(r, key) and \
                        not any(_implements(x, key) for x in by_name.get(r.name, ())):
                    have.discard(r.name)
            have.update(r.name for r in came if _implements(r, key))
            if have:
                out[key] = have
            else:
                out.pop(key, None)
    return out


def _replaced(old: tuple, new: tuple) -> list[int] | None:
    """Where `new` holds another version of the same file as `old` (identical elsewhere), or None when
    the lists differ otherwise (a file added, removed or moved)."""
    if len(old) != len(new):
        return None
    out = []
    for i, (a, b) in enumerate(zip(old, new)):
        if a is not b:
            if a.file != b.file:
                return None
            out.append(i)
    return out


class Workspace:
    def __init__(self, incremental: bool = True, labelled_above: int | None = None) -> None:
        """`incremental`: keep each document's blocks for the next version of its text (editors); a
        one-shot reader (tdl check, tdl build) parses each text once and keeps only the model.
        `labelled_above`: documents of more blocks than this get labelled blocks (IncrementalParser):
        their model lines are not their text's (Document.line_map), so only for a consumer that
        converts (the language server)."""
        self._docs: dict[str, Document] = {}
        self._doc_diags: dict[str, list[Diagnostic]] = {}
        self._version = 0
        self._parser = IncrementalParser(labelled_above) if incremental else None
        self._parts: dict[int, tuple[Document, _DocIndex]] = {}
        self._last_index: _Index | None = None
        # Per composite task (by identity): its structure diagnostics, and its reference diagnostics
        # with the signatures they were computed from. Typing in a Python block re-checks nothing here;
        # renaming an action re-checks only the composite tasks that use the old or the new name.
        self._structure_cache: dict[int, tuple[CompositeTask, list[Diagnostic], tuple[str, ...]]] = {}
        # (composite, inputs, diagnostics, index version they were validated against, unknown names?)
        self._reference_cache: dict[int, tuple] = {}
        # (index version, all_composite_diagnostics of it, each composite task's part of it)
        self._composite_list: tuple | None = None
        # task key -> (the capability sets it was read from, robot order token, capable robot names)
        self._capable_names: dict[tuple, tuple] = {}
        self._name_order: tuple = (None, {})  # (robot order token, robot name -> where its first robot is)
        self._unused_cache: dict[int, tuple] = {}  # id(robot) -> (robot, names token, its TDL301)
        self._used_names: tuple = (None, None)  # (index.refs, a token that changes with its names)
        self._sorted: dict[str, tuple[list, list]] = {}  # file -> (its diagnostics, sorted) last given
        self._graveyard: list = []  # old index versions, freed by forget_moves (see _Index.release_previous)

    # ----- documents
    def set_document(self, file: str, text: str) -> Document:
        text = normalize_line_breaks(text)  # CR-only line ends are line ends
        old = self._docs.get(file)
        if old is not None and old.text == text:
            return old
        doc = self._parser.parse(file, text) if self._parser is not None else parse_document(file, text)
        self._docs[file] = doc
        moved = self.moves(file)
        found = checks.check_document(doc, moved[0]) if moved else checks.check_document(doc)
        self._doc_diags[file] = checks.explain_indentation(doc, list(doc.diagnostics) + found)
        self._changed()
        return doc

    def label_blocks_above(self, blocks: int | None) -> None:
        """Set `labelled_above` (see __init__) for the documents parsed from now on."""
        if self._parser is not None:
            self._parser.labelled_above = blocks

    def moves(self, file: str):
        """(robots, diagnostics) of the file's last parse: what an edit above them only moved
        (incremental.Moved), or None."""
        return self._parser.moves.get(file) if self._parser is not None else None

    def forget_moves(self) -> None:
        """Called when the consumers of the last edits have run (the language server: after its
        publish): the previous versions the move descriptors hold are freed then."""
        self._graveyard.clear()
        if self._parser is not None:
            self._parser.forget_moves()

    def remove_document(self, file: str) -> None:
        if self._docs.pop(file, None) is not None:
            self._doc_diags.pop(file, None)
            self._sorted.pop(file, None)
            if self._parser is not None:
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
        parts = []
        live = {}
        by_file = None  # the previous parts by file, for a document's new version
        for doc in self._docs.values():
            cached = self._parts.get(id(doc))
            if cached is None or cached[0] is not doc:
                if by_file is None:
                    by_file = {part.file: part for _, part in self._parts.values()}
                moved = self.moves(doc.file)
                cached = (doc, _DocIndex(doc, by_file.get(doc.file), moved[0] if moved else None))
            live[id(doc)] = cached
            parts.append(cached[1])
        self._parts = live
        index = _Index(parts, self._last_index)
        if self._last_index is not None:
            if len(self._graveyard) >= 2:  # (nobody empties it: a caller that never calls forget_moves)
                del self._graveyard[0]
            self._last_index.release_previous(self._graveyard)
        self._last_index = index
        return index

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
        return list(self._index.action_names)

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
            sets = sorted((self._index.capability.get(k, frozenset()) for k in set(key)), key=len)
            names: set[str] = set(sets[0]) if sets else set()
            for have in sets[1:]:  # smallest first: each intersection costs the smaller set
                if not names:
                    break
                names &= have
            if len(names) * 8 < len(self._index.robots):  # a few names: look them up, keep list order
                order = self._index.robot_order
                found = [r for n in names for r in self._index.robots_by_name.get(n, ())]
                cache[key] = sorted(found, key=lambda r: order[id(r)])
            else:
                cache[key] = [r for r in self._index.robots if r.name in names]
        return cache[key]

    def capable_robot_names(self, task: Task) -> tuple[str, ...]:
        """The distinct names of `capable_robots(task)`, in order. Kept across versions while the
        capabilities it is read from (the same set objects: an edit makes new ones only for the
        action names whose implementations changed) and the robots' names in order are the same:
        renaming an action re-checks the composite tasks that use it, and their other tasks are
        not looked up again."""
        index = self._index
        key = tuple((a.name, a.argument_count) for a in task.actions)
        capability = index.capability
        sets = tuple(capability.get(k) for k in key)
        token = index.order_token
        hit = self._capable_names.get(key)
        if hit is not None and hit[1] is token and _same(hit[0], sets):
            return hit[2]
        names = self._capable_names_of(sets)
        if len(self._capable_names) > 50_000:  # (keys of tasks long gone)
            self._capable_names.clear()
        self._capable_names[key] = (sets, token, names)
        return names

    def _capable_names_of(self, sets: tuple) -> tuple[str, ...]:
        """capable_robots' names from the capability sets of a task's actions: the robots named in
        every set, each name where its first robot is."""
        if not sets or None in sets:
            return ()
        have = set(min(sets, key=len))
        for s in sets:
            have &= s
        index = self._index
        order = self._name_order
        if order[0] is not index.order_token:
            first: dict[str, int] = {}
            for k, r in enumerate(index.robots):
                first.setdefault(r.name, k)
            order = self._name_order = (index.order_token, first)
        return tuple(sorted(have, key=order[1].__getitem__))

    def close_action_names(self, name: str) -> list[str]:
        """Action names like `name` ("did you mean"), bounded per version (checks.Suggester)."""
        index = self._index
        suggest = index.__dict__.get("suggester")
        if suggest is None:
            suggest = index.suggester = checks.Suggester(index.action_names, 0.6)
        return suggest(name)

    def implements(self, action: str, arity: int) -> bool:
        """Whether some robot implements simple action `action` taking `arity` arguments."""
        return (action, arity) in self._index.capability

    # ----- diagnostics
    def composite_diagnostics(self, ct: CompositeTask) -> list[Diagnostic]:
        key = id(ct)
        structure = self._structure_cache.get(key)
        if structure is None or structure[0] is not ct:
            names = tuple(sorted({a.name for _, a in ct.refs()}))
            structure = (ct, checks.check_composite_structure(ct), names)
            self._structure_cache[key] = structure
        index = self._index
        refs = self._reference_cache.get(key)
        if refs is not None and refs[0] is ct and refs[3] is index._previous and index.changed_names is not None \
                and index.changed_names.isdisjoint(structure[2]) \
                and (not refs[4] or index.action_names is index._previous.action_names):
            # Checked against the previous version, and none of its action names changed since.
            refs = (ct, refs[1], refs[2], index, refs[4])
            self._reference_cache[key] = refs
            return structure[1] + refs[2]
        inputs = tuple(index.signature(n) for n in structure[2])
        unknown = any(not sig for sig in inputs)
        if unknown:  # an unknown name: "did you mean" reads every action name
            inputs += (index.action_names,)
        if refs is None or refs[0] is not ct or not _same(refs[1], inputs):
            refs = (ct, inputs, checks.check_composite_references(self, ct), index, unknown)
        else:
            refs = (ct, inputs, refs[2], index, unknown)
        self._reference_cache[key] = refs
        return structure[1] + refs[2]

    def all_composite_diagnostics(self) -> list[Diagnostic]:
        """`composite_diagnostics` of every composite task, in order. When nothing they read changed
        since the previous version (the same task documents, no action's signature changed: typing in
        a robot's code), that version's list, without asking each composite task again."""
        index = self._index
        previous = index._previous
        last = self._composite_list
        changed = index.changed_names
        if (last is not None and previous is not None and last[0] is previous and changed is not None
                and index.task_parts == previous.task_parts):
            names_same = index.action_names is previous.action_names
            cache = self._reference_cache
            if not changed and names_same:
                for key, refs in cache.items():  # as composite_diagnostics would: validated against this version
                    if refs[3] is previous:
                        cache[key] = (refs[0], refs[1], refs[2], index, refs[4])
                self._composite_list = (index, last[1], last[2])
                return last[1]
            # A few action names changed (renaming an action): the composite tasks that use none of
            # them keep their part of the last list, as composite_diagnostics would find.
            structures = self._structure_cache
            parts = list(last[2])
            for k, ct in enumerate(index.composites):
                refs, structure = cache.get(id(ct)), structures.get(id(ct))
                if (refs is not None and refs[0] is ct and refs[3] is previous and structure is not None
                        and structure[0] is ct and changed.isdisjoint(structure[2]) and (names_same or not refs[4])):
                    cache[id(ct)] = (ct, refs[1], refs[2], index, refs[4])
                else:
                    parts[k] = self.composite_diagnostics(ct) or ()
        elif (last is not None and previous is not None and last[0] is previous and changed is not None
              and not changed and index.action_names is previous.action_names):
            # The task side changed (a keystroke in a task file: one composite task parsed again), the
            # robot side did not: the composite tasks both versions start and end with (the same
            # objects) keep their part of the last list, validated against this version as
            # composite_diagnostics would; only those between are asked.
            old, new = previous.composites, index.composites
            i, j = shared_ends(old, new)
            cache = self._reference_cache
            for ct in new[:i] + new[len(new) - j:]:
                refs = cache.get(id(ct))
                if refs is not None and refs[0] is ct and refs[3] is previous:
                    cache[id(ct)] = (ct, refs[1], refs[2], index, refs[4])
            parts = last[2][:i] + [self.composite_diagnostics(ct) or () for ct in new[i:len(new) - j]] \
                + last[2][len(old) - j:]
        else:
            parts = [self.composite_diagnostics(ct) or () for ct in index.composites]
        result = [d for part in parts for d in part]
        self._composite_list = (index, result, parts)
        return result

    def unused_action_diagnostics(self) -> list[Diagnostic]:
        """TDL301 of every robot (checks.unused_actions), kept per robot while the references are
        the same."""
        index = self._index
        refs = index.refs
        last_refs, token = self._used_names
        if refs is not last_refs:  # a new version of the task side: the same names referenced?
            if last_refs is None or refs.keys() != last_refs.keys():
                token = object()
            self._used_names = (refs, token)
        fresh, out = {}, []
        cache = self._unused_cache
        moved = self._moved_robots()
        for robot in index.robots:
            hit = cache.get(id(robot))
            if hit is None or hit[0] is not robot or hit[1] is not token:
                was = moved.get(id(robot))  # a robot an edit above it moved: its old result, moved
                old = cache.get(id(was[0])) if was is not None else None
                if old is not None and old[0] is was[0] and old[1] is token:
                    hit = (robot, token, [_fast_shift(d, was[1]) for d in old[2]] if old[2] else old[2])
                else:
                    hit = (robot, token, checks.unused_actions(robot, refs))
            fresh[id(robot)] = hit
            out.extend(hit[2])
        self._unused_cache = fresh
        return out

    def _moved_robots(self) -> dict[int, tuple]:
        """id(robot) -> (the robot of the previous version it is, moved; by how many lines), for the
        robots the last edits only moved (incremental.Moved)."""
        out: dict[int, tuple] = {}
        if self._parser is None:
            return out
        for moved, _ in self._parser.moves.values():
            if moved.dl and moved.j:
                j, dl = moved.j, moved.dl
                out.update(zip(map(id, moved.new[len(moved.new) - j:]), zip(moved.old[len(moved.old) - j:], repeat(dl))))
        return out

    @cached_property
    def _workspace_diagnostics(self) -> dict[str, list[Diagnostic]]:
        live = {id(c) for c in self._index.composites}
        for cache in (self._structure_cache, self._reference_cache):
            for key in [k for k in cache if k not in live]:
                del cache[key]
        result: dict[str, list[Diagnostic]] = defaultdict(list)
        for d in checks.check_workspace(self):
            result[d.file].append(d)
        return result

    def diagnostics(self, file: str | None = None) -> dict[str, list[Diagnostic]]:
        """Diagnostics per file (every document gets an entry, possibly empty), sorted by position."""
        files = [file] if file is not None else list(self._docs)
        out = {}
        for f in files:
            parts = (self._doc_diags.get(f, []), self._workspace_diagnostics.get(f, []))
            ds = parts[0] + parts[1]
            # A large file's list from its last one (diagnostics.sorted_after_parts: a keystroke
            # replaces a few of 60k), else sorted.
            last = self._sorted.get(f)
            result = None
            if last is not None and len(ds) > 256:
                result = sorted_after_parts(last[0], last[1], parts)
            if result is None:
                result = sorted_diagnostics(ds)
            self._sorted[f] = (parts, result)
            out[f] = list(result)
        return out

    def document_diagnostics(self, file: str) -> list[Diagnostic]:
        """The diagnostics of `file` that need no other document (parse and per-document checks)."""
        return sorted_diagnostics(self._doc_diags.get(file, []))

    def all_diagnostics(self) -> list[Diagnostic]:
        return [d for ds in self.diagnostics().values() for d in ds]
