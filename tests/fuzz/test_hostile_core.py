"""tdl_core on the hostile inputs of issue 13: a located diagnostic, never an exception, and ranges
that are inside the document and ordered."""

from __future__ import annotations

import pytest

from tdl_core import Position, Workspace, parse_document
from tdl_core.checks import MAX_FILE_NAME, check_document, max_matching
from tdl_core.text import LineIndex

from . import hostile


def diagnostics(text: str, name: str = "h.tdl"):
    ws = Workspace()
    ws.set_document(name, text)
    found = ws.all_diagnostics()
    assert_ranges_sane(text, found)
    return found


def assert_ranges_sane(text: str, found) -> None:
    index = LineIndex(text.replace("\r\n", "\n").replace("\r", "\n"))
    for d in found:
        assert d.range.start <= d.range.end, d
        for p in (d.range.start, d.range.end):
            assert 0 <= p.line < index.line_count, d
            assert 0 <= p.column <= len(index.line_text(p.line)), d


def test_sync_number_beyond_int_limit_is_a_located_error():
    found = diagnostics(hostile.sync_digits(4301))
    [d] = [d for d in found if d.code == "TDL001"]
    assert "sync group number too long (4301 digits" in d.message
    assert (d.range.start.line, d.range.start.column) == (5, 16)
    assert not [d for d in diagnostics(hostile.sync_digits(18)) if d.is_error]


@pytest.mark.parametrize("text", [hostile.yaml_flow(500), hostile.yaml_block(500)], ids=["flow", "block"])
def test_deeply_nested_yaml_is_a_tdl202(text):
    found = diagnostics(text)
    assert [d.code for d in found] == ["TDL202"]
    assert "nested too deeply" in found[0].message


def test_a_thousand_tasks_for_a_thousand_robots_match():
    found = diagnostics(hostile.robots_and_tasks(1000))
    assert not [d for d in found if d.code == "TDL108"]
    # one robot fewer than tasks: the warning, with the right count
    text = hostile.robots_and_tasks(1000).replace("robot r999:\n    simpleAction go():", "robot r999:\n    simpleAction other():")
    [d] = [d for d in diagnostics(text) if d.code == "TDL108"]
    assert "needs 1000 robots at once, but at most 999" in d.message


def test_matching_follows_augmenting_paths_of_any_length_without_recursion():
    n = 5000
    # greedy puts task i on robot i+1; the last task needs robot n-1, and every task must shift by one
    options = [[f"r{i + 1}", f"r{i}"] for i in range(n - 1)] + [[f"r{n - 1}"]]
    assert max_matching(options) == n
    assert max_matching([["a"], ["a"], ["a", "b"]]) == 2
    assert max_matching([["a", "b"]] * 3) == 2
    assert max_matching([]) == 0 and max_matching([[]]) == 0


def brute_matching(options):
    from itertools import permutations
    robots = sorted({r for o in options for r in o})
    best = 0
    for k in range(len(options), 0, -1):
        for rows in __import__("itertools").combinations(range(len(options)), k):
            for perm in permutations(robots, k):
                if all(perm[j] in options[rows[j]] for j in range(k)):
                    return k
    return best


def test_matching_equals_brute_force_on_small_cases():
    import random
    rng = random.Random(13)
    for _ in range(300):
        rows = rng.randint(0, 5)
        robots = [f"r{i}" for i in range(rng.randint(0, 5))]
        options = [rng.sample(robots, rng.randint(0, len(robots))) for _ in range(rows)]
        assert max_matching(options) == brute_matching(options), options


def test_duplicate_parameters_each_reported_once():
    found = check_document(parse_document("p.tdl", "robot r:\n    simpleAction go(a, b, a, a, c, b):\n        pass\n"))
    assert [(d.code, d.range.start.column) for d in found] == [("TDL101", 26), ("TDL101", 29), ("TDL101", 35)]
    big = check_document(parse_document("p.tdl", hostile.many_parameters(20000, distinct=False)))
    assert len(big) == 19999


def test_error_in_every_robot_each_reported():
    found = diagnostics(hostile.error_in_every_robot(300))
    assert len([d for d in found if d.code == "TDL001"]) == 300


@pytest.mark.parametrize("text", [
    "robot r:\n    simpleAction go():\n        pass\n  \v\n",
    "robot r:\n  \v  \n    simpleAction go():\n        pass\n",
    "robot r:\n    simpleAction go():\n        pass\n    \v\n    simpleAction b():\n        pass\n",
    "\v\nrobot r:\n    simpleAction go():\n        pass\n",
    "robot r:\n    simpleAction go():\n        pass\n\x0b\x0c\x1c\x85\u2028\n",
])
def test_vertical_tab_and_other_odd_whitespace_give_ordered_ranges(text):
    diagnostics(text)


