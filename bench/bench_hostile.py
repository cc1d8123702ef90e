"""Issue 13 item 2: throughput and peak memory of `tdl check`, and tdl-lsp latency, on the 5 MB inputs.

    .venv/bin/python bench/bench_hostile.py                  # everything (several minutes)
    .venv/bin/python bench/bench_hostile.py --only check     # tdl check only; --only lsp: the server only
    .venv/bin/python bench/bench_hostile.py --fraction 0.2   # inputs at 1/5 of their size (quicker)

`tdl check --format json` runs in a fresh process per input, as a user runs it: lines/s by wall clock
and by the child's own CPU time (user + system, from wait4: the machine is shared, and wall time
counts the other engineers' work too), and its peak RSS (ru_maxrss). Each input is also measured at a
tenth of its size in the same run (the baseline): the ratio of the two throughputs (lines per CPU
second, the start-up of a 3-line check taken off both) shows linearity (1.0 = linear; below 1, the
big input is slower per line). Targets (issue 13): >= 20k lines/s and
<= 300 MB for any 5 MB input.

The language server (a real `tdl-lsp` over stdio) gets didOpen of a 5 MB document, the time to its
first publishDiagnostics, then keystrokes, each waiting for the diagnostics of its version: a
character typed in a line, then Enter (every block after it moves), then lines typed one after
another in one block (`--lines`: the block outgrows its room in a labelled document, and the blocks
after it are placed again, tdl_core.incremental), with the server's CPU time for each (from /proc);
the same for the tenth-size baseline. `--unlabelled` runs each document a second time with
`tdl-lsp --labelled-above` past its size (every block after a line break is then a new object),
for the ratio. The server sends at most 1000 diagnostics
per file (tdl_lsp.state.MAX_DIAGNOSTICS); `--max-diagnostics 0` measures it sending all of them. Targets: didOpen -> diagnostics <= 5 s, a keystroke <= 200 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from fuzz import hostile  # noqa: E402

INPUTS = {  # name -> (make(scale), count at full size: 5 MB or 200k lines)
    "5 MB, an error in every robot": (lambda n: hostile.error_in_every_robot(n), 60_000),
    "5 MB valid": (lambda n: hostile.valid_file(n, 10), 7_400),
    "200k lines valid": (lambda n: hostile.valid_file(n, 10), 6_000),
}


def run_check(path: Path) -> tuple[float, float, int, int]:
    """(wall s, CPU s, peak RSS KB, exit status) of `tdl check --format json path` in a new process."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "tdl_cli.main", "check", "--format", "json", str(path)],
                            cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss, proc.returncode


def check(fraction: float) -> None:
    with tempfile.TemporaryDirectory(prefix="tdl-bench-hostile-") as tmp:
        path = Path(tmp) / "small.tdl"
        path.write_text("robot r:\n    simpleAction go():\n        pass\n", encoding="utf-8")
        startup = statistics.median(run_check(path)[1] for _ in range(3))
        print(f"tdl check of a 3-line file: {startup:.2f} s CPU (start-up; taken off both sides of the "
              f"linearity ratio)")
        print(f"{'tdl check --format json':<34} {'MB':>5} {'lines':>8} {'wall s':>7} {'lines/s':>9} "
              f"{'CPU s':>7} {'lines/CPU s':>11} {'peak RSS':>9}  linearity")
        for name, (make, count) in INPUTS.items():
            rows = []
            for label, n in (("baseline 1/10", max(1, int(count * fraction / 10))), (name, max(1, int(count * fraction)))):
                text = make(n)
                path = Path(tmp) / "big.tdl"
                path.write_text(text, encoding="utf-8")
                lines = text.count("\n")
                wall, cpu, rss_kb, rc = run_check(path)
                # (lines per CPU second past the start-up; none when the run is hardly longer than the
                # start-up itself: the difference of two close figures is noise, not a throughput)
                rows.append(lines / (cpu - startup) if cpu - startup >= 0.1 else None)
                ratio = ""
                if len(rows) == 2:
                    ratio = f"{rows[1] / rows[0]:.2f}" if None not in rows else "n/a (baseline within 0.1 s of start-up)"
                print(f"  {label if len(rows) == 1 else name:<32} {len(text) / 1e6:5.1f} {lines:>8} {wall:7.2f} "
                      f"{lines / wall:>9,.0f} {cpu:7.2f} {lines / cpu:>11,.0f} {rss_kb // 1024:>6} MB  {ratio}"
                      + ("" if rc in (0, 1) else f"  exit {rc}"))


