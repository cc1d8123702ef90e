"""docs/language.md: every example is real. The `tdl` blocks of a section form one workspace that
checks clean, or reports exactly the diagnostics of the section's `text` block; each is in the
canonical layout; `toml` blocks are valid project files; `python` blocks are what tdl build writes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tdl_core import Severity, Workspace
from tdl_core.format import format_text
from tdl_core.project import load_project

DOC = Path(__file__).resolve().parents[2] / "docs" / "language.md"


def sections() -> dict[str, dict[str, list[str]]]:
    text = DOC.read_text(encoding="utf-8")
    out = {}
    for m in re.finditer(r"^## (.+?)\n(.*?)(?=^## |\Z)", text, re.S | re.M):
        blocks: dict[str, list[str]] = {}
        for lang, body in re.findall(r"^```(\w+)\n(.*?)^```", m.group(2), re.S | re.M):
            blocks.setdefault(lang, []).append(body)
        out[m.group(1)] = blocks
    return out


SECTIONS = sections()
WITH_TDL = [name for name, blocks in SECTIONS.items() if "tdl" in blocks]


def _workspace(name: str) -> Workspace:
    ws = Workspace()
    for i, source in enumerate(SECTIONS[name]["tdl"]):
        ws.set_document(f"example{i}.tdl", source)
    return ws


def test_the_reference_covers_the_language():
    text = DOC.read_text(encoding="utf-8")
    for construct in ("robot", "compositeTask", "task", "simpleAction", "rosNode", "setup:", "PublishedData:",
                      "Parameters:", 'id="', "after(", "sync(", "args=", "positional", "Indentation"):
        assert construct in text, construct
    assert len(WITH_TDL) >= 3


@pytest.mark.parametrize("name", WITH_TDL)
def test_examples_check_as_documented(name):
    ws = _workspace(name)
    actual = sorted(f"{d.severity.value}: {d.message} [{d.code}]" for d in ws.all_diagnostics()
                    if d.severity is not Severity.HINT)
    documented = sorted(line.strip() for block in SECTIONS[name].get("text", []) for line in block.splitlines()
                        if line.strip())
    assert actual == documented


@pytest.mark.parametrize("name", WITH_TDL)
def test_examples_are_in_the_canonical_layout(name):
    for source in SECTIONS[name]["tdl"]:
        result = format_text(source)
        assert result.problem is None and not result.changed, result.text


def test_project_file_examples_are_valid(tmp_path):
    blocks = [b for s in SECTIONS.values() for b in s.get("toml", [])]
    assert blocks
    for body in blocks:
        (tmp_path / "tdl.toml").write_text(body, encoding="utf-8")
        assert load_project(tmp_path / "tdl.toml").problems == ()


def test_generated_python_is_what_tdl_build_writes(tmp_path):
    build = pytest.importorskip("generator.build")
    checked = 0
    for name, blocks in SECTIONS.items():
        if "python" not in blocks or "tdl" not in blocks:
            continue
        src = tmp_path / name.replace(" ", "_").replace("`", "")
        src.mkdir()
        for i, source in enumerate(blocks["tdl"]):
            (src / f"example{i}.tdl").write_text(source, encoding="utf-8")
        result = build.build([str(src)], tmp_path / "out" / src.name)
        assert result.ok, [d.message for d in result.diagnostics]
        generated = [ln.rstrip() for p in sorted((tmp_path / "out" / src.name).rglob("robot.py"))
                     for ln in p.read_text(encoding="utf-8").split("\n") if not ln.strip().startswith("#")]
        for body in blocks["python"]:
            shown = [ln.rstrip() for ln in body.strip().split("\n")]
            at = next((i for i in range(len(generated)) if generated[i:i + len(shown)] == shown), None)
            assert at is not None, body  # the lines shown, in this order, comment lines aside
            checked += 1
    assert checked
