"""docs/diagnostics.md documents every code, and its examples are what the core really reports."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tdl_core import CODES, Workspace

DOC = Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md"


def sections() -> dict[str, list[str]]:
    """code -> the fenced blocks of its section."""
    text = DOC.read_text(encoding="utf-8")
    out = {}
    for m in re.finditer(r"^## (TDL\d{3}) .*?(?=^## |\Z)", text, re.S | re.M):
        out[m.group(1)] = re.findall(r"^```\n(.*?)^```", m.group(0), re.S | re.M)
    return out


def test_every_code_is_documented():
    assert set(CODES) <= set(sections())
    # (TDL000: an input tdl check cannot read; TDL003: tdl-lsp's own, tests/lsp/test_large_documents.py)
    assert set(CODES) | {"TDL000", "TDL003"} == set(sections())


@pytest.mark.parametrize("code", sorted(CODES))
def test_example_output_is_real(code):
    blocks = sections()[code]
    assert len(blocks) >= 2, f"{code}: an example file and its output"
    source, output = blocks[0], blocks[1]
    name = f"{code.lower()}.tdl"
    ws = Workspace()
    ws.set_document(name, source)
    actual = [f"{d.file}:{d.range.start.line + 1}:{d.range.start.column + 1}: {d.severity.value}: "
              f"{d.message} [{d.code}]" for d in ws.all_diagnostics()]
    documented = output.strip().splitlines()
    assert documented, code
    for line in documented:
        assert line in actual, f"{code}: {line!r} not in {actual}"
    assert all(f"[{code}]" in line for line in documented)
