"""`tdl check | build | allocate | sim`.

Each subcommand lives in its own module and registers itself here; the parsing of arguments is the
only thing this file does.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module, help). Each module has add_arguments(parser) and run(args) -> int.
SUBCOMMANDS = {
    "check": ("tdl_cli.check", "check .tdl files and folders and print diagnostics"),
    "build": ("generator.cli", "generate one ROS 2 package per robot and the mission bundle"),
    "allocate": ("runtime.allocation.cli", "allocate composite tasks of an instance to robots"),
    "launch": ("tdl_cli.launch", "start robots as their generated launch descriptions declare"),
    "mission": ("tdl_cli.mission", "submit, watch and cancel missions; show the team's status"),
    "sim": ("sim.cli", "build, then run the mission in the PyBullet simulation"),
    "serve": ("tdl_cli.serve", "serve the mission web interface and its websocket API for a build"),
    "history": ("tdl_cli.history", "list and export past missions from a build's journal"),
    "format": ("tdl_cli.format", "rewrite .tdl files in the canonical layout (--check: only list them)"),
    "new": ("tdl_cli.new", "scaffold a robot file (tdl new robot NAME) or a project (tdl new project DIR)"),
}


def version() -> str:
    try:
        from importlib.metadata import version as _version

        return _version("tdl")
    except Exception:  # noqa: BLE001 - not installed (run from a checkout)
        return "0.1.0"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser. Only the module of `command` is imported (so that `tdl check` does not
    pay for scipy or pybullet); without a command, every subcommand's own options are loaded."""
    parser = argparse.ArgumentParser(prog="tdl", description="Task Definition Language toolchain")
    parser.add_argument("--version", action="version", version=f"tdl {version()}",
                        help="print the version of tdl and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if command is not None and name != command:
            continue
        try:
            mod = importlib.import_module(module)
        except ImportError as e:  # a part not installed here: say so when used, not at every start
            p.set_defaults(_missing=f"'tdl {name}' is unavailable: {e}")
            continue
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in SUBCOMMANDS else None)
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        _unknown_options(parser, command, unknown)  # exits 2, with the subcommand's usage
    if getattr(args, "_missing", None):
        print(f"tdl: {args._missing}", file=sys.stderr)
        return 2
    from runtime.dds import use_tdl_discovery

    use_tdl_discovery()  # every ROS 2 participant tdl runs or starts discovers the others within a second
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `tdl ... | head`: the reader has seen enough; exit quietly
        try:  # and the interpreter's last flush into the closed pipe must not complain either
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 0
    except RecursionError as e:  # input nested beyond what some stage can follow: not a bug report
        return _internal_error(command, e, argv, "the input is nested too deeply")
    except MemoryError as e:
        return _internal_error(command, e, argv, "out of memory")
    except Exception as e:  # noqa: BLE001 - a bug: one line (the traceback with -v), its own exit status
        return _internal_error(command, e, argv)


def _unknown_options(parser: argparse.ArgumentParser, command: str | None, unknown: list[str]) -> None:
    """A misspelt option: the subcommand's own usage, and the options it may have meant."""
    import difflib

    sub = parser
    for action in parser._actions:  # the subparsers action holds each subcommand's parser
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            sub = action.choices[command]
    known = [o for a in sub._actions for o in a.option_strings]
    hints = []
    for arg in unknown:
        close = difflib.get_close_matches(arg.split("=", 1)[0], known, n=2, cutoff=0.6) if arg.startswith("-") else []
        if close:
            hints.append(f"{arg}: did you mean {' or '.join(close)}?")
    message = f"unrecognized arguments: {' '.join(unknown)}"
    sub.error(message + ("\n" + "\n".join(hints) if hints else ""))


EXIT_INTERNAL_ERROR = 3
"""Exit status of an internal error (1 means "errors found", 2 "bad input or usage")."""


def _internal_error(command: str | None, error: BaseException, argv: list[str], what: str | None = None) -> int:
    verbose = any(a in ("-v", "--verbose") for a in argv)
    if verbose:
        import traceback

        traceback.print_exception(type(error), error, error.__traceback__, file=sys.stderr)
    detail = what or f"{type(error).__name__}: {error}"
    hint = "" if verbose else " (run with -v for the traceback)"
    print(f"tdl {command or ''}: internal error: {detail}{hint}".replace("tdl : ", "tdl: "), file=sys.stderr)
    return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
