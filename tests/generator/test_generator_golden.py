"""Golden output: the whole tree `tdl build` writes for a small project, compared file by file.

Regenerate after an intended change with `TDL_UPDATE_GOLDEN=1 pytest tests/generator`, then review
the diff (git diff tests/generator/golden) as you would review code.
"""

from __future__ import annotations

import difflib
import importlib
import os
import shutil
from pathlib import Path

from generator import build

build_module = importlib.import_module("generator.build")  # the module (generator.build is the function)
from generator_helpers import FIXTURES, GOLDEN

PROJECT = FIXTURES / "mini"
EXPECTED = GOLDEN / "mini"
PLACEHOLDER = "@PROJECT_ROOT@"
UPDATE = os.environ.get("TDL_UPDATE_GOLDEN", "") not in ("", "0")


def tree(folder: Path) -> dict[str, str]:
    """Every file but the vendored runtime (a byte copy of runtime/, checked by the test below)."""
    return {p.relative_to(folder).as_posix(): p.read_text(encoding="utf-8")
            for p in sorted(folder.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts and build_module.VENDORED not in p.parts}


def test_every_package_carries_the_runtime_byte_for_byte(tmp_path):
    result = build([str(PROJECT)], tmp_path / "out")
    assert result.ok
    runtime = Path(build_module.__file__).resolve().parents[1] / "runtime"
    expected = {p.relative_to(runtime).as_posix(): p.read_bytes() for p in runtime.rglob("*.py")
                if "__pycache__" not in p.parts and p.name not in build_module.VENDOR_SKIP}
    assert "agent.py" in expected and "allocation/allocator.py" in expected and "support.py" in expected
    for pkg in ("alpha_tdl", "beta_tdl"):
        vendored = tmp_path / "out" / "ros2_ws" / "src" / pkg / pkg / build_module.VENDORED
        got = {p.relative_to(vendored).as_posix(): p.read_bytes() for p in vendored.rglob("*.py")}
        assert got == expected, pkg


def normalised(folder: Path) -> dict[str, str]:
    root = PROJECT.resolve().as_posix()
    return {rel: text.replace(root, PLACEHOLDER) for rel, text in tree(folder).items()}


def test_golden_tree(tmp_path):
    result = build([str(PROJECT)], tmp_path / "out")
    assert result.ok
    actual = normalised(tmp_path / "out")
    if UPDATE:
        shutil.rmtree(EXPECTED, ignore_errors=True)
        for rel, text in actual.items():
            (EXPECTED / rel).parent.mkdir(parents=True, exist_ok=True)
            (EXPECTED / rel).write_text(text, encoding="utf-8")
    expected = tree(EXPECTED)
    assert sorted(actual) == sorted(expected), "the set of generated files changed"
    diffs = []
    for rel in sorted(expected):
        if actual[rel] != expected[rel]:
            diffs.append("".join(difflib.unified_diff(expected[rel].splitlines(True), actual[rel].splitlines(True),
                                                      f"golden/{rel}", f"built/{rel}")))
    assert not diffs, "generated files differ from the golden tree (TDL_UPDATE_GOLDEN=1 regenerates):\n" + \
        "\n".join(diffs[:5])


def test_golden_tree_is_not_a_colcon_workspace():
    # `colcon build` run at the top of the repository must not pick the golden packages up.
    assert (GOLDEN / "COLCON_IGNORE").exists()
