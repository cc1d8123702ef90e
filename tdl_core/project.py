"""The project file: which `.tdl` files form a workspace, read the same way by every tool.

A project is a folder with a `tdl.toml`, or a `pyproject.toml` with a `[tool.tdl]` table:

    sources = ["robots", "missions"]   # folders searched for .tdl files (default: the whole root)
    exclude = ["tests", "**/fixtures"] # paths not part of the workspace (added to the defaults)

Paths are relative to the project's root (the folder holding the file). Hidden folders and `build`,
`install`, `log`, `node_modules` are never searched. A pattern without `/` matches a file or folder
of that name anywhere; one with `/` matches the path relative to the root (`*` and `?` as in shell
globs, `**/` any number of folders); a match excludes everything under it.

`tdl check`, `tdl build` and the language server all call `workspace_files` (via
`tdl_core.files.find_tdl_files` or directly), so the CLI and the editor never disagree about which
files form the workspace. Reading the project file is the only I/O here besides listing folders.
"""

from __future__ import annotations

import fnmatch
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

PROJECT_FILE = "tdl.toml"
DEFAULT_EXCLUDES = ("build", "install", "log", "node_modules")
"""Folder names never searched (besides hidden folders): colcon's and npm's output."""


@dataclass(frozen=True)
class Project:
    root: Path
    file: Path | None = None  # tdl.toml or pyproject.toml; None: no project file (the defaults)
    sources: tuple[str, ...] = (".",)
    exclude: tuple[str, ...] = ()
    problems: tuple[str, ...] = field(default=(), compare=False)  # what was wrong in the file

    # ---------------------------------------------------------------- membership
    def _relative(self, path: Path) -> PurePosixPath | None:
        try:
            return PurePosixPath(Path(os.path.abspath(path)).relative_to(self.root).as_posix())
        except ValueError:
            return None

    def excluded(self, path: str | os.PathLike) -> bool:
        """Whether `path` (a file or folder) is excluded by the defaults or the project's patterns."""
        rel = self._relative(Path(path))
        if rel is None:
            return False
        parts = rel.parts if str(rel) != "." else ()
        if any(_default_excluded(name) for name in parts):
            return True
        return any(_matches(parts, pattern) for pattern in self.exclude)

    def contains(self, path: str | os.PathLike) -> bool:
        """Whether a `.tdl` file at `path` belongs to the workspace: under a source folder, not excluded."""
        rel = self._relative(Path(path))
        if rel is None:
            return False
        if not any(_under(rel, PurePosixPath(s)) for s in self.sources):
            return False
        return not self.excluded(path)

    def searches(self, folder: str | os.PathLike) -> bool:
        """Whether the workspace reaches into `folder`: it is not excluded, and it is under a source
        folder or holds one."""
        rel = self._relative(Path(folder))
        if rel is None or self.excluded(folder):
            return False
        return any(_under(rel, PurePosixPath(s)) or _under(PurePosixPath(s), rel) for s in self.sources)

    def files(self, under: str | os.PathLike | None = None, errors: list[OSError] | None = None) -> list[Path]:
        """The workspace's `.tdl` files (under folder `under` only, if given), sorted."""
        base = Path(os.path.abspath(under)) if under is not None else self.root
        if self._relative(base) is None:  # a folder outside the project: the defaults only
            return _walk(base, lambda d: False, errors)
        roots = []
        for s in self.sources:
            src = Path(os.path.normpath(self.root / s))
            if _under_path(base, src):
                roots.append(base)
            elif _under_path(src, base):
                roots.append(src)
        found: list[Path] = []
        for r in dict.fromkeys(roots):
            found.extend(_walk(r, self.excluded, errors))
        return sorted(dict.fromkeys(f for f in found if not self.excluded(f)))


def _default_excluded(name: str) -> bool:
    return (name.startswith(".") and name not in (".", "..")) or name in DEFAULT_EXCLUDES


def _under(rel: PurePosixPath, folder: PurePosixPath) -> bool:
    folder_parts = tuple(p for p in folder.parts if p != ".")
    return tuple(p for p in rel.parts if p != ".")[: len(folder_parts)] == folder_parts


