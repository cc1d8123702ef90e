"""An edited Workspace (what the language server keeps) gives the diagnostics a fresh one gives for the
same texts, over random edits that rename actions, change their parameters, rename or duplicate
robots and edit references: what it keeps across versions (each composite task's part of the
reference checks, the capable robots' names of each task, read from the capability sets of the
previous version) must never be stale. And renaming an action looks up again only the tasks that
use it."""

from __future__ import annotations

import random
import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from synthetic import make_workspace  # noqa: E402
from tdl_core import Workspace  # noqa: E402


def _key(diags: dict) -> dict:
    return {f: [(d.code, d.message, d.range, d.severity, d.related) for d in ds] for f, ds in diags.items()}


def _fresh(texts: dict[str, str]) -> dict:
    ws = Workspace(incremental=False)
    for f, t in texts.items():
        ws.set_document(f, t)
    return _key(ws.diagnostics())


def _edit(rng: random.Random, texts: dict[str, str]) -> tuple[str, str]:
    """One random edit: (file, its new text)."""
    robots = [f for f in texts if f != "tasks.tdl"]
    f = rng.choice(robots + ["tasks.tdl"] if rng.random() < 0.25 else robots)
    text = texts[f]
    kind = rng.randrange(7)
    if f == "tasks.tdl":
        refs = [m for m in re.finditer(r"^\s+([A-Za-z_]\w*)\(", text, re.M) if not m.group(1) == "task"]
        m = rng.choice(refs)
        if kind < 3:  # a reference to another name (maybe unknown), or back
            return f, text[:m.end(1)] + rng.choice(["Z", "", "x"]) + text[m.end(1):]
        if kind < 5:  # one argument fewer or more
            i = text.find("args=(", m.start())
            line_end = text.index("\n", m.start())
            if 0 <= i < line_end:
                return f, text[:i + 6] + '"9", ' + text[i + 6:]
        return f, text[:m.start(1)] + text[m.start(1):m.end(1)][:-1] + text[m.end(1):]
    heads = list(re.finditer(r"simpleAction (\w+)\(([^)]*)\)", text))
    m = rng.choice(heads)
    if kind < 3:  # rename an action: a keystroke at the end of its name, or one deleted
        if m.group(1).endswith("Z") and rng.random() < 0.7:
            return f, text[:m.end(1) - 1] + text[m.end(1):]
        return f, text[:m.end(1)] + "Z" + text[m.end(1):]
    if kind == 3:  # another parameter
        return f, text[:m.end(2)] + (", extra" if m.group(2) else "extra") + text[m.end(2):]
    if kind == 4:  # the name of another action of the workspace (a duplicate, or a new implementation)
        other = rng.choice(re.findall(r"simpleAction (\w+)\(", texts[rng.choice(robots)]))
        return f, text[:m.start(1)] + other + text[m.end(1):]
    if kind == 5:  # rename the robot (to another robot's name now and then: TDL101)
        name = re.search(r"^robot (\w+):", text, re.M)
        new = rng.choice([name.group(1) + "x", rng.choice(robots)[:-4], name.group(1)[:-1]])
        return f, text[:name.start(1)] + new + text[name.end(1):]
    # typing in a code line (nothing the workspace checks changes)
    at = text.index("\n", m.end())
    return f, text[:at] + "  # typed" + text[at:]


@pytest.mark.parametrize("seed", range(4))
def test_an_edited_workspace_equals_a_fresh_one(tmp_path: Path, seed: int) -> None:
    files = make_workspace(tmp_path, robots=5, actions=6, composites=14, seed=seed)
    texts = {Path(p).name: Path(p).read_text(encoding="utf-8") for p in files}
    ws = Workspace()
    for f, t in texts.items():
        ws.set_document(f, t)
    ws.diagnostics()
    rng = random.Random(seed)
    changed = 0
    for step in range(80):
        f, text = _edit(rng, texts)
        texts[f] = text
        before = _key(ws.diagnostics())
        ws.set_document(f, text)
        now = _key(ws.diagnostics())
        assert now == _fresh(texts), f"step {step}: an edit of {f}"
        for ct in ws.composite_tasks():
            for t in ct.tasks:
                assert ws.capable_robot_names(t) == tuple(dict.fromkeys(r.name for r in ws.capable_robots(t)))
        changed += now != before
    assert changed > 20  # (the edits do change diagnostics: TDL102/103/107/108 come and go)


