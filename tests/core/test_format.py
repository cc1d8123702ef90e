"""`tdl format`: one canonical layout, idempotent, never changing the model (parsed before and after
and compared), code blocks re-indented only; `--check` lists what would change and exits 1."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest

from tdl_core import parse_document
from tdl_core.format import format_text, model_key, normalize_line

REPO = Path(__file__).resolve().parents[2]
COMPAT = REPO.parent / "shared" / "compat" / "original-tdl"
FILES = sorted([*REPO.glob("examples/**/*.tdl"), *REPO.glob("tests/lsp/fixtures/**/*.tdl"),
                *REPO.glob("tests/generator/fixtures/**/*.tdl"), *REPO.glob("tests/core/data/checks/*.tdl"),
                *COMPAT.glob("*.tdl")])

MESSY = '''# header comment

robot   r :


\tPublishedData :
\t\tlat :"lat"
\tsetup:
\t\timport math
\t\tdef f(x):
\t\t\treturn math.sqrt(x)   # keep me
\tsimpleAction go( lat ,lng ):
\t\ttext = """a
\t\t\tmulti-line string"""
\t\tprint(f(lat), text)
\t# about the node
\trosNode gps ("nmea", "driver" ,"--port 1"):
\t\tParameters:
\t\t\trate: 5
compositeTask C( lat,lng ) :
\ttask t( ):

\t\tgo(lat , lng) :
\t\tgo( id = "a" , sync( 1 ) ,after( "b","c" ) , args = ( "x" , 2 ) ):
'''

EXPECTED = '''# header comment

robot r:
    PublishedData:
        lat: "lat"

    setup:
        import math
        def f(x):
            return math.sqrt(x)   # keep me

    simpleAction go(lat, lng):
        text = """a
        \tmulti-line string"""
        print(f(lat), text)

    # about the node
    rosNode gps("nmea", "driver", "--port 1"):
        Parameters:
            rate: 5

compositeTask C(lat, lng):
    task t():
        go(lat, lng):
        go(id="a", sync(1), after("b", "c"), args=("x", 2)):
'''


def test_the_canonical_layout():
    result = format_text(MESSY)
    assert result.problem is None and result.changed
    assert result.text == EXPECTED
    assert format_text(EXPECTED).changed is False


def test_spacing_of_headers_and_references():
    assert normalize_line('simpleAction  go ( a ,b ) :  # c') == "simpleAction go(a, b):  # c"
    assert normalize_line('kick( id="1",after("x") ):') == 'kick(id="1", after("x")):'
    assert normalize_line("lat:'lat'") == "lat: 'lat'"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_idempotent_and_the_model_is_kept(path):
    text = path.read_text(encoding="utf-8")
    before = parse_document(str(path), text)
    result = format_text(text)
    assert result.problem is None
    after = parse_document(str(path), result.text)
    assert model_key(after) == model_key(before)
    assert [d for d in after.diagnostics if d.code in ("TDL001", "TDL002")] == []
    assert format_text(result.text).text == result.text  # idempotent
    tabs = format_text(text, "\t")
    assert model_key(parse_document(str(path), tabs.text)) == model_key(before)
    assert format_text(tabs.text, "\t").text == tabs.text


@pytest.mark.parametrize("path", FILES[:8], ids=lambda p: p.name)
def test_any_layout_of_the_same_file_formats_the_same(path):
    """Re-indent the structure with other units and add blank lines: the canonical text is the same."""
    text = path.read_text(encoding="utf-8")
    canonical = format_text(text).text
    rng = random.Random(path.name)
    for unit in ("  ", "\t"):
        lines = []
        source = format_text(canonical, unit).text
        doc = parse_document("s", source)
        code = {b.first_line + i for r in doc.robots for b in r.code_blocks() for i in range(len(b.stripped))}
        src_lines = source.split("\n")
        for n, ln in enumerate(src_lines):
            lines.append(ln)
            comment = ln.lstrip().startswith("#") or (n + 1 < len(src_lines) and src_lines[n + 1].lstrip().startswith("#"))
            if ln and not comment and n not in code and n + 1 not in code - {b.first_line for r in doc.robots for b in r.code_blocks()} \
                    and rng.random() < 0.3:
                lines.append("")  # blank lines between structural lines
        variant = "\n".join(lines)
        if model_key(parse_document("v", variant)) != model_key(parse_document("c", canonical)):
            continue  # a blank line inside a multi-line string: not a layout variant
        assert format_text(variant).text == canonical, unit


def test_broken_files_are_not_formatted():
    text = "robot r:\n    simpleAction go(:\n        pass\n"
    result = format_text(text)
    assert result.changed is False and result.text == text and "syntax" in result.problem


def test_cli_check_and_write(tmp_path):
    messy, clean = tmp_path / "messy.tdl", tmp_path / "clean.tdl"
    messy.write_text(MESSY, encoding="utf-8")
    clean.write_text(EXPECTED, encoding="utf-8")
    cmd = [sys.executable, "-m", "tdl_cli.main", "format"]
    r = subprocess.run(cmd + ["--check", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and r.stdout.splitlines() == [f"would reformat {messy}"]
    assert messy.read_text(encoding="utf-8") == MESSY  # --check changes nothing
    r = subprocess.run(cmd + [str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and messy.read_text(encoding="utf-8") == EXPECTED
    r = subprocess.run(cmd + ["--check", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout == ""
    (tmp_path / "broken.tdl").write_text("robot r:\n    simpleAction go(:\n        pass\n", encoding="utf-8")
    r = subprocess.run(cmd + ["--check", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "broken.tdl: not formatted" in r.stderr
