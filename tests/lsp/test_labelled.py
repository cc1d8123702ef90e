"""A document with labelled blocks (tdl_core.text.LineMap: the language server's large documents,
whose model lines are not their text's) must look to the client exactly like the same document
read at its text lines: every feature's answer, at every position, after every edit."""

from __future__ import annotations

import random

import pytest
from lsprotocol import types as lsp
from pygls.protocol import default_converter

from tdl_lsp import features, python_code
from tdl_lsp.state import ServerState

unstructure = default_converter().unstructure

URI = "file:///robots.tdl"
TASKS = "file:///tasks.tdl"

TASK_TEXT = """compositeTask Play(lat, lng):
    task one():
        goTo(lat, lng, id="g"):
        kick(after("g")):
    task two():
        wave():
        missing(1):
"""


def _robot(rnd: random.Random, i: int) -> str:
    out = [f"robot r{i}:\n"]
    if rnd.random() < 0.4:
        out.append('    PublishedData:\n        lat: "/fix/lat"\n        lng: "/fix/lng"\n')
    if rnd.random() < 0.3:
        out.append("    setup:\n        import math\n        SPEED = 2\n")
    for a in rnd.sample(["goTo(lat, lng)", "kick()", "wave()", f"own{i}(x)", "scan(a, b, c)"], rnd.randint(1, 3)):
        colon = "" if rnd.random() < 0.1 else ":"  # now and then a header without its ':'
        body = rnd.choice(["pass", "x = math.pi\n        return x", "tdl.logger.info('at %s', lat)", "unknown_name()"])
        out.append(f"    simpleAction {a}{colon}\n        {body}\n")
    if rnd.random() < 0.2:
        out.append("    rosNode driver:\n        package: \"drv\"\n        executable: \"drv_node\"\n"
                   "        Parameters:\n            rate: 10\n")
    out.append("\n" if rnd.random() < 0.5 else "# a comment between robots\n")
    return "".join(out)


def _edit(text: str, rnd: random.Random) -> str:
    lines = text.split("\n")
    i = rnd.randrange(len(lines))
    c = rnd.random()
    if c < 0.05:  # a comment above everything
        lines.insert(0, "# a comment")
    elif c < 0.45:  # a line break, mostly in the first robots (everything after it moves)
        i = rnd.randrange(0, min(len(lines), 30)) if rnd.random() < 0.6 else i
        at = rnd.randrange(len(lines[i]) + 1)
        lines[i] = lines[i][:at] + "\n" + (" " * 8 if rnd.random() < 0.5 else "") + lines[i][at:]
    elif c < 0.6:
        del lines[i]
    elif c < 0.85:
        at = rnd.randrange(len(lines[i]) + 1)
        lines[i] = lines[i][:at] + rnd.choice("z(:\" ") + lines[i][at:]
    else:
        lines[i:i] = ["robot extra%d:" % rnd.randrange(1000), "    simpleAction go():", "        pass"]
    return "\n".join(lines)


def _positions(text: str, rnd: random.Random, n: int) -> list[lsp.Position]:
    lines = text.split("\n")
    out = []
    for _ in range(n):
        line = rnd.randrange(len(lines))
        out.append(lsp.Position(line=line, character=rnd.randrange(len(lines[line]) + 1)))
    return out


def _answers(state: ServerState, uri: str, positions: list[lsp.Position], diagnostics) -> dict:
    """Every feature's answer for `uri`, as the client would receive it."""
    out = {"symbols": features.document_symbols(state, uri), "folding": features.folding_ranges(state, uri),
           "tokens": features.semantic_tokens(state, uri), "workspace": features.workspace_symbols(state, "r"),
           "actions": features.code_actions(state, uri, diagnostics)}
    lines = state.lines(uri)
    for k, p in enumerate(positions):
        pos = lines.from_lsp(p)
        out[k] = (features.definition(state, uri, pos), features.references(state, uri, pos, True),
                  features.highlights(state, uri, pos), features.hover(state, uri, pos),
                  features.prepare_rename(state, uri, pos), features.rename(state, uri, pos, "renamed"),
                  features.completion(state, uri, pos), features.signature_help(state, uri, pos),
                  python_code.hover(state, uri, pos), python_code.definition(state, uri, pos),
                  python_code.signature_help(state, uri, pos))
    return unstructure(out)


def _published(state: ServerState, force) -> dict:
    out = state.changed_diagnostics(force=force)
    while state.lint_more():
        pass
    out.update(state.changed_diagnostics(force=force))
    return {uri: unstructure(d) for uri, d in out.items()}


@pytest.mark.parametrize("seed", range(3))
def test_a_labelled_document_answers_as_one_read_at_its_text_lines(seed: int) -> None:
    rnd = random.Random(seed)
    text = "".join(_robot(rnd, i) for i in range(24))
    labelled, plain = ServerState(labelled_above=0), ServerState(labelled_above=10 ** 9)
    for state in (labelled, plain):
        state.python_warnings = python_code.available()
        state.set_text(TASKS, TASK_TEXT)
        state.open.update({URI, TASKS})
        state.set_text(URI, text)
    assert _published(labelled, [URI, TASKS]) == _published(plain, [URI, TASKS])
    for step in range(12):
        text = _edit(text, rnd)
        for state in (labelled, plain):
            state.set_text(URI, text, lazy=True)
        got, want = _published(labelled, [URI, TASKS]), _published(plain, [URI, TASKS])
        assert got == want, f"step {step}: published diagnostics differ"
        assert labelled.ws.document(URI).line_map is not None or not text.startswith("robot")
        assert plain.ws.document(URI).line_map is None
        positions = _positions(text, rnd, 8)
        shown = [lsp.Diagnostic(range=lsp.Range(start=lsp.Position(line=d["range"]["start"]["line"],
                                                                   character=d["range"]["start"]["character"]),
                                                end=lsp.Position(line=d["range"]["end"]["line"],
                                                                 character=d["range"]["end"]["character"])),
                                message=d["message"], code=d.get("code"), data=d.get("data"))
                 for d in want.get(URI, [])][:20]
        b = _answers(plain, URI, positions, shown)
        a = _answers(labelled, URI, positions, shown)
        for key in b:
            assert a[key] == b[key], f"step {step}: {key} differs ({positions[key] if isinstance(key, int) else ''})"
        positions = _positions(TASK_TEXT, rnd, 6)  # (definitions and references from the task file: into robots.tdl)
        assert _answers(labelled, TASKS, positions, []) == _answers(plain, TASKS, positions, [])


