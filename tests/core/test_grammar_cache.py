"""The LALR tables cache (parser.enable_grammar_cache, which `tdl check` and `tdl-lsp` turn on): a
second process reads the tables the first one wrote instead of building them again. (It is the
fallback for when the tables shipped beside the grammar do not match it: test_grammar_tables.py;
here they are set aside.)"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

SCRIPT = """
import sys
sys.path.insert(0, {repo!r})
import lark.lark
from tdl_core import parse_document, parser
parser._TABLES = False
if {forbid_build}:
    def build(*args, **kwargs):
        raise AssertionError("the grammar was built again, not read from the cache")
    lark.lark.load_grammar = build
assert parser.enable_grammar_cache({folder!r}) is not None
doc = parse_document("r.tdl", "robot r:\\n    simpleAction go():\\n        pass\\n")
assert [a.name for a in doc.robots[0].simple_actions] == ["go"] and not doc.diagnostics
"""


def _run(folder: Path, forbid_build: bool) -> None:
    code = SCRIPT.format(repo=str(REPO), folder=str(folder), forbid_build=forbid_build)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_a_second_process_reads_the_tables_from_the_cache(tmp_path):
    _run(tmp_path, forbid_build=False)
    files = sorted(tmp_path.iterdir())
    assert files, "no cache file was written"
    written = {p: p.stat().st_mtime_ns for p in files}
    _run(tmp_path, forbid_build=True)  # fails if lark builds the grammar again
    assert {p: p.stat().st_mtime_ns for p in sorted(tmp_path.iterdir())} == written
