"""`tdl check`: gcc-style text and JSON output, exit codes, and clear errors for bad inputs.

Run as a user would: `python -m tdl_cli.main check ...` in a subprocess, from the repository root.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from tdl_core import Workspace

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
BROKEN = DATA / "projects" / "thesis_broken"
LINE_RE = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<column>\d+): (?P<severity>error|warning|information|hint): "
                     r"(?P<message>.+) \[(?P<code>TDL\d{3})\]$")
SUMMARY_RE = re.compile(r"^(\d+) file\(s\) checked: (\d+) error\(s\), (\d+) warning\(s\), (\d+) note\(s\)$")


def tdl(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    result = subprocess.run([sys.executable, "-m", "tdl_cli.main", "check", *args], cwd=cwd, env=env,
                            capture_output=True, text=True, timeout=120)
    assert "Traceback" not in result.stderr and "Traceback" not in result.stdout, result.stderr
    return result


def rel(path: Path) -> str:
    return os.path.relpath(path, REPO)


def core_diagnostics(folder: Path, hints: bool = True):
    """The same diagnostics computed in this process, for comparison."""
    ws = Workspace()
    for f in sorted(folder.rglob("*.tdl")):
        ws.set_document(str(f), f.read_text(encoding="utf-8"))
    return [d for d in ws.all_diagnostics() if hints or d.severity.value != "hint"]


def test_text_output_is_gcc_style_with_summary_and_exit_1():
    r = tdl(rel(BROKEN))
    assert r.returncode == 1
    lines = r.stdout.rstrip("\n").split("\n")
    *body, summary = lines
    parsed = [LINE_RE.match(ln) for ln in body]
    assert all(parsed), [ln for ln, m in zip(body, parsed) if not m]
    expected = core_diagnostics(BROKEN)
    assert len(parsed) == len(expected)
    for m, d in zip(parsed, expected):  # same order, 1-based positions
        assert m["file"] == rel(Path(d.file))
        assert (int(m["line"]), int(m["column"])) == (d.range.start.line + 1, d.range.start.column + 1)
        assert (m["severity"], m["code"]) == (d.severity.value, d.code)
        # a duplicate names its first definition, as the LSP's related information does
        said = {"first definition": "first defined at", "first use": "first used at"}
        suffix = "".join(f" ({said[r.message]} {rel(Path(r.file))}:{r.range.start.line + 1})"
                         for r in d.related if r.message in said)
        assert m["message"] == d.message + suffix
        if d.code == "TDL101":
            assert "(first defined at " in m["message"]
    assert f"{rel(BROKEN)}/tasks.tdl:9:3: error: no robot implements simple action 'jumpToBal'" in r.stdout
    s = SUMMARY_RE.match(summary)
    assert s, summary
    errors = sum(1 for m in parsed if m["severity"] == "error")
    warnings = sum(1 for m in parsed if m["severity"] == "warning")
    notes = len(parsed) - errors - warnings
    assert tuple(map(int, s.groups())) == (5, errors, warnings, notes)
    assert (errors, warnings) == (19, 2)  # the problems planted in thesis_broken (see test_core_thesis_broken)


def test_json_output_has_the_documented_keys_and_1_based_positions():
    r = tdl(rel(BROKEN), "--format", "json")
    assert r.returncode == 1
    rows = json.loads(r.stdout)
    expected = core_diagnostics(BROKEN)
    assert len(rows) == len(expected)
    for row, d in zip(rows, expected):
        assert set(row) - {"related"} == {"file", "line", "column", "end_line", "end_column", "severity", "code",
                                          "message"}
        assert [(x["file"], x["line"], x["column"], x["message"]) for x in row.get("related", [])] == [
            (rel(Path(r.file)), r.range.start.line + 1, r.range.start.column + 1, r.message) for r in d.related]
        assert row["file"] == rel(Path(d.file))
        assert (row["line"], row["column"]) == (d.range.start.line + 1, d.range.start.column + 1)
        assert (row["end_line"], row["end_column"]) == (d.range.end.line + 1, d.range.end.column + 1)
        assert (row["severity"], row["code"], row["message"]) == (d.severity.value, d.code, d.message)
    youbot_py = [r for r in rows if r["code"] == "TDL201" and r["file"].endswith("youbot.tdl")]
    assert [(r["line"], r["column"], r["end_line"], r["end_column"]) for r in youbot_py] == [(45, 41, 45, 42)]


def test_clean_input_exits_0(tmp_path):
    (tmp_path / "ok.tdl").write_text((DATA / "syntax" / "relaxations.tdl").read_text(encoding="utf-8"))
    r = tdl(str(tmp_path))
    assert r.returncode == 0, r.stdout
    assert r.stdout.strip().splitlines()[-1] == "1 file(s) checked: 0 error(s), 0 warning(s), 0 note(s)"


def test_warnings_and_hints_alone_exit_0(tmp_path):
    (tmp_path / "w.tdl").write_text("robot r:\n    simpleAction a():\n        pass\n    simpleAction b():\n"
                                    "        pass\ncompositeTask c():\n    task t():\n        a(sync(1)):\n")
    r = tdl(str(tmp_path / "w.tdl"))
    assert r.returncode == 0, r.stdout
    assert "w.tdl:8:11: warning: sync(1) has a single member" in r.stdout and "[TDL109]" in r.stdout
    assert "w.tdl:4:18: hint: simple action 'b' is used by no task [TDL301]" in r.stdout
    assert r.stdout.strip().endswith("0 error(s), 1 warning(s), 1 note(s)")
    r = tdl(str(tmp_path / "w.tdl"), "--no-hints", "--format", "json")
    assert r.returncode == 0
    assert [(row["code"], row["severity"], row["line"], row["column"]) for row in json.loads(r.stdout)] == [
        ("TDL109", "warning", 8, 11)]


def test_compat_files_are_clean(compat_dir):
    r = tdl(str(compat_dir), "--no-hints")
    assert r.returncode == 0, r.stdout
    assert r.stdout.strip() == "7 file(s) checked: 0 error(s), 0 warning(s), 0 note(s)"


@pytest.fixture(scope="module")
def bad_inputs(tmp_path_factory):
    """One folder of every kind of input `tdl check` cannot read, and one good file (with a BOM)."""
    root = tmp_path_factory.mktemp("bad")
    (root / "latin1.tdl").write_bytes("robot r\xf6bot:\n".encode("latin-1"))
    (root / "empty").mkdir()
    (root / "empty" / "notes.txt").write_text("not tdl")
    (root / "dir_only").mkdir()
    (root / "dir_only" / "folder.tdl").mkdir()  # a folder named like a .tdl file is searched, not read
    os.mkfifo(root / "pipe.tdl")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(root / "sock.tdl"))
    good = root / "good" / "bom.tdl"
    good.parent.mkdir()
    good.write_bytes(b"\xef\xbb\xbf" + b"robot r:\n    setup:\n        pass\n")
    paths = [root / "nope.tdl", root / "latin1.tdl", root / "empty", root / "dir_only", root / "pipe.tdl",
             root / "sock.tdl", good, good, good.parent]
    yield root, [str(p) for p in paths]
    sock.close()


def test_unreadable_inputs_get_clear_errors(bad_inputs):
    root, paths = bad_inputs
    r = tdl(*paths)
    assert r.returncode == 1
    out = r.stdout
    assert f"{root / 'nope.tdl'}:1:1: error: no such file or folder [TDL000]" in out
    assert f"{root / 'latin1.tdl'}:1:1: error: not UTF-8 text (byte 7: b'\\xf6') [TDL000]" in out
    assert f"{root / 'empty'}:1:1: error: no .tdl files in this folder [TDL000]" in out
    assert f"{root / 'dir_only'}:1:1: error: no .tdl files in this folder [TDL000]" in out
    assert f"{root / 'pipe.tdl'}:1:1: error: not a regular file or folder [TDL000]" in out
    assert f"{root / 'sock.tdl'}:1:1: error: not a regular file or folder [TDL000]" in out
    # the good file is read once although named three times, its BOM dropped: it has no diagnostics
    assert out.strip().splitlines()[-1] == "1 file(s) checked: 6 error(s), 0 warning(s), 0 note(s)"
    assert "bom.tdl" not in out


def test_unreadable_inputs_in_json(bad_inputs):
    root, paths = bad_inputs
    r = tdl(*paths, "--format", "json")
    assert r.returncode == 1
    rows = json.loads(r.stdout)
    assert len(rows) == 6
    for row in rows:
        assert set(row) == {"file", "line", "column", "end_line", "end_column", "severity", "code", "message"}
        assert row["severity"] == "error" and row["code"] == "TDL000" and row["message"]
    assert {Path(row["file"]).name for row in rows} == {"nope.tdl", "latin1.tdl", "empty", "dir_only", "pipe.tdl",
                                                          "sock.tdl"}


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file(tmp_path):
    f = tmp_path / "secret.tdl"
    f.write_text("robot r:\n    setup:\n        pass\n")
    f.chmod(0)
    try:
        r = tdl(str(f))
        assert r.returncode == 1 and "cannot read: Permission denied" in r.stdout
    finally:
        f.chmod(0o644)


def test_unreadable_file_is_a_load_error(tmp_path, monkeypatch):
    """In process, so that it runs as root too: a read that fails is reported, not raised."""
    from tdl_core import load_workspace

    f = tmp_path / "secret.tdl"
    f.write_text("robot r:\n    setup:\n        pass\n")
    original = Path.read_bytes

    def deny(self):
        if self.name == "secret.tdl":
            raise PermissionError(13, "Permission denied", str(self))
        return original(self)

    monkeypatch.setattr(Path, "read_bytes", deny)
    ws, errors = load_workspace([str(tmp_path)])
    assert ws.files == []
    assert [(Path(e.path).name, e.message) for e in errors] == [("secret.tdl", "cannot read: Permission denied")]