def _checked_workspace(tmp_path: Path) -> tuple[Workspace, dict[str, str]]:
    """A synthetic workspace, set and checked once, with its texts by file name."""
    files = make_workspace(tmp_path, robots=8, actions=10, composites=60, seed=1)
    texts = {Path(p).name: Path(p).read_text(encoding="utf-8") for p in files}
    ws = Workspace()
    for f, t in texts.items():
        ws.set_document(f, t)
    ws.diagnostics()
    return ws, texts


def test_renaming_an_action_looks_up_only_the_tasks_that_use_it(tmp_path: Path, monkeypatch) -> None:
    ws, texts = _checked_workspace(tmp_path)
    text = texts["robot_03.tdl"]
    m = re.search(r"simpleAction (\w+)\(", text)
    name = m.group(1)
    renamed = text[:m.end(1)] + "Z" + text[m.end(1):]
    ws.set_document("robot_03.tdl", renamed)
    ws.diagnostics()
    ws.set_document("robot_03.tdl", text)
    ws.diagnostics()
    looked_up = []
    names_of = Workspace._capable_names_of
    monkeypatch.setattr(Workspace, "_capable_names_of",
                        lambda self, sets: looked_up.append(sets) or names_of(self, sets))
    ws.set_document("robot_03.tdl", renamed)
    ws.diagnostics()
    cap = ws._index.capability

    def sets(t):
        return tuple(cap.get((a.name, a.argument_count)) for a in t.actions)

    using = [sets(t) for ct in ws.composite_tasks() for t in ct.tasks if any(a.name == name for a in t.actions)]
    composites = [ct for ct in ws.composite_tasks() if any(a.name == name for _, a in ct.refs())]
    others = [sets(t) for ct in composites for t in ct.tasks if not any(a.name == name for a in t.actions)]
    assert using and others  # (composite tasks that use the name have other tasks too)
    assert all(s in looked_up for s in using)  # (tuples of the same set objects: equal)
    assert not [s for s in looked_up if s in others and s not in using]


def test_a_rename_after_keystrokes_in_code_makes_only_the_changed_names_signatures(tmp_path: Path,
                                                                                   monkeypatch) -> None:
    """The signatures of a version are kept for the next ones while their names do not change: a rename
    typed after keystrokes in code (whose versions ask for no signature) finds those of the names it did
    not change in the versions before them, and makes only the renamed ones (and re-checks the same)."""
    import tdl_core.workspace as workspace

    ws, texts = _checked_workspace(tmp_path)
    text = texts["robot_03.tdl"]
    m = re.search(r"simpleAction (\w+)\(", text)
    renamed = text[:m.end(1)] + "Z" + text[m.end(1):]
    code = text.index("\n", text.index("\n", m.end()) + 1)
    typed = text[:code] + "  # typed" + text[code:]
    for t in (renamed, text, typed, text):  # (the names' signatures made once; then two keystrokes in code)
        ws.set_document("robot_03.tdl", t)
        ws.diagnostics()
    made = []
    signature_of = workspace._signature_of
    monkeypatch.setattr(workspace, "_signature_of", lambda impls: made.append(impls) or signature_of(impls))
    ws.set_document("robot_03.tdl", renamed)
    now = _key(ws.diagnostics())
    changed = ws._index.changed_names
    assert made and len(made) <= len(changed)  # (each changed name a referenced one at most once)
    monkeypatch.undo()
    assert now == _fresh({**texts, "robot_03.tdl": renamed})


def test_a_keystroke_in_the_task_file_checks_only_the_composite_tasks_it_changed(tmp_path: Path,
                                                                                  monkeypatch) -> None:
    """Typing in a reference of the task file (the robot side unchanged) asks composite_diagnostics only
    for the composite task parsed again; the others keep their part of the list, and the result is a
    fresh workspace's."""
    ws, texts = _checked_workspace(tmp_path)
    text = texts["tasks.tdl"]
    refs = list(re.finditer(r"^\s+([A-Za-z_]\w*)\(", text, re.M))
    asked = []
    check = Workspace.composite_diagnostics
    monkeypatch.setattr(Workspace, "composite_diagnostics", lambda self, ct: asked.append(ct) or check(self, ct))
    for m in refs[10:40:6]:
        for new in (text[:m.end(1)] + "x" + text[m.end(1):], text):  # a reference to an unknown name, and back
            asked.clear()
            ws.set_document("tasks.tdl", new)
            now = _key(ws.diagnostics())
            assert len(asked) == 1 and asked[0].range.start.line <= text.count("\n", 0, m.start(1)) + 1
            assert now == _fresh({**texts, "tasks.tdl": new})
