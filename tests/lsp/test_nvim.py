"""A real editor: headless Neovim (Debian's, 0.7 or later) opens the football example, receives
diagnostics, types a line, gets completion and a definition; tests/lsp/nvim/drive.lua writes what it
got to a JSON file, checked here against what tdl_core itself says about the same files."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from tdl_core import load_workspace

HERE = Path(__file__).parent
EXAMPLE = HERE.parents[1] / "examples" / "football"
NVIM = shutil.which("nvim")

pytestmark = [
    pytest.mark.skipif(NVIM is None, reason="Neovim is not installed (CI: apt-get install -y neovim)"),
    pytest.mark.skipif(not (EXAMPLE / "tasks.tdl").exists(), reason="examples/football/tasks.tdl is missing"),
]


def _path(uri: str) -> Path:
    return Path(unquote(urlparse(uri).path))


README = HERE.parents[1] / "README.md"


def readme_snippet() -> str:
    """The Lua block of the README's Neovim setup, as a user copies it."""
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"^[ \t]*```lua\n(.*?)^[ \t]*```", text, re.S | re.M)
    assert len(blocks) == 1, "README.md should have one ```lua block (the Neovim setup)"
    return "\n".join(line[2:] if line.startswith("  ") else line for line in blocks[0].split("\n"))


@pytest.mark.parametrize("setup", ["driver", "readme"])
def test_neovim_drives_the_server(tmp_path, setup):
    version = subprocess.run([NVIM, "--version"], capture_output=True, text=True, timeout=30).stdout.split("\n")[0]
    m = re.match(r"NVIM v(\d+)\.(\d+)", version)
    assert m and (int(m[1]), int(m[2])) >= (0, 7), f"drive.lua needs Neovim 0.7 or later, not {version}"
    root = tmp_path / "football"
    shutil.copytree(EXAMPLE, root)
    tasks = root / "tasks.tdl"
    ws, errors = load_workspace([str(root)])
    assert errors == []
    doc = ws.document(str(tasks))
    # type a misspelt copy of the last reference of the first task, on a new line below it
    last = doc.composite_tasks[0].tasks[-1].actions[-1]
    lines = tasks.read_text(encoding="utf-8").split("\n")
    indent = lines[last.range.start.line][: last.name_range.start.column]
    typo = last.name[:-1]
    assert not ws.implementations(typo)
    insert_line = last.range.start.line + 1
    out = tmp_path / "nvim-out.json"
    config = {
        "cmd": [sys.executable, "-m", "tdl_lsp.server"],
        "root": str(root),
        "file": str(tasks),
        "insert_line": insert_line,
        "insert_text": f"{indent}{typo}():",
        "expect_code": "TDL102",
        "completion": {"line": insert_line, "character": len(indent) + 2},
        "definition": {"line": last.name_range.start.line, "character": last.name_range.start.column + 1},
        "out": str(out),
        "timeout_ms": 15000,
    }
    env = dict(os.environ, TDL_NVIM_CONFIG=str(tmp_path / "config.json"))
    if setup == "readme":  # the README's snippet itself starts the server: `tdl-lsp` from PATH
        (tmp_path / "snippet.lua").write_text(readme_snippet(), encoding="utf-8")
        config["snippet"] = str(tmp_path / "snippet.lua")
        env["PATH"] = os.pathsep.join([os.path.dirname(sys.executable), env.get("PATH", "")])
        assert shutil.which("tdl-lsp", path=env["PATH"]), "tdl-lsp is not installed next to this Python"
    (tmp_path / "config.json").write_text(json.dumps(config))
    for var in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_STATE_HOME", "XDG_CACHE_HOME"):
        env[var] = str(tmp_path / var.lower())  # no user config, logs and shada kept out of $HOME
    proc = subprocess.run([NVIM, "--headless", "-u", "NONE", "-i", "NONE", "-n", "-c", f"luafile {HERE / 'nvim' / 'drive.lua'}"],
                          env=env, capture_output=True, text=True, timeout=90, cwd=root)
    assert out.exists(), f"Neovim wrote nothing (rc {proc.returncode}): {proc.stderr[-2000:]}"
    got = json.loads(out.read_text())
    assert "error" not in got, got
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert got["steps"] == ["started", "initial diagnostics", "edited diagnostics", "completion", "definition", "stopped"]
    # diagnostics: the example is clean; after the typed line, exactly one TDL102 on it
    assert got["initial_ok"] is True and got["initial_diagnostics"] == []
    assert got["buffer_line"] == config["insert_text"]
    assert got["edited_ok"] is True
    assert [(d["code"], d["line"], d["character"]) for d in got["edited_diagnostics"]] == [
        ("TDL102", insert_line, len(indent))]
    assert f"did you mean '{last.name}'" in got["edited_diagnostics"][0]["message"]
    if got["events"]:  # pushed diagnostics (Neovim before 0.10): every file of the folder got its own
        assert {_path(e["uri"]) for e in got["events"]} == {Path(f) for f in ws.files}
    # completion: every simple action of the example's robots, none missing, none invented
    assert sorted(i["label"] for i in got["completion"]) == ws.action_names()
    assert all(i["detail"] for i in got["completion"])
    # definition: one location per robot implementing the reference
    expected = sorted((Path(r.file), a.name_range.start.line, a.name_range.start.column)
                      for r, a in ws.implementations(last.name))
    assert len(expected) >= 2
    assert sorted((_path(d["uri"]), d["line"], d["character"]) for d in got["definition"]) == expected
    # the server ended cleanly after Neovim's shutdown + exit
    assert got["exit_code"] == 0
