"""`tdl check PATH...`: gcc-style diagnostics (1-based) or JSON, exit 1 on any error."""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from functools import lru_cache

from tdl_core import Diagnostic, Severity, load_workspace


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help=".tdl files or folders (their workspace files, as the project file defines them)"
                        " (default: the project of the current folder, i.e. the folder of the nearest tdl.toml or [tool.tdl], else .)")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="text: file:line:col: severity: message [code] lines and a summary (default); "
                        "json: a list of {file, line, column, end_line, end_column, severity, code, message, related}")
    p.add_argument("--no-hints", action="store_true", help="do not print hints (e.g. unused actions)")
    p.add_argument("-v", "--verbose", action="store_true", help="print the traceback of an internal error")


@lru_cache(maxsize=4096)
def display_path(path: str) -> str:
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return path
    return rel if not rel.startswith("..") else path


def as_json(d: Diagnostic) -> dict:
    row = {"file": display_path(d.file), "line": d.range.start.line + 1, "column": d.range.start.column + 1,
           "end_line": d.range.end.line + 1, "end_column": d.range.end.column + 1,
           "severity": d.severity.value, "code": d.code, "message": d.message}
    if d.related:  # the other places that explain it (as the LSP's related information)
        row["related"] = [{"file": display_path(r.file), "line": r.range.start.line + 1,
                           "column": r.range.start.column + 1, "message": r.message} for r in d.related]
    return row


# Related information that the one-line text output names: a duplicate's first definition or use.
_RELATED_IN_TEXT = {"first definition": "first defined at", "first use": "first used at"}


def as_text(d: Diagnostic) -> str:
    where = "".join(f" ({_RELATED_IN_TEXT[r.message]} {display_path(r.file)}:{r.range.start.line + 1})"
                    for r in d.related if r.message in _RELATED_IN_TEXT)
    return (f"{display_path(d.file)}:{d.range.start.line + 1}:{d.range.start.column + 1}: "
            f"{d.severity.value}: {d.message}{where} [{d.code}]")


def collect(paths: list[str], hints: bool = True):
    ws, load_errors = load_workspace(paths)
    diags = ws.all_diagnostics()
    if not hints:
        diags = [d for d in diags if d.severity is not Severity.HINT]
    return ws, load_errors, diags


def report(ws, load_errors, diags, fmt: str, out=sys.stdout) -> int:
    """Print diagnostics; return 1 if any error (or unreadable input), else 0."""
    if fmt == "json":
        rows = itertools.chain((as_json(d) for d in diags), (
            {"file": e.path, "line": 1, "column": 1, "end_line": 1, "end_column": 1, "severity": "error",
             "code": "TDL000", "message": e.message} for e in load_errors))
        # One diagnostic per line (json.dump with indent= is pure Python: 9 s for 100k diagnostics),
        # written as made: 60k diagnostics were 60k dicts and one string of them all at once.
        sep = "[\n  "
        for r in rows:
            out.write(sep + json.dumps(r))
            sep = ",\n  "
        out.write("[]\n" if sep == "[\n  " else "\n]\n")
    else:
        for e in load_errors:
            # file:1:1 so that editors' problem matchers place it too
            print(f"{e.path}:1:1: error: {e.message} [TDL000]", file=out)
        for d in diags:
            print(as_text(d), file=out)
        counts = {s: sum(1 for d in diags if d.severity is s) for s in Severity}
        errors = counts[Severity.ERROR] + len(load_errors)
        print(f"{len(ws.files)} file(s) checked: {errors} error(s), {counts[Severity.WARNING]} warning(s), "
              f"{counts[Severity.INFORMATION] + counts[Severity.HINT]} note(s)", file=out)
    return 1 if load_errors or any(d.is_error for d in diags) else 0


def run(args: argparse.Namespace) -> int:
    if not args.paths:
        from tdl_core.project import default_paths

        args.paths = default_paths()
    from tdl_core.parser import enable_grammar_cache

    enable_grammar_cache()  # the parser tables from the last run: ~8 ms instead of 50-150 ms
    import gc

    gc.disable()  # loading allocates what it keeps: collections would free nothing (~13% of a check)
    try:
        ws, load_errors, diags = collect(args.paths, hints=not args.no_hints)
        # and so does the report, whose rows would each trigger collections over the whole model
        return report(ws, load_errors, diags, args.format)
    finally:
        gc.enable()
