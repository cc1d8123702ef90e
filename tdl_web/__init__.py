"""The mission server behind `tdl serve`: a web app and a websocket API bridged to the runtime.

api.py      the websocket messages (versioned schema, strict validation; pure)
live.py     the live view of the team: robots, the ledger, events derived from ledger changes (pure)
preview.py  the allocation preview of placed composite tasks (pure, runtime.allocation)
journal.py  SQLite journal (WAL, migrations, one writer thread): missions, attempts, events
ros.py      the rclpy node: /tdl/robots, /tdl/mission_state in; /tdl/missions out
server.py   asyncio: HTTP for the app (/), the websocket API (/ws), clients with bounded queues
See docs/web.md.
"""