def _under_path(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def _glob_re(pattern: str) -> re.Pattern:
    out = []
    i = 0
    while i < len(pattern):
        if pattern.startswith("**/", i):
            out.append("(?:[^/]+/)*")
            i += 3
        elif pattern.startswith("**", i):
            out.append(".*")
            i += 2
        else:
            ch = pattern[i]
            out.append("[^/]*" if ch == "*" else "[^/]" if ch == "?" else re.escape(ch))
            i += 1
    return re.compile("".join(out) + r"\Z")


def _matches(parts: tuple[str, ...], pattern: str) -> bool:
    pattern = pattern.strip().rstrip("/")
    if pattern.startswith("./"):
        pattern = pattern[2:]
    if not pattern:
        return False
    if "/" not in pattern:
        return any(fnmatch.fnmatchcase(p, pattern) for p in parts)
    rx = _glob_re(pattern.lstrip("/"))
    return any(rx.match("/".join(parts[:i])) for i in range(1, len(parts) + 1))


def _walk(folder: Path, excluded, errors: list[OSError] | None = None) -> list[Path]:
    """The .tdl files under `folder`; a folder that cannot be listed is added to `errors` (if given)."""
    out = []
    for root, dirs, files in os.walk(folder, onerror=errors.append if errors is not None else None):
        dirs[:] = sorted(d for d in dirs if not _default_excluded(d) and not excluded(os.path.join(root, d)))
        out.extend(Path(root, f) for f in sorted(files) if f.endswith(".tdl"))
    return [p for p in out if p.is_file()]


# ---------------------------------------------------------------- reading the project file

def _read(file: Path) -> tuple[dict | None, str | None]:
    """The TDL table of a project file (None if it has none), and an error message."""
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        return None, f"{file}: cannot read: {e}"
    except tomllib.TOMLDecodeError as e:
        return ({} if file.name == PROJECT_FILE else None), f"{file}: not valid TOML: {e}"
    if file.name == PROJECT_FILE:
        return data, None
    tool = data.get("tool")
    table = tool.get("tdl") if isinstance(tool, dict) else None
    return (table if isinstance(table, dict) else None), None


def _strings(table: dict, key: str, file: Path, problems: list[str]) -> tuple[str, ...] | None:
    value = table.get(key)
    if value is None:
        return None
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        problems.append(f"{file}: '{key}' must be a list of strings")
        return None
    return tuple(value)


def load_project(file: str | os.PathLike) -> Project:
    """The project described by `file` (a tdl.toml, or a pyproject.toml with [tool.tdl])."""
    file = Path(os.path.abspath(file))
    table, error = _read(file)
    problems = [error] if error else []
    table = table or {}
    sources = _strings(table, "sources", file, problems) or (".",)
    exclude = _strings(table, "exclude", file, problems) or ()
    for key in table:
        if key not in ("sources", "exclude", "name"):
            problems.append(f"{file}: unknown key {key!r} (known: sources, exclude, name)")
    return Project(file.parent, file, sources, exclude, tuple(problems))


def find_project_file(start: str | os.PathLike) -> Path | None:
    """The nearest tdl.toml, or pyproject.toml with a [tool.tdl] table, in `start` or above."""
    here = Path(os.path.abspath(start))
    if not here.is_dir():
        here = here.parent
    for folder in (here, *here.parents):
        candidate = folder / PROJECT_FILE
        if candidate.is_file():
            return candidate
        py = folder / "pyproject.toml"
        if py.is_file() and _read(py)[0] is not None:
            return py
    return None


def find_project(start: str | os.PathLike) -> Project:
    """The project `start` (a file or folder) belongs to; without a project file, the defaults
    rooted at `start` (or the folder of a file)."""
    file = find_project_file(start)
    if file is not None:
        return load_project(file)
    here = Path(os.path.abspath(start))
    return Project(here if here.is_dir() else here.parent)


def workspace_files(folder: str | os.PathLike, errors: list[OSError] | None = None) -> tuple[list[Path], Project]:
    """The `.tdl` files under `folder` that belong to the workspace, and the project that says so.

    A folder that the project itself excludes (a test fixture, say) was named on purpose: it is
    searched with the default excludes only."""
    project = folder_project(folder)
    return project.files(folder, errors), project


def folder_project(folder: str | os.PathLike) -> Project:
    """The rules that apply under `folder`: its project's, unless the project excludes the folder
    itself (then the defaults, rooted at the folder)."""
    project = find_project(folder)
    if project.file is not None and not project.searches(folder):
        return Project(Path(os.path.abspath(folder)))
    return project


def in_workspace(folder: str | os.PathLike, file: str | os.PathLike) -> bool:
    """Whether `file` is one of the `.tdl` files `workspace_files(folder)` would list (without
    listing them: for file watchers)."""
    if not _under_path(Path(os.path.abspath(file)), Path(os.path.abspath(folder))):
        return False
    return folder_project(folder).contains(file)


def default_paths(cwd: str | os.PathLike = ".") -> list[str]:
    """What a command given no path works on: the whole project the current folder is in (the
    folder of the nearest project file), else the current folder."""
    found = find_project_file(cwd)
    if found is None:
        return [os.fspath(cwd)]
    return [os.path.relpath(found.parent, cwd) if os.path.isabs(found.parent) else os.fspath(found.parent)]
