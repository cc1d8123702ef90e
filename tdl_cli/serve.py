"""`tdl serve BUILD [--host H] [--port P] [--tiles URL]`: the mission web interface.

Serves the web app on http://HOST:PORT/ and its websocket API on /ws, bridged to the runtime's
/tdl/... topics; prints the URL with the control token (kept in BUILD/web/token, mode 0600);
journals missions and events in BUILD/journal.sqlite. Binds 127.0.0.1 unless told otherwise.
Ends on Ctrl-C or SIGTERM. See docs/web.md.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("build", metavar="BUILD", nargs="?", default="build", help="the tdl build folder (default: build)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: any free port)")
    p.add_argument("--any-port-if-taken", action="store_true",
                   help="when PORT is taken, listen on any free port instead of failing (the URL says which)")
    p.add_argument("--tiles", metavar="URL", help="a tile URL for a real site's base layer, e.g. "
                   "https://tile.example.org/{z}/{x}/{y}.png (default: the simulated field's image, offline)")
    p.add_argument("--origin", action="append", default=[], metavar="ORIGIN",
                   help="also accept websockets from this Origin (e.g. when behind a proxy)")
    p.add_argument("--no-ros", action="store_true", help="do not join the ROS 2 graph (the app and journal only)")


def run(args) -> int:
    logging.basicConfig(level=logging.INFO, format="[tdl serve] %(levelname)s %(message)s", stream=sys.stderr)
    logging.getLogger("websockets").setLevel(logging.WARNING)  # not a line per connection and HTTP response
    build = Path(args.build)
    if not (build / "mission" / "tasks.json").exists():
        print(f"tdl serve: {build}/mission/tasks.json not found: run `tdl build PROJECT -o {build}` first",
              file=sys.stderr)
        return 2
    if not 0 <= args.port <= 65535:
        print(f"tdl serve: --port {args.port}: not a port", file=sys.stderr)
        return 2
    from tdl_web.journal import JournalError
    from tdl_web.server import BundleError, Server

    try:
        server = Server(build, host=args.host, port=args.port, tiles=args.tiles, origins=args.origin,
                        ros=not args.no_ros, any_port=args.any_port_if_taken)
    except (JournalError, BundleError) as e:
        print(f"tdl serve: {e}", file=sys.stderr)
        return 2

    def ready(s) -> None:
        host = f"[{s.host}]" if ":" in s.host else s.host
        print(f"tdl serve: http://{host}:{s.port}/#token={s.token}", flush=True)
        print(f"tdl serve: control token in {build / 'web' / 'token'}; journal {s.journal.path}", flush=True)

    async def main() -> None:
        stop = asyncio.get_running_loop().create_future()
        for sig in (signal.SIGINT, signal.SIGTERM):
            asyncio.get_running_loop().add_signal_handler(sig, lambda: stop.done() or stop.set_result(None))
        await server.run(ready=ready, stop=stop)

    try:
        asyncio.run(main())
    except OSError as e:
        print(f"tdl serve: cannot listen on {args.host}:{args.port}: {e.strerror or e}", file=sys.stderr)
        return 1
    return 0
