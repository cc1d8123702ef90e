"""Benchmark of the language server over a real stdio connection, on the synthetic ≈20k-line workspace.

    .venv/bin/python bench/bench_lsp.py [--robots 50] [--actions 40] [--composites 300] [-n 200] [--json]
    .venv/bin/python bench/bench_lsp.py --folder examples/football      # any folder instead
    .venv/bin/python bench/bench_lsp.py --profile                        # cProfile, in-process

`tdl-lsp` is spawned as `python -m tdl_lsp.server` and driven with pygls's LanguageClient (push
diagnostics, UTF-16, as VS Code without pull or Neovim 0.7..0.9 would). Measured:

  spawn → first diagnostics    process start (interpreter, imports) + initialize + indexing + checks
  initialize → first diag.     the same once the process is up (the initialize request is sent after
                               the server has had time to import): the server's own start-up work
  initialize → all diag.       until every file of the workspace has been published once
  keystroke → diagnostics      one incremental didChange, until publishDiagnostics for that version
                               (the server's 4 ms debounce included), p50/p95, for typing in a robot
                               file's Python, renaming a robot's action (cross-file effects) and typing
                               in the task file, typing a Python name (TDL204), a keystroke after each
                               of --pauses pauses of the server's idle time (what it does when idle);
                               and bursts of 10 didChange sent at once, until the diagnostics of the
                               last (not part of the target: shows coalescing). Each keystroke's server
                               CPU and run-queue wait (/proc/PID/schedstat, main thread: over the
                               keystroke and its pause, and until its diagnostics arrived; every
                               thread's CPU) and the client's wait are in --edits-out
  completion, definition,      request → response, p50/p95
  hover
  server memory                VmRSS and VmHWM of the server process, from /proc

Targets (issue 12): keystroke → diagnostics p95 ≤ 20 ms and no keystroke over 100 ms, completion
p95 ≤ 16 ms, initialize → first diagnostics ≤ 1.0 s; with --memory-edits 5000, the server's RSS after
them within 10% of its RSS after the first 100. `--profile` runs the same keystroke and completion workload in-process through
tdl_lsp.state / tdl_lsp.features under cProfile and prints where the time goes.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import io
import json
import os
import pstats
import shlex
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(HERE))

from lsprotocol import types as lsp  # noqa: E402
from pygls.lsp.client import LanguageClient  # noqa: E402

TARGETS = {"keystroke_p95_ms": 20.0, "keystroke_max_ms": 100.0, "completion_p95_ms": 16.0,
           "initialize_first_diag_s": 1.0,  # issue 12
           "code_completion_p95_ms": 60.0}  # inside code blocks: jedi (tdl_lsp/python_code.py), issue 11
TIMEOUT = 60.0
SLOWEST_KEYS = ("latency_ms", "server_cpu_ms", "server_wait_ms", "server_cpu_to_publish_ms",
                "server_wait_to_publish_ms", "server_all_threads_cpu_ms", "client_wait_ms")


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    if not s:
        return float("nan")
    k = (len(s) - 1) * q
    lo = int(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def summary(values: list[float]) -> dict:
    ms = [v * 1000 for v in values]
    return {"n": len(ms), "p50_ms": round(percentile(ms, 0.5), 2), "p95_ms": round(percentile(ms, 0.95), 2),
            "max_ms": round(max(ms), 2) if ms else None}


def workspace(args) -> tuple[Path, list[Path], object]:
    if args.folder:
        root = Path(args.folder).resolve()
        return root, sorted(root.rglob("*.tdl")), None
    from synthetic import make_workspace
    tmp = tempfile.TemporaryDirectory(prefix="tdl-bench-lsp-")
    root = Path(tmp.name) / "ws"
    files = make_workspace(root, robots=args.robots, actions=args.actions, composites=args.composites, seed=args.seed)
    return root, [Path(f) for f in files], tmp


# ----------------------------------------------------------------------------- edits


class Doc:
    """The client's copy of an open document (ASCII text assumed for the edit positions)."""

    def __init__(self, client: LanguageClient, path: Path) -> None:
        self.client = client
        self.uri = path.as_uri()
        self.text = path.read_text(encoding="utf-8")
        self.version = 0
        client.text_document_did_open(lsp.DidOpenTextDocumentParams(text_document=lsp.TextDocumentItem(
            uri=self.uri, language_id="tdl", version=0, text=self.text)))

    def position(self, offset: int) -> lsp.Position:
        line = self.text.count("\n", 0, offset)
        return lsp.Position(line=line, character=offset - (self.text.rfind("\n", 0, offset) + 1))

    def edit(self, start: int, end: int, new: str) -> int:
        rng = lsp.Range(start=self.position(start), end=self.position(end))
        self.text = self.text[:start] + new + self.text[end:]
        self.version += 1
        self.client.text_document_did_change(lsp.DidChangeTextDocumentParams(
            text_document=lsp.VersionedTextDocumentIdentifier(uri=self.uri, version=self.version),
            content_changes=[lsp.TextDocumentContentChangePartial(range=rng, text=new)]))
        return self.version


