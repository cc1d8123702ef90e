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


class _Collector:
    """Stands in for the gc module's collect/freeze/unfreeze (`tdl_lsp.server` calls them): records
    the calls, does nothing (the test process is not frozen)."""

    def __init__(self, monkeypatch) -> None:
        import gc

        self.calls: list[str] = []
        for name in ("collect", "freeze", "unfreeze"):
            monkeypatch.setattr(gc, name, lambda *a, _name=name: self.calls.append(_name) or 0)

    def full(self) -> int:
        """How many full collections (unfreeze, collect, freeze) were made."""
        return sum(1 for k in range(len(self.calls) - 2) if self.calls[k:k + 3] == ["unfreeze", "collect", "freeze"])


def _idle_server():
    from tdl_lsp import server as S

    ls = S.TdlServer()
    ls._warmed = True  # (no warm-up thread)
    ls._last_full_gc = time.monotonic() - S.FULL_GC_S - 1  # a full collection would be allowed
    return S, ls


def test_the_idle_full_collection_waits_for_garbage_worth_it(monkeypatch):
    """Publishes settled as usual (collected, then frozen) leave next to no frozen garbage: the server
    idle after them does not traverse every object (a keystroke typed then waited for it). It does
    after a freeze without a collection (a large document's first parse), and after FULL_GC_EDITS."""
    gc_calls = _Collector(monkeypatch)
    S, ls = _idle_server()
    monkeypatch.setattr(S, "young_objects", lambda: 3000)  # (this test process is not frozen: a keystroke's)
    for _ in range(100):
        ls.settle()
    ls.idle_gc()
    assert gc_calls.full() == 0 and gc_calls.calls.count("collect") == 100

    monkeypatch.setattr(S, "SETTLE_COLLECT_MAX", -1)  # what the next settle finds is "a large parse"
    ls.settle()
    assert gc_calls.calls[-1] == "freeze" and gc_calls.calls.count("collect") == 100  # frozen as it was
    ls.idle_gc()
    assert gc_calls.full() == 1
    ls.idle_gc()  # (at most every FULL_GC_S)
    assert gc_calls.full() == 1

    monkeypatch.setattr(S, "SETTLE_COLLECT_MAX", 500_000)
    monkeypatch.setattr(S, "FULL_GC_EDITS", 50)
    for _ in range(49):
        ls.settle()
    ls._last_full_gc = time.monotonic() - S.FULL_GC_S - 1
    ls.idle_gc()
    assert gc_calls.full() == 1
    ls.settle()
    ls.idle_gc()
    assert gc_calls.full() == 2


def test_objects_made_since_the_freeze_are_counted_even_when_as_many_frozen_ones_were_freed():
    """An Enter in a large document makes its moved blocks anew and frees the old ones (frozen): the
    collector's own count, net of the frees, is small, but what settle would collect is not."""
    import subprocess
    import sys

    code = """if True:
        import gc
        from tdl_lsp import server as S
        gc.disable()
        old = [[k] for k in range(700_000)]
        gc.collect()
        gc.freeze()
        new = [[k] for k in range(700_000)]  # (made first, as the moved blocks are)
        del old
        print(gc.get_count()[0] < S.SETTLE_COLLECT_MAX, S.young_objects() > S.SETTLE_COLLECT_MAX)
        gc.freeze()
        print(S.young_objects() < 1000)
    """
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.split() == ["True", "True", "True"], out.stdout + out.stderr


def test_what_the_warm_up_loaded_is_frozen_on_the_server_loop(monkeypatch):
    """jedi's warm-up thread makes ~130k long-lived objects: the loop freezes them as soon as it is
    done, without a collection (the settle of the next keystroke would otherwise traverse them all)."""
    from tdl_lsp import python_code

    monkeypatch.setattr(python_code, "warm_up", lambda: None)
    gc_calls = _Collector(monkeypatch)
    S, ls = _idle_server()

    class Loop:
        def __init__(self) -> None:
            self.soon = []

        def call_soon_threadsafe(self, fn, *args):
            self.soon.append((fn, args))

    loop = Loop()
    ls._warm_up(loop)
    assert ls.warm and len(loop.soon) == 1
    fn, args = loop.soon[0]
    fn(*args)
    assert gc_calls.calls == ["freeze"]


def test_a_code_request_that_loads_jedi_freezes_what_it_loaded(monkeypatch):
    """A code-block request before the warm-up loads jedi itself: what it loaded is frozen at once,
    as the warm-up's is; later requests (jedi loaded) freeze nothing."""
    import sys
    import types

    gc_calls = _Collector(monkeypatch)
    S, ls = _idle_server()
    monkeypatch.setitem(sys.modules, "jedi", None)  # (whatever jedi was here is back after the test)
    del sys.modules["jedi"]

    def loads_jedi(x):
        sys.modules["jedi"] = types.ModuleType("jedi")
        return x + 1

    assert ls.code_request(loads_jedi, 1) == 2
    assert gc_calls.calls == ["freeze"]
    assert ls.code_request(lambda x: x, 3) == 3
    assert gc_calls.calls == ["freeze"]