def _pair(**kwargs) -> tuple[ServerState, ServerState]:
    out = []
    for above in (0, 10 ** 9):
        state = ServerState(labelled_above=kwargs.get("labelled_above", above) if above == 0 else above)
        state.python_warnings = False
        out.append(state)
    return out[0], out[1]


def test_a_document_that_starts_with_comments_is_labelled_after_them() -> None:
    text = "# a header comment\n\n# another\n" + "".join(_robot(random.Random(i), i) for i in range(8))
    labelled, plain = _pair()
    for state in (labelled, plain):
        state.open.add(URI)
        state.set_text(URI, text)
    assert labelled.ws.document(URI).line_map is not None
    assert _published(labelled, [URI]) == _published(plain, [URI])
    positions = _positions(text, random.Random(1), 12)
    assert _answers(labelled, URI, positions, []) == _answers(plain, URI, positions, [])


def test_formatting_a_labelled_document_replaces_all_of_it() -> None:
    from tdl_lsp.formatting import format_document

    text = "".join(f"robot r{i}:\n  simpleAction go{i}():\n    pass\n" for i in range(6))  # 2-space indents
    labelled, plain = _pair()
    edits = []
    for state in (labelled, plain):
        state.open.add(URI)
        state.set_text(URI, text)
        edits.append(unstructure(format_document(state, URI, lsp.FormattingOptions(tab_size=4, insert_spaces=True))))
    assert edits[0] == edits[1] and edits[0][0]["range"]["end"]["line"] == text.count("\n")


def test_pull_result_ids_change_when_a_line_break_moves_a_labelled_documents_diagnostics() -> None:
    from types import SimpleNamespace

    from tdl_lsp.server import _result_id

    text = "".join(f"robot r{i}:\n    simpleAction go{i}(x)\n        return x\n\n" for i in range(6))
    ids = []
    for state in _pair():
        state.open.add(URI)
        state.set_text(URI, text)
        before = _result_id(SimpleNamespace(state=state), URI)
        state.set_text(URI, text.replace("return x\n", "return x\n\n", 1))  # a line break in r0
        ids.append(before != _result_id(SimpleNamespace(state=state), URI))
    assert ids == [True, True]


def test_a_closed_labelled_file_changed_on_disk_is_published_at_its_new_lines() -> None:
    other = "file:///closed.tdl"
    text = "".join(f"robot r{i}:\n    simpleAction go{i}(x)\n        return x\n\n" for i in range(6))
    got = []
    for state in _pair():
        state.set_text(other, text)  # a workspace file the editor has not open
        state.changed_diagnostics()
        state.set_text(other, text.replace("return x\n", "return x\n\n", 1))  # what a watched-file change reads
        got.append(unstructure(state.changed_diagnostics().get(other)))
    assert got[0] is not None and got[0] == got[1]


def test_a_labelled_document_that_shrinks_is_published_at_its_text_lines() -> None:
    """Below half the threshold a document is read at its text lines again: a block whose label was
    its new text line stays the same object, at another text line than its last publish's."""
    text = "".join(f"robot r{i}:\n    simpleAction go{i}(x)\n        return x\n" for i in range(6))
    big = "robot big:\n" + "".join(f"    simpleAction b{k}():\n        pass\n" for k in range(17))  # 35 lines:
    cut = text.index("robot r5:")  # r5 is then at text line 35, its label (3 lines and 4 of room per block)
    got = []
    for state in (ServerState(labelled_above=4), ServerState(labelled_above=10 ** 9)):
        state.python_warnings = False
        state.open.add(URI)
        state.set_text(URI, text)
        state.changed_diagnostics(force=[URI])
        state.set_text(URI, big + text[cut:])
        got.append(unstructure(state.changed_diagnostics(force=[URI])[URI]))
    assert got[0] == got[1]


@pytest.mark.parametrize("labelled", [False, True], ids=["text-lines", "labelled"])
def test_a_diagnostic_is_published_again_when_its_related_place_in_another_file_moves(labelled: bool) -> None:
    """TDL101 in b.tdl names r3's first definition in a.tdl: a line break above it in a.tdl moves
    that place, and b.tdl's diagnostics are published again (their own ranges did not change)."""
    a, b = "file:///a.tdl", "file:///b.tdl"
    text = "".join(f"robot r{i}:\n    simpleAction go{i}(x):\n        return x\n\n" for i in range(6))
    state = ServerState(labelled_above=0 if labelled else 10 ** 9)
    state.python_warnings = False
    state.open.update({a, b})
    state.set_text(a, text)
    state.set_text(b, "robot r3:\n    simpleAction z():\n        pass\n")
    state.changed_diagnostics(force=[a, b])
    state.set_text(a, text.replace("robot r0:\n", "robot r0:\n\n", 1))
    out = state.changed_diagnostics(force=[a])
    assert b in out
    related = [d.related_information[0].location.range.start.line for d in out[b] if d.related_information]
    assert related == [text.split("\n").index("robot r3:") + 1]