def robot_typing(doc: Doc, n: int):
    """Keystrokes typing a comment at the end of a Python line of the robot's first simple action:
    every text is new (no cache can know it), the diagnostics of the file stay the same."""
    at = doc.text.index("\n", doc.text.index("simpleAction"))  # end of the header line
    at = doc.text.index("\n", at + 1)  # end of the first code line
    yield at, at, "  #"
    at += 3
    for i in range(n - 1):
        yield at + i, at + i, "abcdefghijklmnopqrstuvwxyz"[i % 26]


def robot_rename(doc: Doc, n: int):
    """Keystrokes appending to, then deleting from, the name of the robot's first simple action: the
    task file's references to it break and heal (cross-file diagnostics change on every keystroke)."""
    head = doc.text.index("simpleAction")
    at = doc.text.index("(", head)
    for i in range(n):
        if i % 2 == 0:
            yield at, at, "Z"
        else:
            yield at, at + 1, ""


def task_typing(doc: Doc, n: int):
    """Keystrokes typing inside an argument string of a reference in the task file."""
    i = doc.text.find('args=("')
    if i == -1:
        i = doc.text.index("):")  # any reference's end
        at = i
    else:
        at = i + len('args=("')
    for k in range(n):
        yield at + k, at + k, "abcdefghijklmnopqrstuvwxyz"[k % 26]


# ----------------------------------------------------------------------------- the stdio run


