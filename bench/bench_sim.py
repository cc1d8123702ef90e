"""Benchmark of the simulation: real-time factor and the demo mission's wall time.

    .venv/bin/python bench/bench_sim.py [--robots 4 20] [--speed 0] [--modes own robot container]

- physics alone (this process, no ROS): sim seconds per wall second of World.step with N robots
  driving — the baseline the full runs are compared with;
- the full loop (`tdl sim`, headless, unpaced with --speed 0): physics + bridge + every robot's
  processes closing their control loops over ROS 2, on sim time, hosted three ways (--modes):
  `own` (the default: every node its own process, as on real robots), `robot` (`--processes N`
  for N robots: each robot's nodes in one process of its own) and `container` (`--container`:
  every robot in one process); RTF of the mission (sim seconds / wall seconds from submit to
  completion, as tdl sim prints it) and of the whole run (as the bridge reports it, start-up included);
- the demo mission (examples/football/mission.json, 4 robots): wall time of `tdl sim` from start
  to exit, and the sim time the mission took;
- CPU per sim second of the mission (from "robots ready" to its completion), every process of the
  run and the bridge alone (its loop is the serial part): unlike the RTF, this hardly depends on
  what else the machine runs, so it is the figure to compare runs by.

With 20 robots the project is made of 5 copies of each football robot, and the mission is ten
Entertain_Humans (every robot drives and spins). Targets (issue 9): RTF >= 8 with 4 robots, >= 3
with 20; demo mission <= 60 s wall.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
FOOTBALL = REPO / "examples" / "football"
TDL = [sys.executable, "-m", "tdl_cli.main"]


def physics_rtf(n: int, seconds: float = 20.0) -> float:
    from sim.bridge import make_client
    from sim.world import World

    robots = {f"r{i}": {"kind": ("turtlebot", "pioneer3at", "youbot")[i % 3],
                        "start": [-8 + 2.0 * (i % 8), -5 + 2.5 * (i // 8), 0.0]} for i in range(n)}
    w = World(make_client(False), robots)
    t = time.perf_counter()
    while w.time < seconds:
        for i, name in enumerate(robots):
            w.command(name, 0.3, 0.0, 0.2 if i % 2 else -0.2)
        w.step(0.02)
    return w.time / (time.perf_counter() - t)


def team_project(folder: Path, copies: int) -> tuple[Path, Path]:
    """`copies` of each football robot (renamed), their world and a mission that moves them all."""
    folder.mkdir(parents=True)
    shutil.copy(FOOTBALL / "tasks.tdl", folder)
    world, n = {"robots": {}}, 0
    kinds = {"turtlebot": "turtlebot", "pioneer3at": "pioneer3at", "youbot": "youbot", "youbot_2": "youbot"}
    for k in range(copies):
        for base, kind in kinds.items():
            name = f"{base}_{k}"
            text = (FOOTBALL / f"{base}.tdl").read_text()
            (folder / f"{name}.tdl").write_text(re.sub(rf"^(\s*)robot {base}:", rf"\1robot {name}:", text, count=1,
                                                       flags=re.M))
            world["robots"][name] = {"kind": kind, "start": [-8.0 + 2.0 * (n % 9), -5.0 + 2.5 * (n // 9), 0.0]}
            n += 1
    (folder / "sim.json").write_text(json.dumps(world))
    from sim.world import field_to_geo

    entries = []
    for i in range(n // 2):
        lat, lng = field_to_geo(-6.0 + 3.0 * (i % 5), -3.0 + 6.0 * (i // 5))
        entries.append({"id": f"show{i}", "name": "Entertain_Humans", "lat": lat, "lng": lng, "timeout": 600})
    mission = folder / "mission.json"
    mission.write_text(json.dumps({"composite_tasks": entries}))
    return folder, mission


def full_run(project: Path, mission: Path, build: Path, speed: float, hosting: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = str(random.randint(1, 101))
    subprocess.run([*TDL, "build", str(project), "-o", str(build)], env=env, capture_output=True, check=True)
    subprocess.run([*TDL, "launch", str(build), "--dry-run"], env=env, capture_output=True, check=True)
    t = time.monotonic()
    record = build / "record"
    proc = subprocess.Popen([*TDL, "sim", str(project), "--mission", str(mission), "--build", str(build), "--speed",
                             str(speed), "--timeout", "600", "--no-web", "--record", str(record), *hosting],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, marks = [], {}
    for line in proc.stdout:  # CPU of every process at the mission's start and end (/proc, Linux)
        lines.append(line)
        stamp = re.match(r"\[t=\s*([\d.]+)s\]", line)
        if stamp and "robots ready" in line:
            marks["start"] = (float(stamp.group(1)), tree_cpu(proc.pid))
        elif stamp and "completed in" in line and "mission" in line:
            marks["end"] = (float(stamp.group(1)), tree_cpu(proc.pid))
    proc.wait(timeout=1800)
    wall = time.monotonic() - t
    out = "".join(lines)
    rtf = re.findall(r"s of sim time in [\d.]+ s: real-time factor ([\d.]+)", out)
    took = re.findall(r"completed in ([\d.]+) s of sim time \(([\d.]+) s wall: real-time factor ([\d.]+)\)", out)
    nan = float("nan")
    cpu = bridge = nan
    per_process = []
    if "start" in marks and "end" in marks and marks["end"][0] > marks["start"][0]:
        (t0, c0), (t1, c1) = marks["start"], marks["end"]
        spent = {pid: c1[pid][1] - c0.get(pid, (None, 0.0))[1] for pid in c1}
        cpu = 1000 * sum(spent.values()) / (t1 - t0)
        bridge = 1000 * sum(v for pid, v in spent.items() if "sim.bridge" in c1[pid][0]) / (t1 - t0)
        per_process = sorted(((1000 * v / (t1 - t0), process_label(c1[pid][0])) for pid, v in spent.items()),
                             reverse=True)
    paths = trajectories(record)
    return {"code": proc.returncode, "wall": wall, "rtf": float(rtf[-1]) if rtf else nan,
            "mission_sim_s": float(took[-1][0]) if took else nan, "mission_rtf": float(took[-1][2]) if took else nan,
            "cpu_ms_per_sim_s": cpu, "bridge_ms_per_sim_s": bridge, "per_process": per_process, "tail": out[-1500:], "final": final_poses(paths),
            "stats": trajectory_stats(paths)}


def process_label(cmd: str) -> str:
    """A short name for one process of a run, from its command line."""
    words = cmd.split()
    for w in words:
        if w.startswith("__node:="):
            ns = next((x.split(":=", 1)[1] for x in words if x.startswith("__ns:=")), "")
            return f"{ns.strip('/')}/{w.split(':=', 1)[1]}"
    for key in ("sim.bridge", "tdl_cli.container", "tdl_cli.main sim", "tdl_cli.main launch"):
        if key in cmd:
            return key
    return " ".join(words[:3])[:40]


def tree_cpu(root: int) -> dict[int, tuple[str, float]]:
    """pid -> (command line, CPU seconds so far) of `root` and its descendants, from /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    children: dict[int, list[int]] = {}
    stats: dict[int, list[str]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(d)] = fields
            children.setdefault(int(fields[1]), []).append(int(d))
    out, todo = {}, [root]
    while todo:
        pid = todo.pop()
        todo += children.get(pid, [])
        if pid in stats:
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
            except OSError:
                cmd = ""
            out[pid] = (cmd, (int(stats[pid][11]) + int(stats[pid][12])) / tick)
    return out


