"""Benchmark of `tdl build` on a synthetic workspace (default: 50 robots, 40 actions, 300 composite tasks).

    .venv/bin/python bench/bench_build.py [--robots 50] [--actions 40] [--composites 300] [--repeat 3] [--json]

Measures, in-process (the `build()` the CLI calls: load, check, render, compile check, write):
  cold      a build into an empty output folder
  no-op     the same build again (nothing changes: no file is rewritten)
  one robot a rebuild after one robot's file changed
and the wall time of the `tdl build` command itself (interpreter start included) for a no-op rebuild.

The workspace comes from bench/synthetic.py's make_workspace(folder, robots=, actions=, composites=)
when that module exists, else from the small generator below.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import random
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

from generator import build  # noqa: E402


def make_workspace_here(folder: Path, robots: int = 50, actions: int = 40, composites: int = 300,
                        seed: int = 4) -> None:
    """Robot files with setup:, `actions` simple actions of 4-12 lines, two custom nodes and a provided
    node with Parameters each; tasks.tdl with `composites` composite tasks of 2-4 tasks."""
    rng = random.Random(seed)
    folder.mkdir(parents=True, exist_ok=True)
    arity = {f"act{i}": i % 3 for i in range(actions)}
    implemented: list[list[str]] = []
    for r in range(robots):
        names = [a for i, a in enumerate(arity) if (i + r) % 7 != 0]
        implemented.append(names)
        out = [f"robot bot{r}:", "", "\tPublishedData:", '\t\tlat: "lat"', '\t\tlng: "lng"', "", "\tsetup:",
               "\t\timport math", "\t\tfrom geometry_msgs.msg import Twist",
               '\t\tcmd_vel = node.create_publisher(Twist, "cmd_vel", 10)', f"\t\tSPEED = {0.2 + r % 5 * 0.1:.1f}",
               "\t\tdef drive(v, w=0.0):", "\t\t\tt = Twist()", "\t\t\tt.linear.x, t.angular.z = float(v), float(w)",
               "\t\t\tcmd_vel.publish(t)", ""]
        for a in names:
            params = ", ".join(f"p{k}" for k in range(arity[a]))
            out.append(f"\tsimpleAction {a}({params}):")
            for k in range(rng.randint(4, 12)):
                kind = k % 4
                if kind == 0:
                    out.append(f"\t\tlogger.info(\"{a} step {k}\")")
                elif kind == 1:
                    out.append("\t\tif tdl.cancelled():")
                    out.append("\t\t\treturn False")
                elif kind == 2:
                    out.append(f"\t\tdrive(SPEED * {k}, math.sin({k}))")
                else:
                    out.append(f"\t\ttdl.sleep(0.0{k % 10})")
            out.append("\t\treturn True")
            out.append("")
        for n in ("odometry", "gps"):
            out += [f"\trosNode {n}():", "\t\tfrom std_msgs.msg import String",
                    '\t\tpub = node.create_publisher(String, "status", 10)',
                    "\t\tdef tick():", f'\t\t\tpub.publish(String(data="{n}"))', "\t\tnode.create_timer(0.5, tick)", ""]
        out += ['\trosNode nav2_controller("controller_server", "controller"):', "\t\tParameters:",
                "\t\t\tcontroller_frequency: 20.0", "\t\t\tgoal_checker:", "\t\t\t\txy_goal_tolerance: 0.25",
                f"\t\t\t\tyaw_goal_tolerance: 0.{r % 9 + 1}", ""]
        (folder / f"bot{r}.tdl").write_text("\n".join(out) + "\n", encoding="utf-8")
    lines = []
    for c in range(composites):
        lines.append(f"compositeTask mission{c}(lat, lng):")
        for t in range(rng.randint(2, 4)):
            robot = (c * 3 + t) % robots
            lines.append(f"\ttask role{t}():")
            for a in rng.sample(implemented[robot], k=min(3, len(implemented[robot]))):
                n = arity[a]
                if n == 2:
                    lines.append(f"\t\t{a}(lat, lng):")
                elif n == 1:
                    lines.append(f'\t\t{a}(args=("{rng.randint(1, 99)}")):')
                else:
                    lines.append(f"\t\t{a}():")
        lines.append("")
    (folder / "tasks.tdl").write_text("\n".join(lines) + "\n", encoding="utf-8")


def make_workspace(folder: Path, robots: int, actions: int, composites: int) -> str:
    spec_path = HERE / "synthetic.py"
    if spec_path.exists():
        spec = importlib.util.spec_from_file_location("bench_synthetic", spec_path)
        mod = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(mod)
            mod.make_workspace(folder, robots=robots, actions=actions, composites=composites)
            return "bench/synthetic.py"
        except Exception as e:  # a different signature: fall back to ours
            print(f"bench/synthetic.py did not work here ({e}); using bench_build's own generator",
                  file=sys.stderr)
            shutil.rmtree(folder, ignore_errors=True)
    make_workspace_here(folder, robots, actions, composites)
    return "bench/bench_build.py"


def edit_one_robot(project: Path, i: int) -> bool:
    """Add a statement at the top of the first robot file's setup: block (a one-line change)."""
    import re

    for f in sorted(project.glob("*.tdl")):
        lines = f.read_text(encoding="utf-8").split("\n")
        for k, ln in enumerate(lines):
            if re.match(r"^\s*setup:\s*$", ln):
                nxt = next((x for x in lines[k + 1:] if x.strip()), None)
                if nxt is None:
                    break
                ws = nxt[: len(nxt) - len(nxt.lstrip())]
                lines.insert(k + 1, f"{ws}_bench_edit = {i}")
                f.write_text("\n".join(lines), encoding="utf-8")
                return True
    return False


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    value = fn()
    return time.perf_counter() - t0, value


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--actions", type=int, default=40)
    ap.add_argument("--composites", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="tdl-bench-build-") as tmp:
        tmp = Path(tmp)
        project = tmp / "project"
        source = make_workspace(project, args.robots, args.actions, args.composites)
        cold, noop, one, cli = [], [], [], []
        phases, noop_phases = [], []
        stats = {}
        for i in range(args.repeat):
            out = tmp / f"out{i}"
            seconds, result = timed(lambda: build([str(project)], out))
            if not result.ok:
                bad = [d for d in result.diagnostics if d.is_error][:5]
                print("the synthetic workspace does not build:", *[f"{d.file}:{d.range.start.line + 1}: "
                                                                   f"{d.message}" for d in bad], sep="\n  ")
                return 1
            cold.append(seconds)
            phases.append(result.timings)
            stats["files"] = len(result.stats.written)
            stats["packages"] = len(result.packages)
            seconds, result = timed(lambda: build([str(project)], out))
            assert not result.stats.written, result.stats.written[:5]
            noop.append(seconds)
            noop_phases.append(result.timings)
            if edit_one_robot(project, i):
                seconds, result = timed(lambda: build([str(project)], out))
                assert result.ok
                one.append(seconds)
                stats["files_rewritten_after_one_change"] = len(result.stats.written)
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
            seconds, p = timed(lambda: subprocess.run([sys.executable, "-m", "tdl_cli.main", "build", str(project),
                                                       "-o", str(out)], capture_output=True, text=True, env=env))
            assert p.returncode == 0, p.stdout + p.stderr
            cli.append(seconds)
        tdl_lines = sum(len(f.read_text().split("\n")) for f in project.glob("*.tdl"))
    report = {
        "workspace": {"robots": args.robots, "actions": args.actions, "composites": args.composites,
                      "tdl_lines": tdl_lines, "generator": source},
        "output": stats,
        "seconds": {"cold": statistics.median(cold), "noop": statistics.median(noop),
                    "one_robot_changed": statistics.median(one) if one else None,
                    "cli_noop_wall": statistics.median(cli)},
        "phases": {"cold": {k: statistics.median(p[k] for p in phases) for k in phases[0]},
                   "noop": {k: statistics.median(p[k] for p in noop_phases) for k in noop_phases[0]}},
        "runs": {"cold": cold, "noop": noop, "one_robot_changed": one, "cli_noop_wall": cli},
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        s = report["seconds"]
        print(f"tdl build: {args.robots} robots x {args.actions} actions, {args.composites} composite tasks "
              f"({tdl_lines} lines of .tdl; workspace from {source})")
        print(f"  output: {stats['packages']} packages, {stats['files']} files")
        def split(which):
            return ", ".join(f"{k} {v:.2f}" for k, v in report["phases"][which].items())

        print(f"  cold build           {s['cold']:.2f} s   ({split('cold')})")
        print(f"  no-op rebuild        {s['noop']:.2f} s   (0 files rewritten; {split('noop')})")
        if s["one_robot_changed"] is not None:
            print(f"  one robot changed    {s['one_robot_changed']:.2f} s   "
                  f"({stats['files_rewritten_after_one_change']} file(s) rewritten)")
        print(f"  `tdl build` no-op    {s['cli_noop_wall']:.2f} s wall (interpreter start included)")
        print(f"  median of {args.repeat} run(s), {os.cpu_count()} CPU(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