async def run(args) -> dict:
    root, files, tmp = workspace(args)
    lines = sum(p.read_text(encoding="utf-8").count("\n") + 1 for p in files)
    robot_files = [p for p in files if "robot " in p.read_text(encoding="utf-8")[:2000]]
    task_file = max((p for p in files if "compositeTask" in p.read_text(encoding="utf-8")),
                    key=lambda p: p.stat().st_size)
    client = LanguageClient("tdl-bench", "1")
    published: dict[str, list[tuple[float, int | None, int]]] = {}
    waiters: list[tuple[str, int | None, asyncio.Future]] = []

    @client.feature(lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    def on_publish(params: lsp.PublishDiagnosticsParams) -> None:
        now = time.perf_counter()
        published.setdefault(params.uri, []).append((now, params.version, len(params.diagnostics)))
        for entry in list(waiters):
            uri, version, fut = entry
            if (uri is None or uri == params.uri) and (version is None or version == params.version) and not fut.done():
                fut.set_result(now)
                waiters.remove(entry)

    @client.feature(lsp.CLIENT_REGISTER_CAPABILITY)
    def on_register(params) -> None:
        return None

    @client.feature(lsp.WINDOW_LOG_MESSAGE)
    def on_log(params) -> None:
        pass

    def wait_for(uri: str | None, version: int | None) -> asyncio.Future:
        fut = asyncio.get_running_loop().create_future()
        waiters.append((uri, version, fut))
        return fut

    t_spawn = time.perf_counter()
    cmd = shlex.split(args.server_cmd) if args.server_cmd else [sys.executable, "-m", "tdl_lsp.server"]
    await client.start_io(*cmd)
    pid = client._server.pid
    # Let the interpreter import before initialize is sent, so that "initialize → first diagnostics"
    # is the server's own work. (The spawn → first diagnostics figure below includes the imports.)
    await asyncio.sleep(args.warmup)
    caps = lsp.ClientCapabilities(
        workspace=lsp.WorkspaceClientCapabilities(workspace_folders=True),
        text_document=lsp.TextDocumentClientCapabilities(
            publish_diagnostics=lsp.PublishDiagnosticsClientCapabilities(version_support=True),
            completion=lsp.CompletionClientCapabilities(
                completion_item=lsp.ClientCompletionItemOptions(snippet_support=True)),
            hover=lsp.HoverClientCapabilities(content_format=[lsp.MarkupKind.Markdown])))
    first = wait_for(None, None)
    t_init = time.perf_counter()
    await client.initialize_async(lsp.InitializeParams(
        capabilities=caps, root_uri=root.as_uri(), process_id=os.getpid(),
        workspace_folders=[lsp.WorkspaceFolder(uri=root.as_uri(), name="bench")]))
    t_init_done = time.perf_counter()
    client.initialized(lsp.InitializedParams())
    t_first = await asyncio.wait_for(first, TIMEOUT)
    uris = {p.as_uri() for p in files}
    while not uris <= set(published):
        await asyncio.sleep(0.005)
    t_all = max(published[u][0][0] for u in uris)
    results: dict = {
        "workspace": {"files": len(files), "lines": lines, "robot_files": len(robot_files),
                      "task_file_lines": task_file.read_text(encoding="utf-8").count("\n") + 1},
        "startup": {"spawn_to_first_diagnostics_s": round(t_first - t_spawn, 3),
                    "initialize_response_s": round(t_init_done - t_init, 3),
                    "initialize_to_first_diagnostics_s": round(t_first - t_init, 3),
                    "initialize_to_all_diagnostics_s": round(t_all - t_init, 3)},
        "keystroke": {},
    }

    # ----- keystrokes
    every_edit: list[dict] = []  # --edits-out: each keystroke's latency, to find the slowest and why

    async def keystroke(doc: Doc, start: int, end: int, new: str, label: str) -> dict:
        """One edit, until its diagnostics, then the pause: what it cost, in `every_edit`."""
        fut = wait_for(doc.uri, doc.version + 1)
        before, before_all, client_before = schedstat(pid), schedstat(pid, every_thread=True), schedstat()
        t0 = time.perf_counter()
        version = doc.edit(start, end, new)
        latency = await asyncio.wait_for(fut, TIMEOUT) - t0
        at_publish, client_after = schedstat(pid), schedstat()
        await asyncio.sleep(args.gap)  # a typist's pause; the server is idle again
        after, after_all = schedstat(pid), schedstat(pid, every_thread=True)  # (after the pause: the publish's settle included)
        edit = {"label": label, "uri": doc.uri, "version": version, "t0": t0, "latency": latency,
                "latency_ms": round(latency * 1000, 3)}
        if before and after and at_publish:  # the server's main thread over this keystroke: on a CPU, and runnable but waiting for one
            edit["server_cpu_ms"] = round((after[0] - before[0]) / 1e6, 3)
            edit["server_wait_ms"] = round((after[1] - before[1]) / 1e6, 3)
            # the same until the diagnostics arrived (the rest of the latency: the GIL held by another
            # thread of the server, the client's own wait and work, the pipes)
            edit["server_cpu_to_publish_ms"] = round((at_publish[0] - before[0]) / 1e6, 3)
            edit["server_wait_to_publish_ms"] = round((at_publish[1] - before[1]) / 1e6, 3)
        if before_all and after_all:  # every thread of the server (jedi's warm-up, the stdin reader)
            edit["server_all_threads_cpu_ms"] = round((after_all[0] - before_all[0]) / 1e6, 3)
        if client_before and client_after:  # the client's main thread waiting for a CPU
            edit["client_wait_ms"] = round((client_after[1] - client_before[1]) / 1e6, 3)
        every_edit.append(edit)
        return edit

    async def keystrokes(doc: Doc, edits, label: str) -> None:
        lat, slowest = [], None
        for start, end, new in edits:
            edit = await keystroke(doc, start, end, new, label)
            lat.append(edit.pop("latency"))
            if slowest is None or edit["latency_ms"] > slowest["latency_ms"]:
                slowest = edit
        results["keystroke"][label] = summary(lat)
        cpu = [e["server_cpu_ms"] for e in every_edit if e["label"] == label and "server_cpu_ms" in e]
        if cpu:
            results["keystroke"][label].update(
                server_cpu_p95_ms=round(percentile(cpu, 0.95), 2), server_cpu_max_ms=round(max(cpu), 2),
                slowest={k: slowest.get(k) for k in SLOWEST_KEYS})

    robot = Doc(client, robot_files[len(robot_files) // 2])
    await asyncio.wait_for(wait_for(robot.uri, 0), TIMEOUT)
    await keystrokes(robot, list(robot_typing(robot, args.n)), "robot file, typing in Python")
    await keystrokes(robot, list(robot_rename(robot, args.n)), "robot file, renaming an action (cross-file)")
    tasks = Doc(client, task_file)
    await asyncio.wait_for(wait_for(tasks.uri, 0), TIMEOUT)
    await keystrokes(tasks, list(task_typing(tasks, args.n)), "task file, typing in a reference")

    # bursts: 10 keystrokes sent at once (a fast typist, a paste replayed, multi-cursor edits), until
    # the diagnostics of the last one; a server that parsed each keystroke would take 10× as long
    base = robot.text.index("#", robot.text.index("simpleAction"))  # the comment typed above
    lat = []
    for b in range(max(args.n // 10, 1)):
        t0 = time.perf_counter()
        for k in range(10):
            at = base + 1 + b * 10 + k
            robot.edit(at, at, "abcdefghij"[k])
        fut = wait_for(robot.uri, robot.version)
        lat.append(await asyncio.wait_for(fut, TIMEOUT) - t0)
        await asyncio.sleep(args.gap)
    results["keystroke"]["robot file, bursts of 10 keystrokes (to the last one's)"] = summary(lat)

    # ----- requests
    async def timed(label: str, make) -> None:
        lat = []
        for i in range(args.requests_n or args.n):
            t0 = time.perf_counter()
            result = await asyncio.wait_for(make(i), TIMEOUT)
            lat.append(time.perf_counter() - t0)
        results.setdefault("requests", {})[label] = {**summary(lat), "result": describe(result)}

    # completion on a fresh, indented line inside the last task of the task file
    tail = tasks.text.rstrip("\n")
    last_line = tail.split("\n")[-1]
    indent = last_line[: len(last_line) - len(last_line.lstrip())]
    end = len(tail)
    tasks.edit(end, end, "\n" + indent)
    cursor = tasks.position(end + 1 + len(indent))
    await asyncio.wait_for(wait_for(tasks.uri, tasks.version), TIMEOUT)
    doc_id = lsp.TextDocumentIdentifier(uri=tasks.uri)
    await timed("completion", lambda i: client.text_document_completion_async(
        lsp.CompletionParams(text_document=doc_id, position=cursor)))
    # definition and hover on references spread over the task file
    import re as _re
    refs = [m.start(1) for m in _re.finditer(r"\n[ \t]+([A-Za-z_]\w*)\(", tasks.text)]
    refs = [r for r in refs if not tasks.text[r:].startswith("task ")] or [0]
    positions = [tasks.position(refs[(i * 7919) % len(refs)] + 1) for i in range(args.n)]
    await timed("definition", lambda i: client.text_document_definition_async(
        lsp.DefinitionParams(text_document=doc_id, position=positions[i])))
    await timed("hover", lambda i: client.text_document_hover_async(
        lsp.HoverParams(text_document=doc_id, position=positions[i])))

    # ----- inside a code block (jedi on the virtual module; tdl_lsp/python_code.py): a new line
    # `tdl.` in the robot's first simple action; completion there, hover on `tdl`, signature help in
    # `tdl.sleep(`; and keystrokes typing a Python name there (each one re-lints that action: TDL204)
    first_code = robot.text.index("\n", robot.text.index("\n", robot.text.index("simpleAction")) + 1)
    code_line = robot.text[robot.text.rfind("\n", 0, first_code) + 1:first_code]
    code_indent = code_line[: len(code_line) - len(code_line.lstrip())]
    robot.edit(first_code, first_code, "\n" + code_indent + "tdl.")
    dot = first_code + 1 + len(code_indent) + 4
    await asyncio.wait_for(wait_for(robot.uri, robot.version), TIMEOUT)
    robot_id = lsp.TextDocumentIdentifier(uri=robot.uri)
    code_cursor = robot.position(dot)
    await timed("completion in a code block (tdl.)", lambda i: client.text_document_completion_async(
        lsp.CompletionParams(text_document=robot_id, position=code_cursor, context=lsp.CompletionContext(
            trigger_kind=lsp.CompletionTriggerKind.TriggerCharacter, trigger_character="."))))
    robot.edit(dot, dot, "\n" + code_indent + "ma")  # a bare name: the whole module's scope, from jedi each time
    await asyncio.wait_for(wait_for(robot.uri, robot.version), TIMEOUT)
    name_cursor = robot.position(dot + 1 + len(code_indent) + 2)
    await timed("completion in a code block (a name)", lambda i: client.text_document_completion_async(
        lsp.CompletionParams(text_document=robot_id, position=name_cursor)))
    robot.edit(dot, dot + 1 + len(code_indent) + 2, "")
    await asyncio.wait_for(wait_for(robot.uri, robot.version), TIMEOUT)
    hover_at = robot.position(dot - 2)
    await timed("hover in a code block (tdl)", lambda i: client.text_document_hover_async(
        lsp.HoverParams(text_document=robot_id, position=hover_at)))
    robot.edit(dot, dot, "sleep(")
    await asyncio.wait_for(wait_for(robot.uri, robot.version), TIMEOUT)
    sig_at = robot.position(dot + 6)
    await timed("signature help in a code block (tdl.sleep()", lambda i: client.text_document_signature_help_async(
        lsp.SignatureHelpParams(text_document=robot_id, position=sig_at)))
    robot.edit(dot + 6, dot + 6, ")")
    await asyncio.wait_for(wait_for(robot.uri, robot.version), TIMEOUT)
    name_at = robot.text.index("\n", dot)
    robot.edit(name_at, name_at, "\n" + code_indent + "x = ")
    await asyncio.wait_for(wait_for(robot.uri, robot.version), TIMEOUT)
    at = name_at + 1 + len(code_indent) + 4
    await keystrokes(robot, [(at + k, at + k, "abcdefghijklmnopqrstuvwxyz"[k % 26]) for k in range(args.n)],
                     "robot file, typing a Python name in an action (TDL204 each time)")
    # keystrokes after the user paused for the server's idle time (tdl_lsp.server.IDLE_GC_S): each
    # arrives while what the server does when idle (its idle collection) may still be running
    from tdl_lsp.server import IDLE_GC_S
    at = robot.text.index("\n", at)  # the end of that line
    for k in range(args.pauses):
        await asyncio.sleep(IDLE_GC_S)
        await keystroke(robot, at + k, at + k, "#", "robot file, a keystroke after an idle pause")
    if args.pauses:
        lat = [e.pop("latency") for e in every_edit if e["label"] == "robot file, a keystroke after an idle pause"]
        results["keystroke"]["robot file, a keystroke after an idle pause"] = summary(lat)

    results["memory"] = memory(pid)

    # ----- memory while typing: mixed edits (typing in Python, renaming an action back and forth,
    # typing in the task file), each undone by the next; RSS after the first 100 and after all of them
    if args.memory_edits:
        def mixed():
            at = robot.text.index("\n", robot.text.index("\n", robot.text.index("simpleAction")) + 1)
            head = robot.text.index("simpleAction")
            name_end = robot.text.index("(", head)
            i = tasks.text.find('args=("')
            t_at = i + len('args=("') if i != -1 else tasks.text.index("):")
            while True:
                yield robot, at, at, "#"
                yield robot, at, at + 1, ""
                yield robot, name_end, name_end, "Z"
                yield robot, name_end, name_end + 1, ""
                yield tasks, t_at, t_at, "x"
                yield tasks, t_at, t_at + 1, ""
        stream = mixed()
        lat, rss = [], {}
        for k in range(1, args.memory_edits + 1):
            doc, start, end, new = next(stream)
            edit = await keystroke(doc, start, end, new, "mixed edits (memory run)")
            lat.append(edit.pop("latency"))
            if k in (100, args.memory_edits) or k % 1000 == 0:
                rss[k] = memory(pid).get("VmRSS_MB")
        results["keystroke"][f"mixed edits ({args.memory_edits}, memory run)"] = summary(lat)
        worst = max((e for e in every_edit if e["label"] == "mixed edits (memory run)"), key=lambda e: e["latency_ms"])
        if "server_cpu_ms" in worst:
            cpu = [e["server_cpu_ms"] for e in every_edit if e["label"] == "mixed edits (memory run)"]
            results["keystroke"][f"mixed edits ({args.memory_edits}, memory run)"].update(
                server_cpu_p95_ms=round(percentile(cpu, 0.95), 2), server_cpu_max_ms=round(max(cpu), 2),
                slowest={k: worst.get(k) for k in SLOWEST_KEYS})
        results["memory_while_typing"] = {"VmRSS_MB_after_edits": rss,
                                          "growth_after_100": round(rss[args.memory_edits] / rss[100] - 1, 4)}
    if args.edits_out:
        Path(args.edits_out).write_text(json.dumps(every_edit) + "\n", encoding="utf-8")
    await client.shutdown_async(None)
    client.exit(None)
    try:
        await asyncio.wait_for(client._server.wait(), 10)
    except asyncio.TimeoutError:
        client._server.kill()
    await client.stop()
    if tmp is not None:
        tmp.cleanup()
    return results


def describe(result) -> str:
    if result is None:
        return "None"
    if isinstance(result, lsp.CompletionList):
        return f"{len(result.items)} items"
    if isinstance(result, (list, tuple)):
        return f"{len(result)} locations"
    if isinstance(result, lsp.Hover):
        return f"{len(result.contents.value)} chars"
    return type(result).__name__


def schedstat(pid: int | None = None, every_thread: bool = False) -> tuple[int, int] | None:
    """(ns on a CPU, ns runnable but waiting for one) of a process's main thread (this one's without a
    pid), or the sum over its threads, from /proc: how much of a keystroke's latency was the server's
    work, and how much the machine's other load."""
    base = Path(f"/proc/{pid if pid is not None else 'self'}")
    try:
        paths = list((base / "task").glob("*/schedstat")) if every_thread else [base / "schedstat"]
        run = wait = 0
        for p in paths:
            r, w, _ = p.read_text().split()
            run, wait = run + int(r), wait + int(w)
        return run, wait
    except (OSError, ValueError):
        return None


def memory(pid: int) -> dict:
    out = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().split("\n"):
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key + "_MB"] = round(int(value.split()[0]) / 1024, 1)
    except OSError:
        pass
    return out


# ----------------------------------------------------------------------------- in-process profile


def profile(args) -> str:
    """The keystroke and completion workload, in-process, through what the server calls."""
    from tdl_core.text import Position
    from tdl_lsp import features
    from tdl_lsp.state import ServerState, path_to_uri

    root, files, tmp = workspace(args)
    robot_files = [p for p in files if "robot " in p.read_text(encoding="utf-8")[:2000]]
    task_file = max((p for p in files if "compositeTask" in p.read_text(encoding="utf-8")), key=lambda p: p.stat().st_size)
    state = ServerState()
    t0 = time.perf_counter()
    state.index_folder(str(root))
    state.changed_diagnostics()
    t_index = time.perf_counter() - t0
    report = [f"in-process index + first check: {t_index:.3f} s"]

    def keystroke(uri: str, text: str) -> None:  # what did_change + publish do
        state.set_text(uri, text)
        state.changed_diagnostics(force={uri})

    def workload(path: Path, edits_of) -> None:
        uri = path_to_uri(path)
        text = path.read_text(encoding="utf-8")

        class Fake:  # a Doc without a client
            pass
        doc = Fake()
        doc.text = text
        for start, end, new in edits_of(doc, args.n):
            doc.text = doc.text[:start] + new + doc.text[end:]
            keystroke(uri, doc.text)

    pr = cProfile.Profile()
    timings = {}
    for label, path, edits in (("robot typing", robot_files[len(robot_files) // 2], robot_typing),
                               ("robot rename", robot_files[len(robot_files) // 2], robot_rename),
                               ("task typing", task_file, task_typing)):
        original = path.read_text(encoding="utf-8")
        t0 = time.perf_counter()
        pr.enable()
        workload(path, lambda d, n: list(edits(d, n)))
        pr.disable()
        timings[label] = (time.perf_counter() - t0) / args.n
        state.set_text(path_to_uri(path), original)
        state.changed_diagnostics()
    uri = path_to_uri(task_file)
    text = state.text(uri)
    pos = Position(text.count("\n"), 2)
    state.set_text(uri, text + "\n\t\t")
    state.changed_diagnostics()
    t0 = time.perf_counter()
    pr.enable()
    for _ in range(args.n):
        features.completion(state, uri, pos)
    pr.disable()
    timings["completion"] = (time.perf_counter() - t0) / args.n
    # the parts a keystroke is made of, measured alone
    robot_uri = path_to_uri(robot_files[len(robot_files) // 2])
    rtext = state.text(robot_uri)
    parts = {}
    from tdl_core.parser import parse_document
    t0 = time.perf_counter()
    for i in range(20):
        parse_document(robot_uri, rtext + "#" * (i + 1))
    parts["parse_document(one robot file)"] = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    for i in range(5):
        parse_document(uri, text + "#" * (i + 1))
    parts["parse_document(task file)"] = (time.perf_counter() - t0) / 5
    t0 = time.perf_counter()
    for i in range(20):
        state.ws._changed()
        state.ws.diagnostics()
    parts["workspace re-check (index + check_workspace)"] = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    for i in range(20):
        state.published.clear()
        state.changed_diagnostics()
    parts["diagnostics → LSP for every file (no re-check)"] = (time.perf_counter() - t0) / 20
    report += [f"{k:45s} {v * 1000:8.2f} ms per keystroke/request" for k, v in timings.items()]
    report += [f"{k:45s} {v * 1000:8.2f} ms" for k, v in parts.items()]
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("cumulative").print_stats(35)
    if tmp is not None:
        tmp.cleanup()
    return "\n".join(report) + "\n\n" + s.getvalue()


# ----------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--actions", type=int, default=40)
    ap.add_argument("--composites", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--folder", help="benchmark this folder instead of the synthetic workspace")
    ap.add_argument("-n", type=int, default=200, help="keystrokes / requests per measurement")
    ap.add_argument("--requests-n", type=int, default=0, help="requests per measurement (default: -n)")
    ap.add_argument("--gap", type=float, default=0.02, help="pause between keystrokes, seconds")
    ap.add_argument("--warmup", type=float, default=2.0, help="seconds the server may import before initialize")
    ap.add_argument("--server-cmd", help="start the server with this command instead (e.g. to profile it: "
                                         "'python -m cProfile -o server.prof -m tdl_lsp.server')")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--edits-out", help="write every measured keystroke (label, version, latency) to this JSON file")
    ap.add_argument("--pauses", type=int, default=5,
                    help="keystrokes each typed after a pause of the server's idle time (IDLE_GC_S)")
    ap.add_argument("--memory-edits", type=int, default=0,
                    help="then this many mixed edits, with the server's RSS after the first 100 and the last")
    ap.add_argument("--profile", action="store_true", help="profile the workload in-process instead")
    args = ap.parse_args(argv)
    if args.profile:
        print(profile(args))
        return 0
    results = asyncio.run(run(args))
    checks = {
        "keystroke_p95_ms": max(v["p95_ms"] for k, v in results["keystroke"].items() if "bursts" not in k),
        "keystroke_max_ms": max(v["max_ms"] for k, v in results["keystroke"].items() if "bursts" not in k),
        "completion_p95_ms": results["requests"]["completion"]["p95_ms"],
        "code_completion_p95_ms": max(results["requests"][k]["p95_ms"] for k in
                                      ("completion in a code block (tdl.)", "completion in a code block (a name)")),
        "initialize_first_diag_s": results["startup"]["initialize_to_first_diagnostics_s"],
    }
    results["targets"] = {k: {"value": v, "target": TARGETS[k], "met": v <= TARGETS[k]} for k, v in checks.items()}
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    w = results["workspace"]
    print(f"workspace: {w['files']} files, {w['lines']} lines ({w['robot_files']} robot files, "
          f"task file {w['task_file_lines']} lines)")
    for k, v in results["startup"].items():
        print(f"  {k:40s} {v:8.3f} s")
    for label, s in results["keystroke"].items():
        print(f"  keystroke → diagnostics, {label:45s} p50 {s['p50_ms']:7.2f} ms  p95 {s['p95_ms']:7.2f} ms  "
              f"max {s['max_ms']:7.2f} ms  (n={s['n']})")
        if "slowest" in s:
            w = s["slowest"]
            print(f"      server main thread CPU p95 {s['server_cpu_p95_ms']:6.2f} ms, max {s['server_cpu_max_ms']:6.2f} ms; "
                  f"the slowest keystroke: {w['latency_ms']:.1f} ms = {w['server_cpu_ms']:.1f} ms CPU + "
                  f"{w['server_wait_ms']:.1f} ms waiting for a CPU (+ the rest: idle, client); until its "
                  f"diagnostics arrived {w.get('server_cpu_to_publish_ms') or 0:.1f} ms CPU + {w.get('server_wait_to_publish_ms') or 0:.1f} "
                  f"ms waiting, every server thread {w.get('server_all_threads_cpu_ms') or 0:.1f} ms CPU, the client waiting "
                  f"{w.get('client_wait_ms') or 0:.1f} ms for a CPU")
    for label, s in results["requests"].items():
        print(f"  {label:12s} p50 {s['p50_ms']:7.2f} ms  p95 {s['p95_ms']:7.2f} ms  max {s['max_ms']:7.2f} ms  "
              f"({s['result']})")
    print("  server memory: " + ", ".join(f"{k} {v}" for k, v in results["memory"].items()))
    if "memory_while_typing" in results:
        m = results["memory_while_typing"]
        print("  RSS while typing (MB after n edits): " + ", ".join(f"{k}: {v}" for k, v in m["VmRSS_MB_after_edits"].items())
              + f"; growth after the first 100: {m['growth_after_100'] * 100:+.1f}% (target within 10%)")
    for k, t in results["targets"].items():
        print(f"  target {k:28s} {t['value']:8.2f} ≤ {t['target']:6.2f}  {'met' if t['met'] else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
