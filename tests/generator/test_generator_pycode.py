"""Re-indentation and module-level semantics of the code taken from `.tdl` blocks."""

from __future__ import annotations

import ast

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from generator import pycode
from tdl_core import load_workspace
from tdl_core.checks import all_code_blocks

from generator_helpers import FOOTBALL, THESIS


def same_program(a: str, b: str) -> bool:
    return ast.dump(ast.parse(a)) == ast.dump(ast.parse(b))


def test_tabs_become_four_spaces_per_level():
    src = "if x:\n\tif y:\n\t\tz = 1\n\tw = 2"
    assert pycode.reindent(src, "") == ["if x:", "    if y:", "        z = 1", "    w = 2"]


def test_odd_space_indentation_is_normalised():
    src = "for i in r:\n  if i:\n         pass\n  k = 1"
    assert pycode.reindent(src, "") == ["for i in r:", "    if i:", "        pass", "    k = 1"]


def test_base_prefix_and_blank_lines():
    assert pycode.reindent("a = 1\n\n\tb", "    ")[:2] == ["    a = 1", ""]


def test_continuation_lines_keep_their_relative_indentation():
    src = "if a:\n\tx = f(1,\n\t      2)\n\ty = 1 + \\\n\t\t2"
    out = pycode.reindent(src, "")
    assert out == ["if a:", "    x = f(1,", "          2)", "    y = 1 + \\", "        2"]
    assert same_program(src, "\n".join(out))


def test_thesis_mixed_tab_and_space_continuation():
    # odometry_source of the thesis: a tab, then four spaces inside parentheses
    src = "while True:\n\tq = (\n\t    a.x,\n\t    a.y)\n\tr.sleep()"
    out = pycode.reindent(src, "")
    assert out[2] == "        a.x,"
    assert same_program(src, "\n".join(out))


def test_multiline_strings_are_left_verbatim():
    src = 'if a:\n\ts = """one\n\t\ttwo\n  three"""\n\tt = f"""{s}\n\tx\n"""'
    out = pycode.reindent(src, "    ")
    assert out[2] == "\t\ttwo" and out[3] == '  three"""'
    assert out[5] == "\tx" and out[6] == '"""'
    assert ast.literal_eval(ast.parse("\n".join(out).strip()).body[0].body[0].value) == "one\n\t\ttwo\n  three"


def test_comments_follow_the_code_around_them():
    src = "if a:\n\t# inside\n\tb = 1\n# after\nc = 2"
    assert pycode.reindent(src, "") == ["if a:", "    # inside", "    b = 1", "# after", "c = 2"]


def test_line_count_is_kept():
    src = "a = 1\n\n\nif a:\n\tb = [\n\n\t1]\n"
    assert len(pycode.reindent(src)) == len(src.split("\n"))


def real_blocks():
    blocks = []
    for folder in (THESIS, FOOTBALL):
        if folder.is_dir():
            ws, _ = load_workspace([str(folder)])
            for f in ws.files:
                blocks += [b for b in all_code_blocks(ws.document(f)) if b.language == "python"]
    return blocks


def test_every_real_block_means_the_same_after_reindenting():
    blocks = real_blocks()
    assert len(blocks) > 40
    for b in blocks:
        out = pycode.reindent(b.dedented, "")
        assert len(out) == len(b.dedented.split("\n"))
        assert same_program(b.dedented, "\n".join(out))
        assert all(not ln[: len(ln) - len(ln.lstrip())].count("\t") for ln in out if ln.strip())


# Random programs: statements nested with random indentation characters.
_stmt = st.sampled_from(["x = 1", "y = (1,\n2)", "f(a,\n  b)", "pass", "s = '''a\n  b'''", "# note", "z = x \\\n+ 1"])


@st.composite
def programs(draw, depth=0):
    lines = []
    for _ in range(draw(st.integers(1, 3))):
        if depth < 3 and draw(st.booleans()):
            head = draw(st.sampled_from(["if x:", "for i in y:", "while z:", "def g():", "with c:"]))
            body = draw(programs(depth + 1))
            unit = draw(st.sampled_from(["\t", "  ", "    ", " \t"]))
            lines.append(head)
            lines += [(unit + ln) if ln and not ln.startswith(("+", "2)", "  b", "  b'''")) else ln
                      for ln in body.split("\n")]
        else:
            lines += draw(_stmt).split("\n")
    return "\n".join(lines)


@settings(max_examples=150, deadline=None)
@given(programs())
def test_random_programs_mean_the_same(src):
    try:
        ast.parse(src)
    except SyntaxError:
        return  # the strategy can mix indentations Python rejects; the core reports those
    assert same_program(src, "\n".join(pycode.reindent(src, "")))
    out = pycode.reindent(src, "    ")
    assert len(out) == len(src.split("\n"))
    body = ast.parse("def _():\n" + "\n".join(out) + "\n    pass").body[0].body[:-1]
    assert [ast.dump(s) for s in body] == [ast.dump(s) for s in ast.parse(src).body]


def test_top_level_bindings():
    src = ("import a.b\nfrom c import d as e\nx, (y, *z) = 1, (2, 3)\nfor i in r: pass\n"
           "with o as w: pass\ndef f(k=q): v = 1\nclass C: m = 1\n[t for t in u]\n(n := 5)\n"
           "try:\n  pass\nexcept E as err:\n  pass\nglobal g\nif p:\n  h = 1\n")
    assert pycode.top_level_bindings(ast.parse(src)) == ["a", "e", "x", "y", "z", "i", "w", "f", "C", "n",
                                                         "err", "g", "h"]


def test_global_statements_wrap():
    lines = pycode.global_statements([f"name{i}" for i in range(30)])
    assert len(lines) > 1 and all(len(ln) <= 99 and ln.startswith("    global ") for ln in lines)


def test_star_imports_are_rewritten_on_the_same_line():
    src = "import math\nfrom os.path import *  # all of it\nx = 1"
    lines = pycode.reindent(src)
    out = pycode.rewrite_star_imports(lines, pycode.star_import_lines(ast.parse(src)), "_s")
    assert out[1] == "    _s.import_star('os.path', globals())  # all of it"
    assert len(out) == 3


@pytest.mark.parametrize("name,expected", [("goTo", "goTo"), ("class", "class_"), ("print", "print_")])
def test_identifiers(name, expected):
    import builtins
    assert pycode.identifier(name, set(dir(builtins))) == expected


def test_interface_packages():
    tree = ast.parse("from geometry_msgs.msg import Twist\nimport nav_msgs.msg\nfrom std_srvs import srv\n"
                     "from math import pi\nimport rospy")
    interfaces, modules = pycode.imports(tree)
    assert interfaces == {"geometry_msgs", "nav_msgs", "std_srvs"}
    assert modules == {"geometry_msgs", "nav_msgs", "std_srvs", "math", "rospy"}
