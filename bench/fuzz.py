"""Fuzz the tools with hostile input for as long as asked, and measure the big hostile inputs.

    .venv/bin/python bench/fuzz.py --seconds 60            # each fuzz target for 60 s
    .venv/bin/python bench/fuzz.py --scale                 # the 5 MB and 200k-line inputs of issue 13
    .venv/bin/python bench/fuzz.py --lsp valid             # tdl-lsp: didOpen of 5 MB, then keystrokes

The fuzz targets are those of tests/fuzz/test_fuzz.py (tests/fuzz/targets.py): the core as `tdl check`
runs it, the allocation instance reader, the language server's frame reader and request handling.
It prints what it tried, every failure (with the input saved under /tmp), and the slowest input per
byte. `--scale` runs `tdl check` in a subprocess on each big input and prints lines/s and peak RSS.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from fuzz import hostile, targets  # noqa: E402


def fuzz(seconds: float, seed: int) -> int:
    import logging
    logging.disable(logging.CRITICAL)  # pygls logs every params failure it sees; the answers are checked
    rng = random.Random(seed)
    seeds = targets.seed_texts()
    failures = 0

    def core_input():
        return targets.mutate(rng.choice(seeds), rng, rng.randrange(1, 40))

    def frames_input():
        body = rng.randbytes(rng.randrange(0, 200))
        if rng.random() < 0.5:
            return f"Content-Length: {rng.choice([len(body), -1, 10**20, rng.randrange(500)])}\r\n\r\n".encode() + body
        return body

    def request_input():
        junk = [None, -1, 2**31, "0", [], {}, {"line": -3}, 1.5, True]
        params = {"textDocument": rng.choice([{"uri": "file:///x.tdl"}] + junk),
                  "position": rng.choice([{"line": rng.randrange(-2, 2**32), "character": 0}] + junk)}
        return (rng.choice(targets.METHODS), rng.choice([params, None, [], "x"]), rng.randrange(1, 10**6))

    plans = [
        ("core", core_input, lambda x: targets.check_core(x), len),
        ("instance", lambda: targets.instance_text(rng), targets.check_instance, len),
        ("lsp frames", frames_input, targets.check_frames, len),
        ("lsp requests", request_input, lambda x: targets.check_request(*x), lambda x: len(json.dumps(x[1]))),
    ]
    for name, make, check, size in plans:
        n, worst, total_bytes, t_total = 0, (0.0, None), 0, 0.0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            x = make()
            t0 = time.perf_counter()
            try:
                check(x)
            except Exception:  # noqa: BLE001
                failures += 1
                fd, path = tempfile.mkstemp(prefix=f"tdl-fuzz-{name.replace(' ', '-')}-", suffix=".txt")
                with os.fdopen(fd, "w", encoding="utf-8", errors="surrogatepass") as f:
                    f.write(repr(x))
                print(f"FAIL {name}: input saved to {path}\n{traceback.format_exc(limit=3)}")
            dt = time.perf_counter() - t0
            n += 1
            b = max(size(x), 1)
            total_bytes += b
            t_total += dt
            if dt / b > worst[0]:
                worst = (dt / b, b)
        print(f"{name:<13} {n:>7} inputs, {total_bytes / 1e6:7.2f} MB, {t_total / max(n, 1) * 1e3:7.2f} ms mean, "
              f"slowest {worst[0] * 1e6:8.2f} µs/byte (an input of {worst[1]} bytes)")
    return failures


SCALE = {
    "5 MB valid": lambda: hostile.valid_file(7_400, 10),
    "5 MB, an error in every robot": lambda: hostile.error_in_every_robot(60_000),
    "200k distinct parameters": lambda: hostile.many_parameters(200_000),
    "200k duplicate parameters": lambda: hostile.many_parameters(200_000, distinct=False),
    "200k lines valid": lambda: hostile.valid_file(6_000, 10),
    "1000 robots x 1000 tasks": lambda: hostile.robots_and_tasks(1000),
    "40k robots with setup:": lambda: hostile.robots_with_setup(40_000),
}


def scale(names: list[str] | None, timeout: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in SCALE.items():
            if names and not any(n in name for n in names):
                continue
            text = make()
            path = Path(tmp) / "big.tdl"
            path.write_text(text, encoding="utf-8")
            lines = text.count("\n")
            # Peak RSS from VmHWM (ru_maxrss survives exec on Linux: it would be this process's).
            code = ("import re, sys, time; from tdl_cli.main import main; t = time.perf_counter(); "
                    "rc = main(['check', '--format', 'json', sys.argv[1]]); "
                    "hwm = re.search(r'VmHWM:\\s*(\\d+)', open('/proc/self/status').read()).group(1); "
                    "print(time.perf_counter() - t, hwm, rc, file=sys.stderr)")
            try:
                r = subprocess.run([sys.executable, "-c", code, str(path)], cwd=REPO, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.PIPE, text=True,
                                   timeout=timeout, env=dict(os.environ, PYTHONPATH=str(REPO)))
                seconds, rss_kb, rc = r.stderr.strip().splitlines()[-1].split()
                seconds = float(seconds)
                print(f"{name:<32} {len(text) / 1e6:5.1f} MB {lines:>8} lines  {seconds:7.2f} s  "
                      f"{lines / seconds:>9,.0f} lines/s  peak RSS {int(rss_kb) // 1024:>5} MB  exit {rc}")
            except subprocess.TimeoutExpired:
                print(f"{name:<32} {len(text) / 1e6:5.1f} MB {lines:>8} lines  > {timeout:g} s (stopped)")
            except (ValueError, IndexError):
                print(f"{name:<32} failed: {r.stderr[-500:]}")


def lsp(kind: str) -> None:
    """didOpen of a 5 MB document in a real tdl-lsp (stdio) until its diagnostics, then keystrokes."""
    import re
    from fuzz.lsp_raw import RawServer

    text = hostile.valid_file(7_400, 10) if kind == "valid" else hostile.error_in_every_robot(60_000)
    uri = "file:///tmp/tdl-fuzz-big.tdl"
    s = RawServer()
    try:
        s.initialize()

        def published(version: int):
            while True:
                m = s.messages.get(timeout=900)
                if m and m.get("method") == "textDocument/publishDiagnostics" and m["params"]["uri"] == uri \
                        and m["params"].get("version") == version:
                    return m
        t = time.perf_counter()
        s.notify("textDocument/didOpen", {"textDocument": {"uri": uri, "languageId": "tdl", "version": 1, "text": text}})
        m = published(1)
        print(f"lsp {kind:<6} {len(text) / 1e6:.1f} MB didOpen -> diagnostics {time.perf_counter() - t:6.2f} s "
              f"({len(m['params']['diagnostics'])} diagnostics)")
        times = []
        for v in range(2, 7):
            line = 100 + v * 1000
            t = time.perf_counter()
            s.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": v}, "contentChanges": [
                {"range": {"start": {"line": line, "character": 8}, "end": {"line": line, "character": 8}},
                 "text": "z"}]})
            published(v)
            times.append(time.perf_counter() - t)
        hwm = re.search(r"VmHWM:\s*(\d+)", open(f"/proc/{s.proc.pid}/status").read()).group(1)
        print(f"lsp {kind:<6} keystroke -> diagnostics: " + " ".join(f"{x * 1000:.0f}" for x in times)
              + f" ms; server peak RSS {int(hwm) // 1024} MB")
    finally:
        s.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="per fuzz target (default 10)")
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--scale", action="store_true", help="measure the big inputs instead of fuzzing")
    ap.add_argument("--only", nargs="*", help="with --scale: only inputs whose name contains one of these")
    ap.add_argument("--lsp", choices=["valid", "errors"], help="time tdl-lsp on a 5 MB document instead")
    ap.add_argument("--timeout", type=float, default=300.0, help="with --scale: per input (default 300 s)")
    args = ap.parse_args()
    if args.lsp:
        lsp(args.lsp)
        return 0
    if args.scale:
        scale(args.only, args.timeout)
        return 0
    failures = fuzz(args.seconds, args.seed)
    print(f"{failures} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
