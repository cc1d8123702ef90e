"""Document and workspace symbols, folding ranges and semantic tokens, on the shared workspace."""

from __future__ import annotations

import pytest
from lsprotocol import types as lsp

pytestmark = pytest.mark.asyncio(loop_scope="module")

PLAY, ENT, TEAM, TURTLE = "tasks/play.tdl", "tasks/entertain.tdl", "robots/team.tdl", "robots/turtlebot.tdl"
K = lsp.SymbolKind


def tree(symbols) -> list:
    """(name, kind, selection start, children) of hierarchical document symbols."""
    return [(s.name, s.kind, (s.selection_range.start.line, s.selection_range.start.character), tree(s.children or []))
            for s in symbols]


async def doc_symbols(s, rel):
    return await s.client.text_document_document_symbol_async(
        lsp.DocumentSymbolParams(text_document=s.doc(rel)))


async def test_document_symbols_of_a_robot_file(shared):
    syms = await doc_symbols(shared, TURTLE)
    assert all(isinstance(x, lsp.DocumentSymbol) for x in syms)  # hierarchical, not SymbolInformation
    assert tree(syms) == [("turtlebot", K.Class, (1, 6), [
        ("PublishedData", K.Namespace, (2, 1), [("lat", K.Field, (3, 2), []), ("lng", K.Field, (4, 2), [])]),
        ("setup", K.Constructor, (6, 1), []),
        ("goTo", K.Function, (10, 14), []), ("jumpToGoal", K.Function, (15, 14), []),
        ("kickBall", K.Function, (18, 14), []), ("turnLeft", K.Function, (21, 14), []),
        ("odometry_source", K.Module, (24, 9), []), ("move_base", K.Module, (29, 9), []),
    ])]
    robot = syms[0]
    assert (robot.range.start.line, robot.range.end.line, robot.detail) == (1, 31, "robot")
    kids = {k.name: k for k in robot.children}
    assert kids["goTo"].detail == "goTo(lat, lng)"
    assert (kids["PublishedData"].range.start.line, kids["PublishedData"].range.end.line) == (2, 4)
    assert (kids["setup"].range.start.line, kids["setup"].range.end.line) == (6, 8)
    assert (kids["goTo"].range.start.line, kids["goTo"].range.end.line) == (10, 13)
    assert kids["move_base"].detail == 'move_base "move_base" as move_base_node'
    assert kids["odometry_source"].detail == "custom node"
    # each child lies inside its parent, each selection inside its symbol
    for k in robot.children:
        assert robot.range.start.line <= k.range.start.line <= k.range.end.line <= robot.range.end.line
        assert k.range.start.line <= k.selection_range.start.line <= k.range.end.line


async def test_document_symbols_of_a_task_file_with_two_robots(shared):
    assert tree(await doc_symbols(shared, PLAY)) == [("Play_Ball", K.Struct, (1, 14), [
        ("defend_goal", K.Method, (2, 6), [("goTo", K.Event, (3, 2), []), ("jumpToGoal", K.Event, (4, 2), [])]),
        ("shot_ball", K.Method, (6, 6), [("goTo", K.Event, (7, 2), []), ("kickBall", K.Event, (8, 2), [])]),
    ])]
    syms = await doc_symbols(shared, PLAY)
    assert syms[0].children[0].children[1].detail == 'id="1"'
    assert [x.name for x in await doc_symbols(shared, TEAM)] == ["rover", "drone"]
    syms = await doc_symbols(shared, ENT)  # selection ranges after non-ASCII text are in UTF-16
    greet = syms[0].children[1]
    assert greet.children[0].name == "print_" and greet.children[0].range.end.character == 52  # 51 code points


async def test_workspace_symbols(shared):
    async def query(q):
        found = await shared.client.workspace_symbol_async(lsp.WorkspaceSymbolParams(query=q))
        return [(x.name, x.kind, x.container_name, shared.where(x.location)[:3]) for x in found]

    assert await query("goto") == [  # case-insensitive, one per implementation
        ("goTo", K.Function, "rover", (TEAM, 1, 17)), ("goTo", K.Function, "drone", (TEAM, 11, 17)),
        ("goTo", K.Function, "turtlebot", (TURTLE, 10, 14))]
    assert await query("ball") == [
        ("kickBall", K.Function, "drone", (TEAM, 14, 17)), ("kickBall", K.Function, "turtlebot", (TURTLE, 18, 14)),
        ("Play_Ball", K.Struct, None, (PLAY, 1, 14)), ("shot_ball", K.Method, "Play_Ball", (PLAY, 6, 6))]
    every = await query("")
    # 3 robots, 10 actions, 2 composite tasks, 5 tasks
    assert len(every) == 3 + 10 + 2 + 5
    assert await query("no such thing") == []