def test_cr_only_line_endings_are_line_endings():
    lf = "robot r:\n    simpleAction go():\n        x = (\n\ncompositeTask C():\n    task t():\n        go(1):\n"
    want = [(d.code, d.range.start, d.range.end) for d in diagnostics(lf)]
    assert want  # a Python error and a TDL103, on lines 2 and 6
    assert [(d.code, d.range.start, d.range.end) for d in diagnostics(lf.replace("\n", "\r"))] == want
    assert [(d.code, d.range.start, d.range.end) for d in diagnostics(lf.replace("\n", "\r\n"))] == want
    mixed = lf.replace("\n", "\r", 2)
    assert [(d.code, d.range.start, d.range.end) for d in diagnostics(mixed)] == want


def test_names_longer_than_a_file_name_are_tdl401():
    ok = "robot " + "r" * (MAX_FILE_NAME - len(".launch.yaml")) + ":\n    simpleAction go():\n        pass\n"
    assert not diagnostics(ok)
    long = ok.replace("robot r", "robot rr", 1)
    [d] = diagnostics(long)
    assert d.code == "TDL401" and d.range.start == Position(0, 6) and "244 bytes, at most 243" in d.message
    node = ("robot a:\n    simpleAction go():\n        pass\n    rosNode " + "n" * 253 + "():\n        pass\n"
            '    rosNode pkg_x("exe", "' + "m" * 251 + '"):\n        Parameters:\n            a: 1\n')
    assert [(d.code, d.range.start.line) for d in diagnostics(node)] == [("TDL401", 3), ("TDL401", 5)]
    assert not diagnostics(node.replace("n" * 253, "n" * 252).replace("m" * 251, "m" * 250))


def test_the_same_file_reached_twice_is_read_once(tmp_path):
    from tdl_core.files import load_workspace

    d = tmp_path / "d"
    d.mkdir()
    (d / "a.tdl").write_text("robot r:\n    simpleAction go():\n        pass\n")
    (d / "link.tdl").symlink_to(d / "a.tdl")
    (tmp_path / "x").mkdir()
    ws, errors = load_workspace([str(d), str(tmp_path / "x" / ".." / "d" / "a.tdl"), str(d / "link.tdl")])
    assert not errors and len(ws.files) == 1
    assert not [x for x in ws.all_diagnostics() if x.code == "TDL101"]


def test_an_unreadable_subfolder_is_a_tdl000(tmp_path, monkeypatch):
    import os

    from tdl_core.files import load_workspace

    (tmp_path / "ok").mkdir()
    (tmp_path / "ok" / "a.tdl").write_text("robot r:\n    simpleAction go():\n        pass\n")
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked" / "b.tdl").write_text("robot s:\n    simpleAction go():\n        pass\n")
    real = os.scandir

    def scandir(path="."):  # as for a folder of mode 000 (root reads any folder: the mode alone cannot show it)
        if os.fspath(path).endswith("locked"):
            raise PermissionError(13, "Permission denied", os.fspath(path))
        return real(path)
    monkeypatch.setattr(os, "scandir", scandir)
    ws, errors = load_workspace([str(tmp_path)])
    assert len(ws.files) == 1
    assert [(e.path, e.message) for e in errors] == [(str(tmp_path / "locked"), "cannot read folder: Permission denied")]


def test_did_you_mean_is_difflib_on_small_pools_and_bounded_on_big_ones():
    import difflib

    from tdl_core.checks import SUGGEST_POOL, Suggester

    names = ["goTo", "goto_", "kickBall", "kick", "jump", "takeOff", "land"]
    s = Suggester(names, 0.6)
    for word in ["goTO", "kickbal", "lnd", "zzz", "take_off"]:
        assert s(word) == difflib.get_close_matches(word, sorted(names), n=3, cutoff=0.6)
    big = Suggester([f"act{i}" for i in range(10_000)], 0.6, budget=10 * SUGGEST_POOL)
    assert big("act5000x") and len([w for w in (f"w{i}" for i in range(50)) if big(w) is not None]) == 50
    assert big.left >= 0


def test_many_unknown_names_and_afters_are_each_reported():
    robots = "".join(f"robot r{i}:\n    simpleAction act{i}():\n        pass\n" for i in range(3000))
    tasks = "compositeTask C():\n" + "".join(f'    task t{i}():\n        nope{i}(id="i{i}", after("x{i}")):\n'
                                             for i in range(3000))
    found = diagnostics(robots + tasks)
    assert sum(d.code == "TDL102" for d in found) == 3000 and sum(d.code == "TDL104" for d in found) == 3000
