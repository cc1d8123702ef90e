"""Benchmark of the language core (tdl_core) on the synthetic workspace of bench/synthetic.py.

    .venv/bin/python bench/bench_core.py [--robots 50] [--actions 40] [--composites 300] [--repeat 3]
                                         [--edits 200] [--profile] [--json]

Prints, in one process:
  grammar      building the LALR parser from tdl.lark (once per process)
  cold         parse + check of the whole workspace into a fresh Workspace with every cache emptied,
               and the lines per second that makes; then its parts (parse_document of every file,
               per-document checks, cross-file checks)
  compile()    CPython's compile() of the same embedded Python (each simple action wrapped in a def,
               as the generator does) and ast.parse of it, and the ratio of `cold` to each
  reparse      parse_document of one robot file (~400 lines) from scratch (the core's caches emptied
               before each), and of tasks.tdl
  keystroke    one character typed in a robot file or in tasks.tdl, then the diagnostics of that
               file, as an editor would ask (Workspace.set_document + diagnostics): p50, p95, max;
               the loaded workspace is gc.freeze()d first, as the language server does
With --profile, cProfile of one cold parse + check (top functions by own time and by cumulative).
With --baseline REV --fresh: bench_vs_langium's 22.8k-line rows for REV and the working tree (fresh
processes, interleaved): load_workspace + diagnostics against compile() of the modules `tdl build` makes.
With --baseline REV (a git revision, e.g. one before a change), the same cold parse + check and the
reparse of a robot file and of tasks.tdl (caches emptied), for tdl_core as it was at REV and as it is, interleaved over
--rounds rounds, each round also timing compile(): medians, and each version's ratio to compile() in
the same round (the machine is shared: read the ratios, not the absolute times), by the wall clock and
by the process's CPU time.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import io
import json
import pstats
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import synthetic  # noqa: E402

from tdl_core import Workspace, checks, parse_document  # noqa: E402
from tdl_core import parser as tdl_parser  # noqa: E402
from tdl_core.checks import all_code_blocks  # noqa: E402


def clear_caches(modules=(checks, tdl_parser)) -> None:
    """Empty every cache the core keeps between calls, so that a run is cold."""
    for module in modules:
        for value in vars(module).values():
            clear = getattr(value, "cache_clear", None)
            if clear is not None and getattr(value, "__name__", "") != "_build_parser":
                clear()


def timed(fn, repeat: int, prepare=None) -> list[float]:
    out = []
    for _ in range(repeat):
        if prepare is not None:
            prepare()
        gc.collect()
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def cold_check(texts: dict[str, str]) -> Workspace:
    clear_caches()
    ws = Workspace()
    for name, text in texts.items():
        ws.set_document(name, text)
    ws.all_diagnostics()
    return ws


def load_baseline(rev: str, dest: str):
    """tdl_core as it was at git revision `rev` (git archive), importable as `tdl_core_baseline`."""
    import importlib
    import subprocess
    import tarfile

    data = subprocess.run(["git", "-C", str(HERE.parent), "archive", rev, "tdl_core"], capture_output=True,
                          check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")
    Path(dest, "tdl_core").rename(Path(dest, "tdl_core_baseline"))
    sys.path.insert(0, dest)
    return importlib.import_module("tdl_core_baseline")


def compare(texts: dict[str, str], rev: str, rounds: int) -> dict:
    """--baseline: cold parse + check and reparses, tdl_core at `rev` against the current one."""
    import ast  # noqa: F401  (compile() below)
    import tdl_core

    with tempfile.TemporaryDirectory() as tmp:
        base = load_baseline(rev, tmp)
        versions = (("baseline", base), ("current", tdl_core))
        for _, pkg in versions:
            pkg.parser._parser()
        sources = python_sources(texts)
        robot_name = sorted(n for n in texts if n.startswith("robot"))[0]

        def cold(pkg):
            clear_caches((pkg.checks, pkg.parser))
            ws = pkg.Workspace()
            for name, text in texts.items():
                ws.set_document(name, text)
            return ws.all_diagnostics()

        same = [(d.code, d.range.start.line, d.range.start.column) for d in cold(base)] == \
               [(d.code, d.range.start.line, d.range.start.column) for d in cold(tdl_core)]
        times: dict[str, list[float]] = {}  # wall clock; "cpu_..." the process's CPU time (less distorted by load)

        def measure(key: str, fn, pkg=None) -> None:
            if pkg is not None:  # a parse from scratch: no cache of an earlier parse helps it
                clear_caches((pkg.checks, pkg.parser))
            gc.collect()
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            times.setdefault(key, []).append(time.perf_counter() - t0)
            times.setdefault(f"cpu_{key}", []).append(time.process_time() - c0)

        def compile_all():
            for src in sources:
                compile(src, "<tdl>", "exec")

        for _ in range(rounds):
            measure("compile", compile_all)
            for label, pkg in versions:
                for what, fn in (("cold", lambda: cold(pkg)),
                                 ("robot", lambda: pkg.parse_document(robot_name, texts[robot_name])),
                                 ("tasks", lambda: pkg.parse_document("tasks.tdl", texts["tasks.tdl"]))):
                    measure(f"{label}_{what}", fn, pkg)
    out = {"rounds": rounds, "same_diagnostics": same}
    lines = {"robot": texts[robot_name].count("\n"), "tasks": texts["tasks.tdl"].count("\n")}
    for clock in ("", "cpu_"):
        out[f"{clock}compile_ms"] = statistics.median(times[f"{clock}compile"]) * 1000
        for label, _ in versions:
            key = f"{clock}{label}"
            out[f"{key}_cold_ms"] = statistics.median(times[f"{key}_cold"]) * 1000
            out[f"{key}_cold_to_compile"] = statistics.median(
                [a / c for a, c in zip(times[f"{key}_cold"], times[f"{clock}compile"])])
            for what in ("robot", "tasks"):
                out[f"{key}_{what}_ms"] = statistics.median(times[f"{key}_{what}"]) * 1000
                out[f"{key}_{what}_lines_per_s"] = lines[what] / statistics.median(times[f"{key}_{what}"])
        for what in ("cold", "robot", "tasks"):
            out[f"{clock}{what}_current_to_baseline"] = statistics.median(
                [c / b for c, b in zip(times[f"{clock}current_{what}"], times[f"{clock}baseline_{what}"])])
    return out


# Timed by the process's CPU time (the machine is shared; reading the files is not timed).
_FRESH = """
import gc, json, sys, time
sys.path.insert(0, {root!r})
t0 = time.process_time()
from tdl_core.files import load_workspace
t1 = time.process_time()
{edge}
ws, errors = load_workspace([{path!r}])
diags = ws.all_diagnostics()
t2 = time.process_time()
print(json.dumps({{"build_ms": (t2 - t1) * 1000, "diagnostics": len(diags)}}))
"""
# As `tdl check` and `tdl-lsp` load (bench_vs_langium's second row): tables from the per-user cache, no gc.
_EDGE = "from tdl_core.parser import enable_grammar_cache; enable_grammar_cache({cache!r}); gc.disable()"
_COMPILE = """
import json, time
sources = [(p, open(p, encoding="utf-8").read()) for p in {paths!r}]
t0 = time.process_time()
for p, s in sources:
    compile(s, p, "exec", dont_inherit=True)
