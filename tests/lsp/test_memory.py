"""The server does not grow while the user types: over 1,000 mixed edits (typing in Python, renaming an
action back and forth, typing in a task file), the objects the collector holds (tracked plus frozen)
stay where they were after the first 100, and no cyclic garbage is left frozen behind the edits.

Object counts, not RSS (the allocator keeps freed pages; counts are exact). They come from the
server's internal `tdl/memory` request (tdl_lsp/server.py)."""

from __future__ import annotations

import asyncio
import time

ROBOT, TASKS = "robots/turtlebot.tdl", "tasks/play.tdl"
EDITS, WARM_UP, BURST = 1000, 100, 10


def _get(result, key):
    return result[key] if isinstance(result, dict) else getattr(result, key)


async def memory(s, collect: bool = False, types: bool = False):
    result = await s.client.protocol.send_request_async("tdl/memory", {"collect": collect, "types": types})
    return {k: _get(result, k) for k in ("tracked", "frozen", "garbage", "warm", "types")}


def edits():
    """Endless mixed edits, each burst leaving the texts as they were: (file, old, new, nth)."""
    while True:
        for ch in "abcd":  # typing a comment in a Python line, then deleting it
            yield ROBOT, 'print("jump")', f'print("jump")#{ch}', 0
            yield ROBOT, f'print("jump")#{ch}', 'print("jump")', 0
        yield ROBOT, "jumpToGoal", "jumpToGoalZ", 0  # a rename: the task file's reference breaks...
        yield ROBOT, "jumpToGoalZ", "jumpToGoal", 0  # ... and heals
        yield TASKS, 'id="1"', 'id="12"', 0  # typing in a task's reference
        yield TASKS, 'id="12"', 'id="1"', 0


async def test_memory_stays_flat_over_a_thousand_edits(start_session):
    s = await start_session()
    s.open(ROBOT)
    s.open(TASKS)
    await s.diagnostics(TASKS, version=1)
    stream = edits()

    async def run(n: int) -> None:
        for _ in range(n // BURST):
            for _ in range(BURST):
                rel, old, new, nth = next(stream)
                s.replace(rel, old, new, nth)
            for rel in (ROBOT, TASKS):
                await s.diagnostics(rel, version=s.versions[s.uri(rel)])

    await run(WARM_UP)
    deadline = time.monotonic() + 30
    while not (await memory(s))["warm"]:  # jedi loads once, in a thread, after the first publish
        assert time.monotonic() < deadline
        await asyncio.sleep(0.1)
    await run(WARM_UP)
    before = await memory(s, collect=True)
    await run(EDITS - 2 * WARM_UP)
    after = await memory(s)
    leaked = (await memory(s, collect=True))["garbage"]
    grown = after["tracked"] + after["frozen"] - before["tracked"] - before["frozen"]
    # Without the collection before each freeze, every publish left ~100-250 objects of cyclic garbage
    # frozen: tens of thousands over this run.
    figures = (f"before: {before['tracked']} tracked + {before['frozen']} frozen; after {EDITS - 2 * WARM_UP} "
               f"edits: {after['tracked']} + {after['frozen']}; cyclic garbage then: {leaked}")
    assert leaked < 2000, figures
    assert grown < 3000, figures
