"""`tdl build` is all or nothing: a failure while writing leaves OUT exactly as it was."""

from __future__ import annotations

import builtins
from pathlib import Path

import pytest

from generator import writer
from generator.writer import WriteError, write_tree


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def failing_open(monkeypatch, after: int):
    real = builtins.open
    count = {"n": 0}

    def fake(path, mode="r", *a, **k):
        if "w" in mode:
            count["n"] += 1
            if count["n"] > after:
                raise OSError(36, "File name too long")
        return real(path, mode, *a, **k)
    monkeypatch.setattr(writer, "open", fake, raising=False)


FILES = {f"pkg/f{i}.txt": f"version 2 of {i}\n" for i in range(6)}


def test_a_failed_first_build_leaves_no_output_and_no_temporary_folder(tmp_path, monkeypatch):
    failing_open(monkeypatch, after=3)
    with pytest.raises(WriteError, match="cannot write .*f3.txt: File name too long"):
        write_tree(tmp_path / "out", FILES, [], False)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_rebuild_changes_nothing(tmp_path, monkeypatch):
    out = tmp_path / "out"
    write_tree(out, {f"pkg/f{i}.txt": f"version 1 of {i}\n" for i in range(6)}, [], False)
    before = snapshot(out)
    failing_open(monkeypatch, after=4)
    with pytest.raises(WriteError):
        write_tree(out, FILES, [], False)
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    monkeypatch.undo()
    stats = write_tree(out, FILES, [], False)
    assert snapshot(out) == {k: v.encode() for k, v in FILES.items()} and len(stats.written) == 6
    stats = write_tree(out, FILES, [], False)
    assert stats.unchanged == sorted(FILES) and not stats.written


def test_out_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "out").write_text("mine")
    with pytest.raises(WriteError, match="not a folder"):
        write_tree(tmp_path / "out", FILES, [], False)
    assert (tmp_path / "out").read_text() == "mine"


LONG = ", ".join(["'(a#b'", "{1: (2, ']')}", "f'{y[\"k\"]}'", "x.y", "r'\\\\'"] * 150)
LONG_BLOCKS = [
    f"x = [{LONG}]\nreturn x",
    f"def f(a):\n\tv = [{LONG},\n\t\t\t1]\n\tif v:  # c\n\t\treturn (v,\n  {LONG})\n\treturn None",
    f"if True:\n    y = 1 + \\\n        2  # {'c' * 3000}\n    # {'d' * 3000}\n    s = '''\n{'e' * 3000}\n  '''\nz = ({LONG}\n  )",
    "class A:\n\tdef m(self):\n\t\treturn {\n\t\t\t" + ", ".join(f"'k{i}': [{i}, '}}']" for i in range(400)) + "}",
]


@pytest.mark.parametrize("source", LONG_BLOCKS)
def test_reindent_of_long_lines_is_what_the_full_tokenizer_gives(source, monkeypatch):
    from generator import pycode

    compile(source if "return" not in source.split("\n")[-1] else "def _():\n" + "\n".join(
        " " + ln for ln in source.split("\n")), "x", "exec")
    fast = pycode._reindent.__wrapped__(source, pycode.INDENT)
    assert any(len(ln) > pycode.LONG_LINE for ln in source.split("\n"))
    monkeypatch.setattr(pycode, "LONG_LINE", 10**9)
    assert fast == pycode._reindent.__wrapped__(source, pycode.INDENT)


def test_a_manifest_with_a_key_twice_names_no_file(tmp_path):
    from generator.writer import previous_files

    (tmp_path / "tdl-build.json").write_text('{"files": ["a.txt"], "files": ["b.txt"]}')
    assert previous_files(tmp_path) == []
    (tmp_path / "tdl-build.json").write_text('{"files": ["a.txt"]}')
    assert previous_files(tmp_path) == ["a.txt"]
