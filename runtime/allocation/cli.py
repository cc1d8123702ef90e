"""``tdl allocate INSTANCE.json [--method thesis|default|optimal] [--time-limit S]``.

Reads an instance (docs/allocation.md), prints the allocation as JSON on
stdout and exits 0; a bad instance or option prints one precise message on
stderr and exits 2.  ``add_arguments`` / ``run`` let the main ``tdl`` CLI
mount this as its ``allocate`` subcommand; ``main`` runs it standalone
(``python -m runtime.allocation.cli``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from .allocator import DEFAULT_TIME_LIMIT, METHODS, TooLarge, allocate
from .instance import InstanceError, loads, parse_instance

EXIT_OK = 0
EXIT_BAD_INPUT = 2


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the ``allocate`` options on ``parser``."""
    parser.add_argument("instance", metavar="INSTANCE.json", help="robots and composite tasks (see docs/allocation.md)")
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="default",
        help="default: most tasks served, then least distance (exact when it can be); "
        "thesis: the thesis's greedy auction; optimal: exact ILP within the time limit",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="print the traceback of an internal error")
    parser.add_argument(
        "--time-limit",
        type=_positive_seconds,
        default=None,
        metavar="S",
        help=f"solver budget in seconds (default {DEFAULT_TIME_LIMIT['default']:g} for default, "
        f"{DEFAULT_TIME_LIMIT['optimal']:g} for optimal)",
    )


def run(args: argparse.Namespace) -> int:
    """Run ``allocate`` for parsed ``args``; returns the exit code."""
    try:
        with open(args.instance, encoding="utf-8") as handle:
            text = handle.read()
    except OSError as error:
        print(f"tdl allocate: cannot read {args.instance}: {error.strerror or error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except UnicodeDecodeError as error:
        print(f"tdl allocate: {args.instance}: not UTF-8 text ({error.reason})", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        # Python's json accepts NaN/Infinity; keep them as floats so the validator
        # rejects them with their exact location.
        data = loads(text)  # strict: duplicate keys, huge integers and deep nesting are reported
        instance = parse_instance(data)
    except json.JSONDecodeError as error:
        print(f"tdl allocate: {args.instance}:{error.lineno}:{error.colno}: invalid JSON: {error.msg}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except InstanceError as error:
        print(f"tdl allocate: {args.instance}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        result = allocate(instance.robots, instance.composite_tasks, method=args.method, time_limit=args.time_limit)
    except TooLarge as error:  # said up front, instead of overrunning the time limit
        print(f"tdl allocate: {args.instance}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(json.dumps(result.to_json(), indent=2, allow_nan=False))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point."""
    parser = argparse.ArgumentParser(prog="tdl allocate", description=__doc__.splitlines()[0])
    add_arguments(parser)
    try:
        code = run(parser.parse_args(argv))
        sys.stdout.flush()
    except BrokenPipeError:  # `... | head`: the reader has seen enough; exit quietly
        quiet_stdout()
        return EXIT_OK
    return code


def quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush into a closed pipe is silent."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