async def test_folding_ranges(shared):
    async def folds(rel):
        got = await shared.client.text_document_folding_range_async(
            lsp.FoldingRangeParams(text_document=shared.doc(rel)))
        return sorted((f.start_line, f.end_line) for f in got)

    # robot, PublishedData, setup, four actions, two nodes, Parameters
    assert await folds(TURTLE) == [(1, 31), (2, 4), (6, 8), (10, 13), (15, 16), (18, 19), (21, 22),
                                   (24, 27), (29, 31), (30, 31)]
    assert await folds(PLAY) == [(1, 8), (2, 4), (6, 8)]
    assert await folds(TEAM) == [(0, 8), (1, 2), (4, 5), (7, 8), (10, 18), (11, 12), (14, 15), (17, 18)]


def decode(data, legend: lsp.SemanticTokensLegend) -> list[tuple[int, int, int, str, set[str]]]:
    """Relative LSP semantic tokens → absolute (line, start, length, type, modifiers)."""
    out, line, start = [], 0, 0
    for i in range(0, len(data), 5):
        dl, ds, length, ttype, mods = data[i:i + 5]
        line += dl
        start = start + ds if dl == 0 else ds
        out.append((line, start, length, legend.token_types[ttype],
                    {m for b, m in enumerate(legend.token_modifiers) if mods & (1 << b)}))
    return out


async def tokens(s, rel):
    legend = s.result.capabilities.semantic_tokens_provider.legend
    got = await s.client.text_document_semantic_tokens_full_async(
        lsp.SemanticTokensParams(text_document=s.doc(rel)))
    return decode(got.data, legend)


async def test_semantic_tokens_of_a_task_file(shared):
    toks = await tokens(shared, PLAY)
    assert toks[:5] == [
        (1, 0, 13, "keyword", set()),  # compositeTask (line 0 is a comment: nothing)
        (1, 14, 9, "struct", {"declaration"}),  # Play_Ball
        (1, 24, 3, "parameter", {"declaration"}), (1, 28, 3, "parameter", {"declaration"}),  # lat, lng
        (2, 1, 4, "keyword", set()),  # task
    ]
    line4 = [t for t in toks if t[0] == 4]  # \t\tjumpToGoal(id="1"):
    assert line4 == [(4, 2, 10, "function", set()), (4, 13, 2, "keyword", set()), (4, 16, 3, "variable", {"declaration"})]
    line8 = [t for t in toks if t[0] == 8]  # \t\tkickBall(after("1")):
    assert line8 == [(8, 2, 8, "function", set()), (8, 11, 5, "keyword", set()), (8, 17, 3, "variable", set())]
    # sorted, no overlaps
    assert toks == sorted(toks) and all(a[0] < b[0] or a[1] + a[2] <= b[1] for a, b in zip(toks, toks[1:]))


async def test_semantic_tokens_after_non_ascii_text_and_in_robot_files(shared):
    line6 = [t for t in await tokens(shared, ENT) if t[0] == 6]
    # \t\tprint_(args=("grüß 𝄞 dich", "ok"), id="greeted"):  — 𝄞 counts two UTF-16 units
    assert line6 == [(6, 2, 6, "function", set()), (6, 9, 4, "keyword", set()),
                     (6, 38, 2, "keyword", set()), (6, 41, 9, "variable", {"declaration"})]
    toks = await tokens(shared, TURTLE)
    assert (1, 0, 5, "keyword", set()) in toks and (1, 6, 9, "class", {"declaration"}) in toks
    assert (10, 14, 4, "function", {"declaration"}) in toks and (10, 19, 3, "parameter", {"declaration"}) in toks
    assert (29, 9, 9, "namespace", {"declaration"}) in toks  # rosNode move_base(...)
    assert (24, 9, 15, "function", {"declaration"}) in toks  # rosNode odometry_source(): custom code
    # nothing inside the Python and YAML blocks (lines 7-8, 11-13, 30-31 hold code)
    assert [t for t in toks if t[0] in (7, 8, 11, 12, 13, 31)] == []
    assert (30, 2, 10, "keyword", set()) in toks  # Parameters: is TDL, its YAML is not