def _cpu(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def lsp(kind: str, fraction: float, keystrokes: int, verbose: bool = False, args: tuple[str, ...] = (),
        typed_lines: int = 60) -> dict:
    """Prints the figures; returns {(document, series): median ms wall} for the full-size document."""
    import json

    from fuzz.lsp_raw import RawServer

    class Server(RawServer):
        """Each message's dict also holds when its bytes had arrived ("_arrived"), before this
        client's json.loads (about 0.25 s for the 10.8 MB of 60k diagnostics: the client's cost)."""

        def _deliver(self, body: bytes) -> None:
            arrived = time.perf_counter()
            msg = json.loads(body)
            msg["_arrived"] = arrived
            self.messages.put(msg)

    medians = {}
    for label, f in (("baseline 1/10", fraction / 10), ("", fraction)):
        text = (hostile.valid_file(max(1, int(7_400 * f)), 10) if kind == "valid"
                else hostile.error_in_every_robot(max(1, int(60_000 * f))))
        uri = "file:///tmp/tdl-bench-hostile.tdl"
        s = Server(args=args)
        try:
            s.initialize()

            def published(version: int) -> dict:
                while True:
                    m = s.messages.get(timeout=900)
                    assert m is not None, "the server closed its output"
                    if m.get("method") == "textDocument/publishDiagnostics" and m["params"]["uri"] == uri \
                            and m["params"].get("version") == version:
                        return m

            c0, t = _cpu(s.proc.pid), time.perf_counter()
            s.notify("textDocument/didOpen", {"textDocument": {"uri": uri, "languageId": "tdl", "version": 1,
                                                               "text": text}})
            m = published(1)
            open_wall, open_cpu = time.perf_counter() - t, _cpu(s.proc.pid) - c0
            time.sleep(1.0)  # let a large document's Python warnings finish (python_code.LINT_BUDGET_S)
            lines = text.count("\n")
            hwm = 0
            head = (f"  {kind:<6} {label or 'full':<14} {len(text) / 1e6:5.2f} MB  didOpen -> diagnostics "
                    f"{open_wall:6.2f} s wall ({open_cpu:5.2f} s CPU, {len(m['params']['diagnostics'])} published)")
            print(head)
            v = 2
            # A typed character, then Enter (a line break and the indentation an editor adds: every
            # block after it moves down a line), each in its own series of keystrokes; then lines
            # typed one after another at one place (each a line break with the line before it).
            first = min(lines - 2, 100 + 4993 % max(lines - 200, 1))
            for what, typed, count in (("typed character", "z", keystrokes), ("Enter", "\n        ", keystrokes),
                                       ("line after line", "        y = 1\n", typed_lines)):
                walls, cpus, arrivals = [], [], []
                for k in range(count):
                    line = min(lines - 2, 100 + (v * 997) % max(lines - 200, 1))
                    at = 8
                    if what == "line after line":
                        line, at = first + k, 0
                    c0, t = _cpu(s.proc.pid), time.perf_counter()
                    s.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": v}, "contentChanges": [
                        {"range": {"start": {"line": line, "character": at}, "end": {"line": line, "character": at}},
                         "text": typed}]})
                    m2 = published(v)
                    walls.append((time.perf_counter() - t) * 1000)
                    arrivals.append((m2["_arrived"] - t) * 1000)
                    cpus.append((_cpu(s.proc.pid) - c0) * 1000)
                    lines += typed.count("\n")
                    v += 1
                    time.sleep(0.05)
                ordered = sorted(walls)
                print(f"    {what:<16} median {statistics.median(walls):6.0f} ms wall ({statistics.median(arrivals):5.0f} ms "
                      f"until its bytes arrived) / {statistics.median(cpus):5.0f} ms CPU, p90 {ordered[int(0.9 * len(walls))]:4.0f}, "
                      f"max {max(walls):6.0f} ms, {sum(w > 200 for w in walls)} of {len(walls)} over 200 "
                      f"({len(m2['params']['diagnostics'])} published)")
                if not label:
                    medians[what] = statistics.median(walls)
                if verbose:
                    print("      each, ms wall (CPU): " + ", ".join(f"{w:.0f} ({c:.0f})" for w, c in zip(walls, cpus)))
            hwm = int(open(f"/proc/{s.proc.pid}/status").read().split("VmHWM:")[1].split()[0]) // 1024
            print(f"    peak RSS {hwm} MB")
        finally:
            s.kill()
    return medians


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["check", "lsp"])
    ap.add_argument("--fraction", type=float, default=1.0, help="size of the inputs (1.0: 5 MB / 200k lines)")
    ap.add_argument("--keystrokes", type=int, default=7)
    ap.add_argument("--kind", choices=["valid", "errors"], help="the server on one document only")
    ap.add_argument("--max-diagnostics", type=int, help="passed to tdl-lsp (0: it sends every diagnostic)")
    ap.add_argument("--lines", type=int, default=60, help="lines typed one after another in one block")
    ap.add_argument("--unlabelled", action="store_true",
                    help="each document again with its blocks at their text lines, for the ratio")
    ap.add_argument("-v", "--verbose", action="store_true", help="every keystroke's figures")
    args = ap.parse_args()
    if args.only != "lsp":
        check(args.fraction)
    if args.only != "check":
        print("tdl-lsp (stdio)")
        for kind in ("valid", "errors") if args.kind is None else (args.kind,):
            base = ("--max-diagnostics", str(args.max_diagnostics)) if args.max_diagnostics is not None else ()
            got = lsp(kind, args.fraction, args.keystrokes, args.verbose, base, args.lines)
            if args.unlabelled:
                print(f"  {kind}, unlabelled (--labelled-above {10 ** 9}):")
                was = lsp(kind, args.fraction, args.keystrokes, args.verbose, base + ("--labelled-above", str(10 ** 9)),
                          args.lines)
                print(f"  {kind}: median keystroke, labelled / unlabelled: "
                      + ", ".join(f"{what} {got[what]:.0f} / {was[what]:.0f} ms ({got[what] / was[what]:.2f})"
                                  for what in got))
    return 0


if __name__ == "__main__":
    sys.exit(main())
