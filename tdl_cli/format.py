"""`tdl format [--check] [--diff] PATH...`: rewrite .tdl files in the canonical layout (tdl_core.format)."""

from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

from tdl_core.files import find_tdl_files, read_text
from tdl_core.format import format_text

INDENTS = {"4": "    ", "2": "  ", "tab": "\t"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help=".tdl files, or folders (their workspace files, as the project file defines them; "
                        "default: the project of the current folder, else .)")
    p.add_argument("--check", action="store_true",
                   help="change nothing: list the files that would be reformatted, exit 1 if any")
    p.add_argument("--diff", action="store_true", help="change nothing: print what would change, as a unified diff")
    p.add_argument("--indent", choices=sorted(INDENTS), default="4",
                   help="indentation unit: 4 or 2 spaces, or a tab (default: 4)")


def run(args: argparse.Namespace) -> int:
    if not args.paths:
        from tdl_core.project import default_paths

        args.paths = default_paths()
    files, errors = find_tdl_files(args.paths)
    for e in errors:
        print(f"{e.path}:1:1: error: {e.message} [TDL000]", file=sys.stderr)
    changed = unchanged = failed = 0
    for path in files:
        text, err = read_text(Path(path))
        if err is not None:
            print(f"{err.path}: error: {err.message}", file=sys.stderr)
            failed += 1
            continue
        result = format_text(text, INDENTS[args.indent])
        if result.problem:
            print(f"{path}: not formatted: {result.problem} (see tdl check {path})", file=sys.stderr)
            failed += 1
            continue
        if not result.changed:
            unchanged += 1
            continue
        changed += 1
        if args.diff:
            sys.stdout.writelines(difflib.unified_diff(text.splitlines(True), result.text.splitlines(True),
                                                       f"{path}", f"{path} (formatted)"))
        if args.check:
            print(f"would reformat {path}")
        elif not args.diff:
            Path(path).write_bytes(result.text.encode("utf-8"))
            print(f"reformatted {path}")
    verb = "would be reformatted" if args.check or args.diff else "reformatted"
    print(f"{changed} file(s) {verb}, {unchanged} already formatted"
          + (f", {failed} not formatted" if failed else ""), file=sys.stderr)
    if errors or failed:
        return 1
    return 1 if changed and (args.check or args.diff) else 0
