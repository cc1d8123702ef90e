"""In-process figures of Python intelligence in code blocks (tdl_lsp/python_code.py), and the linter
choice behind TDL204: pyflakes in process against ruff as a subprocess (if `ruff` is on PATH).

    .venv/bin/python bench/bench_python_code.py [-n 30] [--robots 50] [--actions 40]

On a robot of the synthetic workspace (bench/synthetic.py) and on the football example's robots:
  jedi completion after `tdl.` (warm), hover, signature help     p50/p95 per request
  lint of one block (pyflakes on its virtual module, uncached)     p50/p95
  lint of a whole robot after a keystroke in one action            p50/p95 (what a publish pays)
  ruff check of the same modules, one process each                 p50/p95 (the alternative)
The end-to-end latencies over stdio (and the targets) are in bench/bench_lsp.py.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from tdl_core.text import Position  # noqa: E402
from tdl_lsp import python_code as pc  # noqa: E402
from tdl_lsp.state import ServerState  # noqa: E402


def stats(ms: list[float]) -> str:
    s = sorted(ms)
    p95 = s[min(len(s) - 1, int(round(0.95 * (len(s) - 1))))]
    return f"p50 {statistics.median(s):7.2f} ms  p95 {p95:7.2f} ms  (n={len(s)})"


def timed(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1000)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=30)
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--actions", type=int, default=40)
    args = ap.parse_args(argv)
    from synthetic import make_workspace

    tmp = tempfile.TemporaryDirectory(prefix="tdl-bench-py-")
    files = make_workspace(Path(tmp.name) / "ws", robots=args.robots, actions=args.actions, composites=10, seed=0)
    robot_file = next(Path(f) for f in files if "robot " in Path(f).read_text(encoding="utf-8")[:2000])
    st = ServerState()
    uri = robot_file.as_uri()
    text = robot_file.read_text(encoding="utf-8")
    # a line `tdl.` at the start of the first simple action's body
    head = text.index("simpleAction")
    body = text.index("\n", head) + 1
    first = text[body:text.index("\n", body)]
    indent = first[: len(first) - len(first.lstrip(" \t"))]
    text = text[:body] + indent + "tdl.\n" + text[body:]
    st.open.add(uri)
    st.set_text(uri, text)
    line = text.count("\n", 0, body)
    t0 = time.perf_counter()
    pc.warm_up()
    print(f"robot {robot_file.name}: {text.count(chr(10))} lines; jedi warm-up {time.perf_counter() - t0:.2f} s")
    at = Position(line, len(indent) + 4)
    print("  completion after tdl. (jedi)        ", stats(timed(lambda: pc.completion(st, uri, at), args.n)))
    name_text = text[:body] + indent + "ma\n" + text[body:]
    st.set_text(uri, name_text)
    name_at = Position(line, len(indent) + 2)
    print("  completion of a name (jedi)         ", stats(timed(lambda: pc.completion(st, uri, name_at), args.n)))
    st.set_text(uri, text)
    print("  hover on tdl                        ", stats(timed(lambda: pc.hover(st, uri, Position(line, len(indent) + 1)), args.n)))
    doc = st.ws.document(uri)
    robot = doc.robots[0]
    blocks = [b for b in robot.code_blocks() if b.language == "python"]

    def lint_all_uncached():
        pc.lint_source.cache_clear()
        for b in blocks:
            pc.lint_block(doc.file, robot, b)

    per_block = [t / len(blocks) for t in timed(lint_all_uncached, args.n)]
    print(f"  pyflakes, one block ({len(blocks)} blocks)    ", stats(per_block))
    # a keystroke in one action: what lint_document pays in a publish (the other blocks are cached)
    code_at = text.index("\n", body + len(indent) + 5)
    ks = []
    for i in range(args.n):
        text = text[:code_at] + "x" + text[code_at:]
        st.set_text(uri, text)
        d = st.ws.document(uri)
        t0 = time.perf_counter()
        pc.lint_document(d)
        ks.append((time.perf_counter() - t0) * 1000)
    print("  lint of the robot after a keystroke ", stats(ks))
    ruff = shutil.which("ruff")
    if ruff is None:
        print("  ruff: not on PATH (pip install ruff to compare)")
    else:
        mods = [pc.lint_module(robot, b).source for b in blocks[: min(len(blocks), 10)]]
        out = []
        for i in range(args.n):
            m = mods[i % len(mods)]
            t0 = time.perf_counter()
            subprocess.run([ruff, "check", "--no-cache", "--select", "F", "--output-format", "json",
                            "--stdin-filename", "block.py", "-"], input=m, capture_output=True, text=True)
            out.append((time.perf_counter() - t0) * 1000)
        print("  ruff, one block (a process each)    ", stats(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
