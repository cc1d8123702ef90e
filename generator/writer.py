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
        data = json.loads((out / MANIFEST).read_text(encoding="utf-8"), object_pairs_hook=_no_duplicates)
    except (OSError, ValueError, RecursionError):  # a manifest with a key twice is not ours: no file is
        return []
    if not isinstance(data, dict):
        return []
    files = [f for key in ("files", "stale") if isinstance(data.get(key), list) for f in data[key]]
    return [f for f in files if isinstance(f, str) and _safe(f) and f != MANIFEST]


def _no_duplicates(pairs: list) -> dict:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        raise ValueError("a key appears twice")
    return obj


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


class WriteError(Exception):
    """The build could not be written; nothing in the output folder was changed."""


def _unchanged(path: Path, data: bytes) -> bool:
    try:
        return path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data
    except OSError:
        return False


def _remove_tree(folder: Path) -> None:
    for root, dirs, names in os.walk(folder, topdown=False):
        for n in names:
            try:
                os.unlink(os.path.join(root, n))
            except OSError:
                pass
        for d in dirs:
            try:
                os.rmdir(os.path.join(root, d))
            except OSError:
                pass
    try:
        os.rmdir(folder)
    except OSError:
        pass


def write_tree(out: Path, files: dict[str, str], previous: list[str], clean: bool) -> WriteStats:
    """Write the build all or nothing: every changed file is first written into a temporary folder
    beside `out` (same file system); only when all of them are written are they moved into place
    (a new `out` is the temporary folder renamed; into an existing one, each file is renamed over
    its old version, which cannot fail for want of space or for a name too long, since the
    temporary path was longer). A failure while writing removes the temporary folder, leaves `out`
    as it was and raises `WriteError` naming the file."""
    stats = WriteStats()
    changed: list[tuple[str, bytes]] = []
    for rel in sorted(files):
        data = files[rel].encode("utf-8")
        if _unchanged(out / rel, data):
            stats.unchanged.append(rel)
        else:
            changed.append((rel, data))
    fresh = not out.exists()
    if not fresh and not out.is_dir():
        raise WriteError(f"{out} exists and is not a folder")
    if changed:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=f".{out.name[:40]}.tdl-", dir=out.parent))
        except OSError as e:
            raise WriteError(f"cannot write into {out.parent}: {e.strerror or e}") from None
        try:
            for rel, data in changed:
                target = staging / rel
                try:
                    target.parent.mkdir(parents=True, exist_ok=True)
                    with open(target, "wb") as f:
                        f.write(data)
                    os.chmod(target, 0o644)
                except OSError as e:
                    raise WriteError(f"cannot write {out / rel}: {e.strerror or e}") from None
            if fresh:
                os.chmod(staging, 0o755)
                for root, dirs, _ in os.walk(staging):
                    for d in dirs:
                        os.chmod(os.path.join(root, d), 0o755)
                os.rename(staging, out)
            else:
                for rel, _ in changed:
                    (out / rel).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(staging / rel, out / rel)
        except WriteError:
            _remove_tree(staging)
            raise
        except OSError as e:
            _remove_tree(staging)
            raise WriteError(f"cannot write into {out}: {e.strerror or e}") from None
        if staging.exists():
            _remove_tree(staging)
        stats.written.extend(rel for rel, _ in changed)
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
