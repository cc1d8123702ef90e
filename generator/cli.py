"""`tdl build PROJECT [-o OUT] [--clean] [--format json]`."""

from __future__ import annotations

import argparse
import json
import os
import sys

from tdl_core import Severity

from .build import BuildResult, build
from .viewmodel import Options
from .writer import WriteError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="*", metavar="PROJECT",
                   help="a folder of .tdl files (its workspace files, as its project file tdl.toml or [tool.tdl] "
                        "defines them), or .tdl files (default: the project of the current folder, else .)")
    p.add_argument("-o", "--out", default="build", metavar="OUT",
                   help="output folder (default: build): OUT/ros2_ws/src/<robot>_tdl, OUT/mission, "
                        "OUT/tdl-build.json")
    p.add_argument("--clean", action="store_true",
                   help="remove files of the previous build that this one no longer generates "
                        "(e.g. the package of a deleted robot)")
    p.add_argument("--format", choices=["text", "json"], default="text", help="summary format")
    p.add_argument("--package-version", default=Options.version, metavar="X.Y.Z",
                   help="version of the generated packages (default: %(default)s)")
    p.add_argument("--maintainer", default=Options.maintainer, help="package.xml maintainer (default: %(default)s)")
    p.add_argument("--email", default=Options.email, help="maintainer e-mail (default: %(default)s)")
    p.add_argument("--license", default=Options.license, help="package license (default: %(default)s)")
    p.add_argument("-v", "--verbose", action="store_true", help="list the packages built")


def _display(path) -> str:
    from tdl_cli.check import display_path

    s = display_path(str(path))
    return s if s.endswith("/") else s + "/"


def run(args: argparse.Namespace) -> int:
    if not args.paths:
        from tdl_core.project import default_paths

        args.paths = default_paths()
    from tdl_cli.check import as_json, report

    if "@" not in args.email or args.email.startswith("@") or args.email.endswith("@") or " " in args.email:
        print(f"tdl build: {args.email!r} is not an e-mail address (package.xml needs one)", file=sys.stderr)
        return 2
    options = Options(version=args.package_version, maintainer=args.maintainer, email=args.email,
                      license=args.license)
    try:
        result = build(args.paths, args.out, clean=args.clean, options=options)
    except WriteError as e:  # the build was complete but could not be written: OUT is unchanged
        print(f"tdl build: not built: {e} ({_display(args.out)} is unchanged)", file=sys.stderr)
        return 2
    shown = [d for d in result.diagnostics if d.severity is not Severity.HINT]
    if not result.ok:
        if args.format == "json":
            rows = [as_json(d) for d in shown]
            rows += [{"file": e.path, "line": 0, "column": 0, "end_line": 0, "end_column": 0,
                      "severity": "error", "code": "TDL000", "message": e.message} for e in result.load_errors]
            json.dump({"ok": False, "out": _display(result.out), "diagnostics": rows}, sys.stdout, indent=2)
            sys.stdout.write("\n")
        else:
            report(result.workspace, result.load_errors, shown, "text", out=sys.stdout)
            errors = sum(1 for d in shown if d.is_error) + len(result.load_errors)
            if not result.workspace.files and not result.load_errors:
                print("tdl build: no .tdl files", file=sys.stderr)
            print(f"tdl build: not built: {errors} error(s)", file=sys.stderr)
        return 1
    return _summary(result, shown, args)


def _summary(result: BuildResult, shown, args) -> int:
    from tdl_cli.check import as_json, as_text

    s = result.stats
    n = len(result.packages)
    if args.format == "json":
        json.dump({
            "ok": True, "out": _display(result.out), "seconds": round(result.seconds, 3),
            "packages": result.packages,
            "files": {"written": len(s.written), "unchanged": len(s.unchanged), "removed": s.removed,
                      "stale": s.stale},
            "manifest": os.path.join(_display(result.out), "tdl-build.json"),
            "diagnostics": [as_json(d) for d in shown],
        }, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    for d in shown:
        print(as_text(d))
    if args.verbose:
        for p in result.packages:
            print(f"  {p['package']:<24} {p['path']}")
    changes = f"{len(s.written)} file(s) written, {len(s.unchanged)} unchanged"
    if s.removed:
        changes += f", {len(s.removed)} stale removed"
    print(f"built {n} package{'s' if n != 1 else ''} in {result.seconds:.1f} s → {_display(result.out)} ({changes})")
    if s.stale:
        print(f"{len(s.stale)} stale file(s) of an earlier build left in place (run with --clean to remove): "
              + ", ".join(s.stale[:3]) + (" …" if len(s.stale) > 3 else ""))
    return 0
