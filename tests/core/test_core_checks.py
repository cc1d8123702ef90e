"""Unit tests of individual checks, beside the data-driven snapshots."""

from __future__ import annotations

from tdl_core import Workspace
from tdl_core.checks import max_matching, topic_name_problem


def diagnostics(text: str, name: str = "t.tdl"):
    ws = Workspace()
    ws.set_document(name, text)
    return ws.all_diagnostics()


def test_null_byte_in_python_is_reported_where_it_is():
    (d,) = diagnostics('robot r:\n\tsimpleAction a():\n\t\tx = 1\n\t\ty = "\x00"\n')
    assert d.code == "TDL201" and "null bytes" in d.message
    assert (d.range.start.line, d.range.start.column, d.range.end.column) == (3, 7, 8)


def test_maximum_matching():
    assert max_matching([["a"], ["a", "b"], ["b"]]) == 2
    assert max_matching([["a", "b"], ["a", "b"], ["c"]]) == 3
    assert max_matching([["a", "b"], ["a"], ["b"]]) == 2  # the first task must give way
    assert max_matching([["x"], ["x"], ["x"]]) == 1
    assert max_matching([]) == 0


def test_team_found_only_by_reassigning():
    """Greedy assignment would give robot 'both' to the first task and fail; matching does not."""
    text = ("robot both:\n    simpleAction a():\n        pass\n    simpleAction b():\n        pass\n"
            "robot only_a:\n    simpleAction a():\n        pass\n"
            "compositeTask c():\n    task first():\n        a():\n    task second():\n        b():\n")
    assert [d.code for d in diagnostics(text)] == []
    crowded = text + "    task third():\n        b():\n"
    assert [d.code for d in diagnostics(crowded)] == ["TDL108"]


def test_topic_names():
    for good in ["lat", "/robot/odom", "~/status", "{node}/pose", "a_b/c1", "~"]:
        assert topic_name_problem(good) is None, good
    for bad in ["", "a//b", "a/", "/", "1a", "/a/2b", "~a", "a b", "a-b", "{node/x"]:
        assert topic_name_problem(bad), bad


def test_long_acyclic_chains_have_no_cycle():
    refs = "".join(f'        a(id="n{i}", after("n{i - 1}")):\n' if i else '        a(id="n0"):\n' for i in range(1500))
    text = "robot r:\n    simpleAction a():\n        pass\ncompositeTask c():\n    task t():\n" + refs
    assert [d.code for d in diagnostics(text)] == []
    looped = text.replace('a(id="n0"):', 'a(id="n0", after("n1499")):')
    (d,) = diagnostics(looped)
    assert d.code == "TDL106" and len(d.related) == 1499


def test_unknown_positional_reference_offers_its_names_as_parameters():
    text = ("robot r:\n    simpleAction go():\n        pass\ncompositeTask c(lat, lng):\n    task t():\n"
            "        go():\n        fly(lat, lng):\n")
    (d,) = [d for d in diagnostics(text) if d.code == "TDL102"]
    assert d.data == {"name": "fly", "suggestions": [], "arguments": ["lat", "lng"]}


def test_same_yaml_twice_gives_the_same_diagnostics():
    block = '\trosNode n{i}("pkg", "node{i}"):\n\t\tParameters:\n\t\t\ta: [1\n'
    text = "robot r:\n" + block.format(i=1) + block.format(i=2)
    ds = diagnostics(text)
    assert [(d.code, d.range.start.line) for d in ds] == [("TDL202", 3), ("TDL202", 6)]


def test_the_indexed_capable_robots_are_those_that_implement_every_action_with_its_arity():
    """Workspace.capable_robots (set intersections over an index) against the plain definition."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    import tempfile

    from synthetic import make_workspace

    from tdl_core import load_workspace

    def plain(ws, task):
        return [r for r in ws.robots()
                if all((a := r.action(ref.name)) is not None and a.arity == ref.argument_count
                       for ref in task.actions)]

    with tempfile.TemporaryDirectory() as tmp:
        make_workspace(tmp, robots=8, actions=10, composites=40, seed=3)
        ws, errors = load_workspace([tmp])
    assert not errors
    tasks = [t for ct in ws.composite_tasks() for t in ct.tasks]
    assert tasks and any(ws.capable_robots(t) for t in tasks) and any(len(plain(ws, t)) < 8 for t in tasks)
    for t in tasks:
        assert [r.name for r in ws.capable_robots(t)] == [r.name for r in plain(ws, t)]
