"""Shared helpers for the tdl_core tests: paths, and the one snapshot comparison of the data tests.

A case under `data/` is a `.tdl` file (a workspace of that file alone) or a folder under
`data/projects/` (a workspace of every `.tdl` file in it). Its expected diagnostics live beside it in
`<case>.expected`. Regenerate with `TDL_UPDATE_SNAPSHOTS=1 pytest tests/core`, then review the diff
by hand: a snapshot is only right once someone has checked every line of it against the source.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
DATA = HERE / "data"
SHARED = REPO / ".." / "shared"
COMPAT = SHARED / "compat" / "original-tdl"
UPDATE = os.environ.get("TDL_UPDATE_SNAPSHOTS", "") not in ("", "0")


def snapshot_cases() -> list[Path]:
    """Every case: `.tdl` files in the groups under data/, and the folders under data/projects/."""
    files = sorted(p for p in DATA.glob("*/*.tdl") if p.parent.name != "projects")
    projects = sorted(p for p in (DATA / "projects").iterdir() if p.is_dir())
    return files + projects


def case_files(case: Path) -> list[Path]:
    return [case] if case.is_file() else sorted(case.rglob("*.tdl"))


def expected_path(case: Path) -> Path:
    return case.with_suffix(".expected") if case.is_file() else case.parent / (case.name + ".expected")


def _excerpt(text: str, rng) -> str:
    """What a range covers, to check a snapshot against the source by eye."""
    from tdl_core import LineIndex

    index = LineIndex(text)
    start, end = index.offset(rng.start), index.offset(rng.end)
    if start == end:
        before = text[max(0, start - 12):start].rsplit("\n", 1)[-1]
        after = text[start:start + 12].split("\n", 1)[0]
        return f"at {before!r}‸{after!r}"
    covered = text[start:end]
    first = covered.split("\n", 1)[0]
    more = "…" if "\n" in covered else ""
    if len(first) > 50:
        first, more = first[:50], "…"
    return f"«{first}{more}»"


def render_diagnostics(case: Path) -> str:
    """The diagnostics of a case, one per line: file:line:col-line:col (1-based, end exclusive),
    severity, code, message, the text covered; then related places and the quick-fix data."""
    from tdl_core import Workspace

    root = case.parent if case.is_file() else case
    ws = Workspace()
    texts = {}
    for f in case_files(case):
        text = f.read_text(encoding="utf-8")
        name = f.relative_to(root).as_posix()
        texts[name] = text
        ws.set_document(name, text)
    lines = [f"# {case.relative_to(DATA).as_posix()}: lines and columns 1-based, ranges end-exclusive"]

    def where(file: str, rng) -> str:
        return (f"{file}:{rng.start.line + 1}:{rng.start.column + 1}-"
                f"{rng.end.line + 1}:{rng.end.column + 1}")

    for d in ws.all_diagnostics():
        lines.append(f"{where(d.file, d.range)}: {d.severity.value} {d.code}: {d.message}  "
                     f"{_excerpt(texts[d.file], d.range)}")
        for r in d.related:
            lines.append(f"    related {where(r.file, r.range)}: {r.message}  {_excerpt(texts[r.file], r.range)}")
        if d.data is not None:
            lines.append(f"    data {json.dumps(d.data, sort_keys=True)}")
    return "\n".join(lines) + "\n"


def compare_snapshot(case: Path) -> None:
    """THE snapshot helper: the rendered diagnostics of `case` must equal its `.expected` file."""
    actual = render_diagnostics(case)
    path = expected_path(case)
    if UPDATE:
        if not path.exists() or path.read_text(encoding="utf-8") != actual:
            path.write_text(actual, encoding="utf-8")
        return
    if not path.exists():
        pytest.fail(f"no snapshot {path.relative_to(REPO)}: run with TDL_UPDATE_SNAPSHOTS=1, then review it")
    expected = path.read_text(encoding="utf-8")
    assert actual == expected, f"diagnostics of {case.relative_to(REPO)} differ from {path.name}"


class _Snapshots:
    data = DATA
    compare = staticmethod(compare_snapshot)
    cases = staticmethod(snapshot_cases)
    expected_path = staticmethod(expected_path)
    render = staticmethod(render_diagnostics)


@pytest.fixture
def snapshots() -> _Snapshots:
    return _Snapshots()


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def compat_dir() -> Path:
    if not COMPAT.is_dir():
        pytest.skip(f"{COMPAT} is absent: the thesis's original .tdl files live in ../shared beside the repo")
    return COMPAT


def pytest_generate_tests(metafunc):
    if "snapshot_case" in metafunc.fixturenames:
        cases = snapshot_cases()
        metafunc.parametrize("snapshot_case", cases, ids=[c.relative_to(DATA).as_posix() for c in cases])
