"""Reading `.tdl` files from disk for the CLI and tools: the only I/O tdl_core does."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .project import workspace_files
from .workspace import Workspace


@dataclass(frozen=True)
class LoadError:
    path: str
    message: str


def find_tdl_files(paths: list[str]) -> tuple[list[Path], list[LoadError]]:
    files: list[Path] = []
    errors: list[LoadError] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            # the project file (tdl.toml / [tool.tdl]) says which files under a folder form the workspace
            unreadable: list[OSError] = []
            found, _ = workspace_files(path, unreadable)
            for e in unreadable:  # a subfolder that cannot be listed is said, not silently skipped
                errors.append(LoadError(str(e.filename or p), f"cannot read folder: {e.strerror or e}"))
            found = [Path(p, q.relative_to(os.path.abspath(p))) for q in found]  # as the caller named them
            if not found:
                errors.append(LoadError(p, "no .tdl files in this folder"))
            files.extend(found)
        elif path.is_file():
            files.append(path)
        elif not path.exists():
            errors.append(LoadError(p, "no such file or folder"))
        else:
            errors.append(LoadError(p, "not a regular file or folder"))
    return _distinct(files), errors


def _distinct(files: list[Path]) -> list[Path]:
    """`files` without the ones reached twice (a symlink to another, `x/../d/a.tdl` beside `d/a.tdl`):
    a file is read once, under the first name it was given, never reported a duplicate of itself."""
    seen: set = set()
    out = []
    for f in files:
        try:
            st = os.stat(f)
            key = (st.st_dev, st.st_ino)
        except OSError:
            key = os.path.realpath(f)
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def read_text(path: Path) -> tuple[str | None, LoadError | None]:
    try:
        data = path.read_bytes()
    except OSError as e:
        return None, LoadError(str(path), f"cannot read: {e.strerror or e}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        return None, LoadError(str(path), f"not UTF-8 text (byte {e.start}: {data[e.start:e.start + 1]!r})")
    if text.startswith("\ufeff"):
        text = text[1:]
    return text, None


def load_workspace(paths: list[str]) -> tuple[Workspace, list[LoadError]]:
    ws = Workspace(incremental=False)  # read once: no per-block cache for a next version
    files, errors = find_tdl_files([os.fspath(p) for p in paths])
    for f in files:
        text, err = read_text(f)
        if err:
            errors.append(err)
        else:
            ws.set_document(str(f), text)
    return ws, errors
