"""TDL against Langium 4.4 (Node 22) on the same text, and against CPython's compile(), interleaved.

    .venv/bin/python bench/bench_vs_langium.py [--rounds 5] [--files 1000] [--big-lines 8000] [--json]

Langium and Node come from npm, installed into bench/.langium/ (git-ignored) on the first run; the
Langium side is bench/bench_vs_langium.mjs (TDL's grammar in Langium: indentation-aware lexer, action
references linked across files). Without npm, or when the install fails, the Langium rows are
skipped, saying so. Every round runs each measure for both tools back to back; the figures are the
medians over the rounds (the machine is shared: ratios within a round are what to read).

  one big file, repeated full build   one file of ~8k lines (robots and composite tasks), parsed and
                                      checked again and again in one warm process (TDL: a fresh
                                      Workspace with the core's caches emptied; Langium: a fresh
                                      document, parse + link + validate); median of the repeats
  small files, first build            1000 files (~37k lines, 31% task lines: bench/synthetic.py's
                                      make_small_workspace) read and checked once, in a fresh process
                                      (TDL: load_workspace + diagnostics, the grammar included;
                                      Langium: services + build), timed inside the process
  small files, whole check process    `tdl check DIR` against `node run.mjs check DIR`, wall time
  22.8k-line workspace vs compile()   bench/synthetic.py's default workspace: load_workspace +
                                      diagnostics in a fresh process, against CPython compile() of
                                      the robot.py and node modules `tdl build` generates from it, in
                                      another fresh process (reading excluded); also the in-process
                                      bench_core measure (cold parse + check / compile() of the blocks);
                                      and the same load as `tdl check` and `tdl-lsp` do it (the LALR
                                      tables from the per-user grammar cache, no gc while loading)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(HERE))

import synthetic  # noqa: E402

LANGIUM_DIR = HERE / ".langium"
LANGIUM_VERSION = "4.4"
NODE_VERSION = "22"
PY = sys.executable


def ensure_langium() -> tuple[Path | None, str]:
    """(node binary, '') when Langium is ready in bench/.langium, else (None, why not)."""
    node = LANGIUM_DIR / "node_modules" / ".bin" / "node"
    ready = (LANGIUM_DIR / "node_modules" / "langium" / "package.json").is_file() and node.exists()
    if not ready:
        npm = shutil.which("npm")
        if npm is None:
            return None, "npm is not installed"
        LANGIUM_DIR.mkdir(exist_ok=True)
        pkg = LANGIUM_DIR / "package.json"
        if not pkg.exists():
            pkg.write_text('{"name": "tdl-bench-langium", "private": true, "type": "module"}\n', encoding="utf-8")
        try:
            proc = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--prefix", str(LANGIUM_DIR),
                                   f"langium@{LANGIUM_VERSION}", f"node@{NODE_VERSION}"],
                                  capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired) as e:
            return None, f"npm install failed: {e}"
        if proc.returncode != 0 or not node.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            return None, "npm install failed (registry unreachable?): " + " | ".join(tail)
    shutil.copyfile(HERE / "bench_vs_langium.mjs", LANGIUM_DIR / "run.mjs")
    return node, ""


def big_file(dest: Path, lines: int) -> Path:
    """One file of about `lines` lines: synthetic robots and composite tasks concatenated."""
    robots = max(1, round(lines * 0.63 / 386))
    composites = max(1, round(lines * 0.37 / 12.2))
    with tempfile.TemporaryDirectory() as tmp:
        paths = synthetic.make_workspace(tmp, robots=robots, actions=40, composites=composites)
        text = "\n".join(p.read_text(encoding="utf-8") for p in paths)
    path = dest / "big.tdl"
    path.write_text(text, encoding="utf-8")
    return path


def run_json(cmd: list[str], cwd: Path | None = None) -> dict:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd[:3]} failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


TDL_REPEAT = """
import json, sys, time, statistics
sys.path.insert(0, {bench!r})
from bench_core import clear_caches
from tdl_core import Workspace
text = open({path!r}, encoding="utf-8").read()
times = []
for _ in range({n}):
    t0 = time.perf_counter()
    clear_caches()
    ws = Workspace()
    ws.set_document({path!r}, text)
    ws.all_diagnostics()
    times.append((time.perf_counter() - t0) * 1000)
print(json.dumps({{"times_ms": times}}))
"""

TDL_FIRST = """
import gc, json, sys, time
t0 = time.perf_counter()
from tdl_core.files import load_workspace
t1 = time.perf_counter()
{edge}
ws, errors = load_workspace([{path!r}])
diags = ws.all_diagnostics()
t2 = time.perf_counter()
"""
# What `tdl check` and `tdl-lsp` do around the same load (tdl_cli/check.py, tdl_lsp/server.py): the LALR
# tables from the per-user cache, and no garbage collection while the model is built.
EDGE = "from tdl_core.parser import enable_grammar_cache; enable_grammar_cache(); gc.disable()"
TDL_FIRST += """
print(json.dumps({{"import_ms": (t1 - t0) * 1000, "build_ms": (t2 - t1) * 1000, "diagnostics": len(diags),
                  "errors": sum(d.is_error for d in diags)}}))
"""

COMPILE = """
import json, sys, time
sources = [(p, open(p, encoding="utf-8").read()) for p in {paths!r}]
t0 = time.perf_counter()
for p, s in sources:
    compile(s, p, "exec", dont_inherit=True)
