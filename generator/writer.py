"""Writing the output tree: only files whose bytes changed are rewritten; stale files can be removed.

A file counts as ours when the previous build's manifest lists it: `--clean` removes those of them the
new build no longer generates (the package of a deleted robot, a deleted node's module), never any
other file.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

MANIFEST = "tdl-build.json"


@dataclass
class WriteStats:
    written: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    stale: list[str] = field(default_factory=list)


def previous_files(out: Path) -> list[str]:
    """The files the last build into `out` generated (from its manifest), or [] if there is none."""
    try:
        data = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(data, dict):
        return []
    files = [f for key in ("files", "stale") if isinstance(data.get(key), list) for f in data[key]]
    return [f for f in files if isinstance(f, str) and _safe(f) and f != MANIFEST]


def _safe(rel: str) -> bool:
    p = Path(rel)
    return not p.is_absolute() and ".." not in p.parts and rel not in ("", ".")


def write_file(path: Path, data: bytes) -> bool:
    """Write `data` to `path` unless it already holds exactly that. Returns True if written."""
    try:
        if path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data:
            return False
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return True


def write_tree(out: Path, files: dict[str, str], previous: list[str], clean: bool) -> WriteStats:
    stats = WriteStats()
    for rel in sorted(files):
        data = files[rel].encode("utf-8")
        if write_file(out / rel, data):
            stats.written.append(rel)
        else:
            stats.unchanged.append(rel)
    stale = sorted(set(previous) - set(files))
    for rel in stale:
        path = out / rel
        if not path.is_file():
            continue
        if clean:
            path.unlink()
            stats.removed.append(rel)
            _prune(path.parent, out)
        else:
            stats.stale.append(rel)
    return stats


def _prune(folder: Path, stop: Path) -> None:
    """Remove `folder` and its parents up to `stop` (excluded) while they are empty."""
    stop = stop.resolve()
    folder = folder.resolve()
    while folder != stop and stop in folder.parents:
        try:
            entries = list(folder.iterdir())
            if [e.name for e in entries] == ["__pycache__"] and all(
                    f.suffix == ".pyc" for f in entries[0].iterdir()):
                for f in entries[0].iterdir():
                    f.unlink()
                entries[0].rmdir()
            folder.rmdir()
        except OSError:
            return
        folder = folder.parent