def trajectories(record: Path) -> dict:
    """name -> [(x, y, yaw or None)] of every trajectory_*.csv of a run (the ball's has no yaw)."""
    out = {}
    for f in record.glob("trajectory_*.csv"):
        rows = [line.split(",") for line in f.read_text().strip().splitlines()[1:]]
        out[f.stem[len("trajectory_"):]] = [(float(r[1]), float(r[2]), float(r[3]) if len(r) > 3 else None)
                                            for r in rows]
    return out


def final_poses(paths: dict) -> dict:
    return {name: pts[-1][:2] for name, pts in paths.items() if pts}


def trajectory_stats(paths: dict) -> dict:
    """name -> (heading reversals, path length in m) of each robot's recorded trajectory (a sample
    every 0.2 s of sim time). A control loop that oscillates turns one way and then the other again
    and again: the reversals count the sign changes of the heading between samples (turns under
    0.02 rad per sample are not counted), so a run's count against the count of the same mission at
    --speed 1 shows oscillation that real time does not."""
    out = {}
    for name, pts in paths.items():
        if name == "ball" or len(pts) < 2:
            continue
        reversals, sign, length = 0, 0, 0.0
        for (x0, y0, a0), (x1, y1, a1) in zip(pts, pts[1:]):
            length += math.dist((x0, y0), (x1, y1))
            turn = math.remainder(a1 - a0, math.tau)
            if abs(turn) >= 0.02:
                s = 1 if turn > 0 else -1
                reversals += sign != 0 and s != sign
                sign = s
        out[name] = (reversals, length)
    return out


