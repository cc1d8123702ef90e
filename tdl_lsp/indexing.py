"""Limits of workspace indexing: which roots are too broad to index, and a budget of files, bytes and
time shared by all roots (an editor opened on `file:///` or a home folder must not make the server
read the whole disk: it stops at the budget and says so)."""

from __future__ import annotations

import os
import time

MAX_FILES = 20_000
MAX_BYTES = 200 * 1024 * 1024
MAX_SECONDS = 30.0


def too_broad(path: str) -> str | None:
    """Why a workspace root is not indexed at all, or None: the file-system root, a home folder or
    one above it (their .tdl files would be every project's)."""
    real = os.path.realpath(path)
    if os.path.dirname(real) == real:
        return "it is the root of the file system"
    home = os.path.realpath(os.path.expanduser("~"))
    if home != os.path.dirname(home) and (real == home or home.startswith(real.rstrip(os.sep) + os.sep)):
        return "it is a home folder or holds one"
    return None


class Budget:
    """Files, bytes and seconds left for indexing; `take` says whether one more file fits."""

    def __init__(self, files: int = MAX_FILES, size: int = MAX_BYTES, seconds: float = MAX_SECONDS) -> None:
        self.files, self.size, self.deadline = files, size, time.monotonic() + seconds
        self.limits = (files, size, seconds)
        self.used_files = self.used_bytes = 0
        self.exceeded: str | None = None

    def take(self, path: str) -> bool:
        if self.exceeded is not None:
            return False
        try:
            size = os.stat(path).st_size
        except OSError:
            size = 0
        if self.used_files + 1 > self.files:
            self.exceeded = f"more than {self.files} .tdl files"
        elif self.used_bytes + size > self.size:
            self.exceeded = f"more than {self.size // (1024 * 1024)} MB of .tdl files"
        elif time.monotonic() > self.deadline:
            self.exceeded = f"indexing took more than {self.limits[2]:g} s"
        if self.exceeded is not None:
            return False
        self.used_files += 1
        self.used_bytes += size
        return True