print(json.dumps({{"compile_ms": (time.perf_counter() - t0) * 1000, "lines": sum(s.count(chr(10)) for _, s in sources)}}))
"""


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, capture_output=True, timeout=900)
    return (time.perf_counter() - t0) * 1000


def median(values: list[float]) -> float:
    return statistics.median(values) if values else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--files", type=int, default=1000, help="files of the small-file workspace")
    ap.add_argument("--big-lines", type=int, default=8000, help="lines of the one big file")
    ap.add_argument("--repeat", type=int, default=8, help="full builds of the big file per round (3 warm-up)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    node, why = ensure_langium()
    if node is None:
        print(f"bench_vs_langium: Langium skipped: {why}", file=sys.stderr)
    tdl = str(Path(PY).with_name("tdl"))
    rows: dict[str, dict[str, list[float]]] = {}

    def add(row: str, side: str, value: float) -> None:
        rows.setdefault(row, {}).setdefault(side, []).append(value)

    with tempfile.TemporaryDirectory(prefix="tdl-vs-langium-") as tmp:
        root = Path(tmp)
        big = big_file(root, args.big_lines)
        small = root / "small"
        synthetic.make_small_workspace(small, files=args.files)
        ws22 = root / "ws22"
        synthetic.make_workspace(ws22)
        build = root / "build"
        subprocess.run([tdl, "build", str(ws22), "-o", str(build)], capture_output=True, check=True, timeout=900)
        generated = sorted(str(p) for p in build.rglob("*.py")
                           if p.name == "robot.py" or (p.parent.name == "nodes" and p.name != "__init__.py"))
        sizes = {"big_lines": big.read_text(encoding="utf-8").count("\n") + 1,
                 "small_files": sum(1 for _ in small.glob("*.tdl")),
                 "small_lines": sum(p.read_text(encoding="utf-8").count("\n") + 1 for p in small.glob("*.tdl")),
                 "ws22_lines": sum(p.read_text(encoding="utf-8").count("\n") + 1 for p in ws22.glob("*.tdl")),
                 "generated_py_files": len(generated)}
        for r in range(args.rounds):
            # one big file, repeated full build (the first builds warm the process up: not counted)
            t = run_json([PY, "-c", TDL_REPEAT.format(bench=str(HERE), path=str(big), n=args.repeat)])
            add("big", "tdl", median(t["times_ms"][3:]))
            if node:
                t = run_json([str(node), "run.mjs", "repeat", str(big), str(args.repeat)], cwd=LANGIUM_DIR)
                add("big", "langium", median(t["times_ms"][3:]))
            # small files: first build in a fresh process, then a whole check process
            t = run_json([PY, "-c", TDL_FIRST.format(path=str(small), edge="")])
            add("first", "tdl", t["build_ms"])
            if node:
                t = run_json([str(node), "run.mjs", "first", str(small)], cwd=LANGIUM_DIR)
                add("first", "langium", t["total_ms"])
            add("process", "tdl", wall([tdl, "check", str(small)]))
            if node:
                add("process", "langium", wall([str(node), str(LANGIUM_DIR / "run.mjs"), "check", str(small)]))
            # the 22.8k-line workspace against CPython compile() of what tdl build makes of it
            t = run_json([PY, "-c", TDL_FIRST.format(path=str(ws22), edge="")])
            add("ws22", "tdl", t["build_ms"])
            t = run_json([PY, "-c", TDL_FIRST.format(path=str(ws22), edge=EDGE)])
            add("ws22edge", "tdl", t["build_ms"])
            t = run_json([PY, "-c", COMPILE.format(paths=generated)])
            add("ws22", "compile", t["compile_ms"])
            add("ws22edge", "compile", t["compile_ms"])
            sizes["generated_py_lines"] = t["lines"]
            print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)

    def fig(row: str, side: str) -> float:
        return median(rows.get(row, {}).get(side, []))

    def ratio(row: str, a: str, b: str) -> float:
        # per round, then the median: both sides of a round ran under the same load
        pairs = list(zip(rows.get(row, {}).get(a, []), rows.get(row, {}).get(b, [])))
        return median([x / y for x, y in pairs])

    table = [
        (f"one {sizes['big_lines']}-line file, repeated full build (median)", "big", "langium"),
        (f"{sizes['small_files']} small files ({sizes['small_lines']} lines), first build in process", "first", "langium"),
        (f"{sizes['small_files']} small files, whole `tdl check` process", "process", "langium"),
        (f"{sizes['ws22_lines']}-line workspace, fresh process, vs compile() of its "
         f"{sizes['generated_py_files']} generated modules", "ws22", "compile"),
        (f"the same, loaded as `tdl check` and `tdl-lsp` load it (grammar cache, no gc while loading)",
         "ws22edge", "compile"),
    ]
    result = {"sizes": sizes, "rounds": args.rounds, "langium": None if node is None else LANGIUM_VERSION,
              "skipped": why or None, "rows": []}
    for label, row, other in table:
        result["rows"].append({"measure": label, "tdl_ms": round(fig(row, "tdl"), 1),
                               other + "_ms": round(fig(row, other), 1),
                               "ratio_tdl_to_" + other: round(ratio(row, "tdl", other), 2),
                               "per_round": rows.get(row, {})})
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"TDL vs Langium {LANGIUM_VERSION} (Node {NODE_VERSION}) and CPython compile(); median of "
          f"{args.rounds} interleaved rounds" + (f"; Langium skipped: {why}" if why else ""))
    print(f"| measure (same text) | TDL | other | TDL / other |")
    print(f"|---|---|---|---|")
    for label, row, other in table:
        name = "compile()" if other == "compile" else "Langium"
        if not rows.get(row, {}).get(other):
            print(f"| {label} | {fig(row, 'tdl'):.0f} ms | {name}: skipped | — |")
            continue
        print(f"| {label} | {fig(row, 'tdl'):.0f} ms | {name} {fig(row, other):.0f} ms | "
              f"{ratio(row, 'tdl', other):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