def hosting(mode: str, n: int) -> list[str]:
    return {"own": [], "robot": ["--processes", str(n)], "container": ["--container"]}[mode]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 20])
    ap.add_argument("--speed", type=float, default=0.0, help="0: unpaced (the default)")
    ap.add_argument("--modes", nargs="+", default=["own", "robot", "container"], choices=["own", "robot", "container"],
                    help="how the robots' nodes are hosted (default: all three)")
    ap.add_argument("--clock-hz", type=float, nargs="+", default=[None],
                    help="/clock rates to compare, interleaved (default: the bridge's own)")
    ap.add_argument("--per-process", action="store_true",
                    help="print each run's CPU per sim second of every process in the mission window")
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the reference runs at --speed 1 (the control loops at real time, hosted as the first "
                         "of --modes), against which final poses, heading reversals and path lengths are compared")
    args = ap.parse_args()
    rows = []
    print(f"load average before: {os.getloadavg()[0]:.1f} (2 cores here; other work may be running)")
    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        for n in args.robots:
            base = physics_rtf(n)
            rows.append((n, "-", "physics alone, RTF (baseline)", base, ""))
            if n == 4:
                project, mission = FOOTBALL, FOOTBALL / "mission.json"
            else:
                project, mission = team_project(Path(tmp) / f"team{n}", max(1, n // 4))
            reference = None
            if not args.no_reference:  # the control loops at real time: what stable looks like
                first = args.modes[0]  # hosted as the first mode compared
                reference = full_run(project, mission, Path(tmp) / f"build{n}-ref", 1.0, hosting(first, n))
                if reference["code"] != 0:
                    print(f"[{n} robots, {first} at --speed 1] tdl sim exited {reference['code']}: no comparison"
                          f"\n{reference['tail']}", file=sys.stderr)
                    reference = None
                else:
                    rows.append((n, first, "at --speed 1: mission, sim seconds", reference["mission_sim_s"], ""))
                    rows.append((n, first, "at --speed 1: heading reversals, sum",
                                 sum(v[0] for v in reference["stats"].values()), ""))
            for mode, hz in [(m, hz) for m in args.modes for hz in args.clock_hz]:
                load = os.getloadavg()[0]
                clock = ["--clock-hz", f"{hz:g}"] if hz else []
                r = full_run(project, mission, Path(tmp) / f"build{n}-{mode}", args.speed, hosting(mode, n) + clock)
                if hz:
                    mode = f"{mode}@{hz:g}"
                if r["code"] != 0:
                    print(f"[{n} robots, {mode}] tdl sim exited {r['code']}:\n{r['tail']}", file=sys.stderr)
                if args.per_process:
                    print(f"[{n} robots, {mode}] CPU ms per sim second in the mission window: "
                          + ", ".join(f"{label} {ms:.0f}" for ms, label in r["per_process"] if ms >= 0.5))
                target = 8.0 if n <= 4 else 3.0
                rows.append((n, mode, "mission RTF (submit to completion)", r["mission_rtf"], f">= {target:g}"))
                rows.append((n, mode, "whole run RTF (bridge, with start-up)", r["rtf"], ""))
                rows.append((n, mode, "mission RTF / physics alone", r["mission_rtf"] / base, ""))
                rows.append((n, mode, "mission, sim seconds", r["mission_sim_s"], ""))
                rows.append((n, mode, "CPU ms per sim second, all processes", r["cpu_ms_per_sim_s"], ""))
                rows.append((n, mode, "CPU ms per sim second, the bridge", r["bridge_ms_per_sim_s"], ""))
                rows.append((n, mode, "tdl sim, wall seconds (build to exit)", r["wall"], "<= 60" if n == 4 else ""))
                rows.append((n, mode, "load average at start (1 min)", load, ""))
                if r["code"] != 0:
                    continue
                if reference is not None and reference["final"] and r["final"]:
                    common = set(reference["final"]) & set(r["final"])
                    worst = max(math.dist(reference["final"][k], r["final"][k]) for k in common)
                    rows.append((n, mode, "final poses vs --speed 1, max (m)", worst, ""))
                if r["stats"]:
                    rows.append((n, mode, "heading reversals, sum over robots", sum(v[0] for v in r["stats"].values()), ""))
                if reference is not None and reference["stats"] and r["stats"]:
                    common = set(reference["stats"]) & set(r["stats"])
                    longer = max(r["stats"][k][1] - reference["stats"][k][1] for k in common)
                    rows.append((n, mode, "path longer than at --speed 1, max (m)", longer, ""))
    print(f"\n{'robots':>6}  {'hosting':<12} {'measure':<40} {'value':>9}  target")
    for n, mode, what, value, target in rows:
        print(f"{n:>6}  {mode:<12} {what:<40} {value:>9.2f}  {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