print(json.dumps({{"compile_ms": (time.process_time() - t0) * 1000}}))
"""


def fresh(args, rev: str) -> dict:
    """--fresh: bench_vs_langium's 22.8k-line rows, tdl_core at `rev` against the working tree, each
    in its own fresh process, interleaved: load_workspace + all_diagnostics (the core's defaults: the
    tables shipped as package data where REV has them, built where not; or from the per-user cache
    with gc off as the tools do), against CPython compile() of the robot.py and
    node modules `tdl build` makes of the workspace, in another fresh process; CPU time of each process."""
    import subprocess

    def run(code: str) -> dict:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
        if proc.returncode != 0:
            raise RuntimeError(proc.stderr[-2000:])
        return json.loads(proc.stdout.strip().splitlines()[-1])

    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp, "ws")
        synthetic.make_workspace(ws, args.robots, args.actions, args.composites, args.seed)
        build = Path(tmp, "build")
        tdl = str(Path(sys.executable).with_name("tdl"))
        subprocess.run([tdl, "build", str(ws), "-o", str(build)], capture_output=True, check=True, timeout=900)
        generated = sorted(str(p) for p in build.rglob("*.py")
                           if p.name == "robot.py" or (p.parent.name == "nodes" and p.name != "__init__.py"))
        base = Path(tmp, "base")
        base.mkdir()
        load_baseline(rev, str(base))
        Path(base, "tdl_core_baseline").rename(Path(base, "tdl_core"))
        roots = {"baseline": str(base), "current": str(HERE.parent)}
        times: dict[str, list[float]] = {}
        edges = {label: _EDGE.format(cache=str(Path(tmp, f"cache-{label}"))) for label in roots}  # one each
        for label, root in roots.items():  # the first run writes the tables' cache
            run(_FRESH.format(root=root, edge=edges[label], path=str(ws)))
        for _ in range(args.rounds):
            c = run(_COMPILE.format(paths=generated))["compile_ms"]
            times.setdefault("compile", []).append(c)
            for label, root in roots.items():
                for kind, edge in (("built", ""), ("edge", edges[label])):
                    t = run(_FRESH.format(root=root, edge=edge, path=str(ws)))["build_ms"]
                    times.setdefault(f"{label}_{kind}", []).append(t)
                    times.setdefault(f"{label}_{kind}_ratio", []).append(t / c)
    return {k: statistics.median(v) for k, v in times.items()} | {"rounds": args.rounds, "modules": len(generated)}


def percentile(values: list[float], p: float) -> float:
    values = sorted(values)
    k = max(0, min(len(values) - 1, round(p / 100 * (len(values) - 1))))
    return values[k]


def python_sources(texts: dict[str, str]) -> list[str]:
    """The embedded Python as CPython would compile it: simple actions as function bodies."""
    out = []
    for name, text in texts.items():
        doc = parse_document(name, text)
        for robot in doc.robots:
            if robot.setup:
                out.append(robot.setup.dedented)
            for a in robot.simple_actions:
                body = "\n".join("    " + ln if ln else "" for ln in a.code.dedented.split("\n"))
                out.append(f"def {a.name}({', '.join(p.name for p in a.parameters)}):\n{body}\n")
            for n in robot.ros_nodes:
                if n.code:
                    out.append(n.code.dedented)
    return out


def keystrokes(ws: Workspace, name: str, text: str, edits: int, rng: random.Random) -> list[float]:
    """Type one character at a random place of a non-blank line, check, and undo; time each check."""
    lines = text.split("\n")
    starts, offset = [], 0
    for ln in lines:
        if ln.strip():
            starts.append((offset + len(ln) - len(ln.lstrip()), offset + len(ln)))
        offset += len(ln) + 1
    times = []
    for _ in range(edits):
        lo, hi = rng.choice(starts)
        pos = rng.randint(lo, hi)
        edited = text[:pos] + rng.choice("abcxyz_(),:= 1") + text[pos:]
        t0 = time.perf_counter()
        ws.set_document(name, edited)
        ws.diagnostics(name)
        times.append(time.perf_counter() - t0)
        ws.set_document(name, text)
        ws.diagnostics(name)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--actions", type=int, default=40)
    ap.add_argument("--composites", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--edits", type=int, default=200)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    ap.add_argument("--baseline", metavar="REV", help="compare with tdl_core at this git revision, interleaved")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of the --baseline comparison")
    ap.add_argument("--fresh", action="store_true", help="with --baseline: the fresh-process measure instead")
    args = ap.parse_args(argv)
    if args.baseline and args.fresh:
        r = fresh(args, args.baseline)
        if args.json:
            print(json.dumps(r, indent=2))
            return 0
        print(f"{args.baseline} against the working tree, fresh processes, medians of {r['rounds']} interleaved rounds; "
              f"compile() of {r['modules']} generated modules {r['compile']:.1f} ms")
        for label in ("baseline", "current"):
            print(f"  {label:9s} load_workspace + diagnostics {r[f'{label}_built']:7.1f} ms = "
                  f"{r[f'{label}_built_ratio']:.2f}x compile() (the core's defaults: gc on, no cache); {r[f'{label}_edge']:7.1f} ms = "
                  f"{r[f'{label}_edge_ratio']:.2f}x (as tdl check loads: cached tables, no gc)")
        return 0
    if args.baseline:
        with tempfile.TemporaryDirectory() as tmp:
            paths = synthetic.make_workspace(tmp, args.robots, args.actions, args.composites, args.seed)
            texts = {p.name: p.read_text(encoding="utf-8") for p in paths}
        r = compare(texts, args.baseline, args.rounds)
        if args.json:
            print(json.dumps(r, indent=2))
            return 0
        print(f"{args.baseline} against the working tree, medians of {r['rounds']} interleaved rounds "
              f"(same diagnostics: {r['same_diagnostics']})")
        for clock, title in (("", "wall clock"), ("cpu_", "CPU time of the process")):
            print(f" {title}: compile() {r[f'{clock}compile_ms']:.1f} ms")
            for label in ("baseline", "current"):
                k = f"{clock}{label}"
                print(f"  {label:9s} cold {r[f'{k}_cold_ms']:8.1f} ms = {r[f'{k}_cold_to_compile']:.2f}x compile()"
                      f"   robot file {r[f'{k}_robot_ms']:6.1f} ms ({r[f'{k}_robot_lines_per_s']:,.0f} lines/s)"
                      f"   tasks.tdl {r[f'{k}_tasks_ms']:6.1f} ms ({r[f'{k}_tasks_lines_per_s']:,.0f} lines/s)")
            print(f"  current / baseline: cold {r[f'{clock}cold_current_to_baseline']:.2f}, robot file "
                  f"{r[f'{clock}robot_current_to_baseline']:.2f}, tasks.tdl {r[f'{clock}tasks_current_to_baseline']:.2f}")
        return 0

    results: dict[str, float] = {}
    t0 = time.perf_counter()
    tdl_parser._parser()
    results["grammar_s"] = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        paths = synthetic.make_workspace(tmp, args.robots, args.actions, args.composites, args.seed)
        texts = {p.name: p.read_text(encoding="utf-8") for p in paths}
    total_lines = sum(t.count("\n") for t in texts.values())
    results["files"] = len(texts)
    results["lines"] = total_lines

    cold = timed(lambda: cold_check(texts), args.repeat)
    ws = cold_check(texts)
    diags = ws.all_diagnostics()
    results["cold_s"] = min(cold)
    results["cold_median_s"] = statistics.median(cold)
    results["lines_per_s"] = total_lines / min(cold)
    results["errors"] = sum(1 for d in diags if d.is_error)

    def parse_all():
        clear_caches()
        return [parse_document(n, t) for n, t in texts.items()]

    results["parse_s"] = min(timed(parse_all, args.repeat))
    docs = parse_all()

    def check_docs():
        clear_caches()
        for d in docs:
            checks.check_document(d)

    results["check_documents_s"] = min(timed(check_docs, args.repeat))
    results["check_workspace_s"] = min(timed(lambda: checks.check_workspace(ws), args.repeat))

    sources = python_sources(texts)
    results["python_blocks"] = len(sources)
    results["python_lines"] = sum(s.count("\n") + 1 for s in sources)
    import ast

    def compile_all():
        for src in sources:
            compile(src, "<tdl>", "exec")  # results dropped at once, as the checks drop theirs

    def ast_all():
        for src in sources:
            ast.parse(src)

    results["compile_s"] = min(timed(compile_all, args.repeat))
    results["ast_parse_s"] = min(timed(ast_all, args.repeat))
    results["ratio_to_compile"] = results["cold_s"] / results["compile_s"]
    results["ratio_to_ast_parse"] = results["cold_s"] / results["ast_parse_s"]

    robot_name = sorted(n for n in texts if n.startswith("robot"))[0]
    robot_text = texts[robot_name]
    results["robot_file_lines"] = robot_text.count("\n")
    reparse = timed(lambda: parse_document(robot_name, robot_text), 20, clear_caches)
    results["reparse_robot_ms_median"] = statistics.median(reparse) * 1000
    results["reparse_tasks_ms_median"] = statistics.median(timed(lambda: parse_document("tasks.tdl", texts["tasks.tdl"]),
                                                                 5, clear_caches)) * 1000

    rng = random.Random(args.seed)
    # As the language server does: the loaded model is moved out of the collector's reach, so that
    # a keystroke does not pay for a full collection over the whole workspace.
    gc.collect()
    gc.freeze()
    for label, name in (("robot", robot_name), ("tasks", "tasks.tdl")):
        times = keystrokes(ws, name, texts[name], args.edits, rng)
        results[f"keystroke_{label}_p50_ms"] = percentile(times, 50) * 1000
        results[f"keystroke_{label}_p95_ms"] = percentile(times, 95) * 1000
        results[f"keystroke_{label}_max_ms"] = max(times) * 1000

    if args.json:
        print(json.dumps(results, indent=2))
    else:
        r = results
        print(f"workspace      {r['files']} files, {r['lines']} lines ({args.robots} robots x {args.actions} actions, "
              f"{args.composites} composite tasks); {r['errors']} errors")
        print(f"grammar        {r['grammar_s'] * 1000:8.1f} ms   (the LALR parsers: tables from tdl-*.tables, or built from tdl.lark; once per process)")
        print(f"cold           {r['cold_s'] * 1000:8.1f} ms   parse + check, {r['lines_per_s']:,.0f} lines/s "
              f"(median {r['cold_median_s'] * 1000:.1f} ms of {args.repeat})")
        print(f"  parse        {r['parse_s'] * 1000:8.1f} ms   parse_document of every file")
        print(f"  check docs   {r['check_documents_s'] * 1000:8.1f} ms   Python (ast.parse), YAML, ROS names, duplicates")
        print(f"  check ws     {r['check_workspace_s'] * 1000:8.1f} ms   cross-file checks")
        print(f"compile()      {r['compile_s'] * 1000:8.1f} ms   CPython compile() of the {r['python_blocks']} Python "
              f"blocks ({r['python_lines']} lines); cold / compile() = {r['ratio_to_compile']:.1f}x")
        print(f"ast.parse      {r['ast_parse_s'] * 1000:8.1f} ms   cold / ast.parse = {r['ratio_to_ast_parse']:.1f}x")
        print(f"reparse        {r['reparse_robot_ms_median']:8.1f} ms   parse_document of {robot_name} "
              f"({r['robot_file_lines']} lines), median")
        print(f"               {r['reparse_tasks_ms_median']:8.1f} ms   parse_document of tasks.tdl "
              f"({texts['tasks.tdl'].count(chr(10))} lines), median")
        for label in ("robot", "tasks"):
            print(f"keystroke      {r[f'keystroke_{label}_p50_ms']:8.1f} ms   p50; p95 {r[f'keystroke_{label}_p95_ms']:.1f} ms, "
                  f"max {r[f'keystroke_{label}_max_ms']:.1f} ms: one character typed in "
                  f"{robot_name if label == 'robot' else 'tasks.tdl'}, then its diagnostics ({args.edits} edits)")

    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        cold_check(texts)
        prof.disable()
        for key in ("tottime", "cumulative"):
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats(key).print_stats(25)
            print(f"\n--- cProfile of one cold parse + check, by {key} ---")
            print("\n".join(buf.getvalue().splitlines()[4:40]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
