"""`tdl launch BUILD [ROBOT...]`: start robots exactly as their generated launch descriptions say.

The ros-jazzy-* wheels ship no `ros2 launch`, so this reads each robot's installed
`share/<pkg>/launch/<robot>.launch.yaml` (the YAML launch description `tdl build` writes beside the
Python one, with the same nodes) and starts every node itself: own process, namespace, parameter
files, remappings and arguments. `colcon build` runs first when BUILD/ros2_ws/install is missing or
older than its sources. Output lines are prefixed with `[robot/node]`; Ctrl-C or SIGTERM stops
every process it started (SIGINT, then SIGTERM, then SIGKILL) and it exits when they are gone.
A node whose package or executable is not installed (the thesis's `gmapping`) is reported in one
line and skipped.

`--container` runs every robot's TDL nodes in one process, `--processes N` spreads the robots over
N such processes (`tdl_cli/container.py`), as ROS 2 component containers do for large teams: the
same executables' modules, parameter files, remappings and arguments, only hosted together, each
robot's nodes in the same container. Nodes that are not TDL Python executables (e.g. tf2_ros's
static_transform_publisher) still get their own processes. The default stays one process per
node, as on real robots.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

STOP_GRACE = 5.0  # seconds between SIGINT, SIGTERM and SIGKILL


class LaunchError(Exception):
    """A problem with the build or the command line: one line, exit status 2."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("build", metavar="BUILD", help="the output folder of `tdl build` (default layout: BUILD/ros2_ws)")
    p.add_argument("robots", metavar="ROBOT", nargs="*", help="robots to start (default: every robot of the build)")
    p.add_argument("--sim-time", action="store_true", help="run every node on simulated time (use_sim_time:=true)")
    p.add_argument("--param", "-p", action="append", default=[], metavar="NAME:=VALUE",
                   help="a parameter for every task_allocation node (repeatable), e.g. -p bid_window:=0.1")
    p.add_argument("--no-build", action="store_true", help="never run colcon build, even when the install is stale")
    p.add_argument("--container", action="store_true",
                   help="run every robot's TDL nodes in one process (a container), not one process per node")
    p.add_argument("--processes", type=int, default=0, metavar="N",
                   help="spread the robots' TDL nodes over N container processes (a robot's nodes stay together)")
    p.add_argument("--dry-run", action="store_true", help="print the processes as JSON and start nothing")


def ros_paths(install: Path) -> tuple[list[Path], list[Path]]:
    """(AMENT_PREFIX_PATH entries, PYTHONPATH entries) of a colcon install folder."""
    prefixes, pythonpath = [], []
    if install.is_dir():
        for d in sorted(install.iterdir()):
            if (d / "share" / d.name / "package.xml").exists():
                prefixes.append(d)
                pythonpath.extend(sorted(d.glob("lib/python3*/site-packages")))
    return prefixes, pythonpath


def process_env(install: Path, base: dict | None = None) -> dict:
    """The environment of a robot's processes: what `source install/setup.bash` would give, with
    the venv's ROS wheels (which set no AMENT_PREFIX_PATH) after the packages."""
    env = dict(os.environ if base is None else base)
    prefixes, pythonpath = ros_paths(install)
    venv = Path(sys.executable).parent.parent
    ament = [str(p) for p in prefixes] + [str(venv)] + [x for x in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if x]
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(dict.fromkeys(ament))
    pp = [str(p) for p in pythonpath] + [x for x in env.get("PYTHONPATH", "").split(os.pathsep) if x]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(pp))
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def _newest(path: Path) -> float:
    newest = 0.0
    for root, dirs, files in os.walk(path):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            try:
                newest = max(newest, os.stat(os.path.join(root, f)).st_mtime)
            except OSError:
                pass
    return newest


def stale_packages(ws: Path, packages: list[str]) -> list[str]:
    """Packages whose install is missing or older than their sources."""
    out = []
    for pkg in packages:
        marker = ws / "install" / pkg / "share" / pkg / "package.xml"
        if not marker.exists() or _newest(ws / "src" / pkg) > marker.stat().st_mtime:
            out.append(pkg)
    return out


def colcon_build(ws: Path, packages: list[str]) -> None:
    colcon = Path(sys.executable).with_name("colcon")
    exe = str(colcon) if colcon.exists() else "colcon"
    cmd = [exe, "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
           "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
           "--event-handlers", "console_direct-", "summary-", "--packages-select", *packages]
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    print(f"tdl launch: colcon build {' '.join(packages)}", file=sys.stderr, flush=True)
    try:
        r = subprocess.run(cmd, cwd=str(ws), env=env, capture_output=True, text=True, timeout=900)
    except FileNotFoundError:
        raise LaunchError("colcon is not installed (pip install colcon-common-extensions)") from None
    if r.returncode != 0:
        raise LaunchError(f"colcon build failed:\n{(r.stdout + r.stderr)[-3000:]}")
    for pkg in packages:  # colcon keeps the mtimes of unchanged files: mark the install as fresh
        marker = ws / "install" / pkg / "share" / pkg / "package.xml"
        if marker.exists():
            os.utime(marker)


_SUBST = re.compile(r"\$\((find-pkg-share|find-pkg-prefix)\s+([A-Za-z0-9_]+)\)")


def _find_prefix(package: str, env: dict) -> Path | None:
    for prefix in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package).exists():
            return Path(prefix)
    return None


def _substitute(text: str, env: dict) -> str:
    def one(m: re.Match) -> str:
        prefix = _find_prefix(m.group(2), env)
        if prefix is None:
            raise LaunchError(f"package {m.group(2)!r} is not installed")
        return str(prefix / "share" / m.group(2)) if m.group(1) == "find-pkg-share" else str(prefix)

    return _SUBST.sub(one, text)


def _executable(package: str, executable: str, env: dict) -> Path | None:
    prefix = _find_prefix(package, env)
    if prefix is None:
        return None
    exe = prefix / "lib" / package / executable
    return exe if exe.is_file() and os.access(exe, os.X_OK) else None


def plan(build: Path, robots: list[str], sim_time: bool, params: list[str], env: dict) -> tuple[list[dict], list[str]]:
    """The processes the launch descriptions declare: (processes, skipped-node messages)."""
    import shlex

    import yaml

    manifest = _manifest(build)
    by_name = {r["name"]: r for r in manifest["robots"]}
    unknown = [r for r in robots if r not in by_name]
    if unknown:
        raise LaunchError(f"no robot {unknown[0]!r} in {build} (robots: {', '.join(sorted(by_name))})")
    chosen = [by_name[r] for r in (robots or sorted(by_name))]
    install = build / manifest.get("workspace", "ros2_ws") / "install"
    procs, skipped = [], []
    for r in chosen:
        pkg = r["package"]
        launch_yaml = next((Path(p).name for p in r.get("launch", ()) if p.endswith(".launch.yaml")), None)
        path = install / pkg / "share" / pkg / "launch" / (launch_yaml or f"{r['name']}.launch.yaml")
        try:
            desc = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as e:
            raise LaunchError(f"cannot read the launch description of {r['name']}: {e}") from None
        for entry in (desc or {}).get("launch") or ():
            n = entry.get("node") if isinstance(entry, dict) else None
            if not isinstance(n, dict):
                continue
            exe = _executable(n["pkg"], n["exec"], env)
            if exe is None:
                skipped.append(f"{r['name']}: skipping node {n.get('name') or n['exec']}: executable {n['exec']!r} "
                               f"of package {n['pkg']!r} is not installed")
                continue
            cmd = [str(exe), *shlex.split(str(n.get("args") or ""))]
            ros = ["--ros-args"]
            if n.get("name"):
                ros += ["-r", f"__node:={n['name']}"]
            ns = n.get("namespace")
            if ns:
                ros += ["-r", f"__ns:=/{str(ns).lstrip('/')}"]
            for p in n.get("param") or ():
                if isinstance(p, dict) and "from" in p:
                    ros += ["--params-file", _substitute(str(p["from"]), env)]
            for m in n.get("remap") or ():
                ros += ["-r", f"{m['from']}:={m['to']}"]
            if sim_time:
                ros += ["-p", "use_sim_time:=true"]
            if n["exec"] == "task_allocation":
                for p in params:
                    ros += ["-p", p]
            procs.append({"robot": r["name"], "node": n.get("name") or n["exec"], "cmd": cmd + ros,
                          "pkg": n["pkg"], "exec": n["exec"], "ros_args": ros[1:], "args": cmd[1:]})
    return procs, skipped


def entry_module(package: str, executable: str, env: dict) -> str | None:
    """The Python module of a TDL package's executable that a container can load (its console
    script's module, when that module has `component(node)`), else None."""
    import importlib.metadata

    prefix = _find_prefix(package, env)
    if prefix is None:
        return None
    sites = [str(p) for p in prefix.glob("lib/python3*/site-packages")]
    for dist in importlib.metadata.distributions(path=sites):
        for ep in dist.entry_points:
            if ep.group == "console_scripts" and ep.name == executable:
                for site in sites:
                    f = Path(site, *ep.module.split(".")).with_suffix(".py")
                    try:
                        if "\ndef component(" in f.read_text(encoding="utf-8"):
                            return ep.module
                    except OSError:
                        continue
    return None


def containers(procs: list[dict], count: int, env: dict) -> list[dict]:
    """The planned processes with every loadable node moved into `count` container processes
    (robots dealt out in order, a robot's nodes together); the rest keep their own processes."""
    robots = list(dict.fromkeys(p["robot"] for p in procs))
    count = max(1, min(count, len(robots)))
    groups: list[list[dict]] = [[] for _ in range(count)]
    out = []
    for p in procs:
        module = entry_module(p["pkg"], p["exec"], env) if not p["args"] else None
        if module is None:
            out.append(p)
            continue
        groups[robots.index(p["robot"]) % count].append(
            {"robot": p["robot"], "node": p["node"], "pkg": p["pkg"], "exec": p["exec"], "module": module,
             "ros_args": p["ros_args"]})
    for i, g in enumerate(groups, 1):
        if g:
            out.append({"robot": f"container{i}", "node": "+".join(dict.fromkeys(e["robot"] for e in g)),
                        "cmd": [sys.executable, "-m", "tdl_cli.container", json.dumps(g)], "loads": g})
    return out


def _manifest(build: Path) -> dict:
    path = build / "tdl-build.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError:
        raise LaunchError(f"{path} not found: run `tdl build PROJECT -o {build}` first") from None
    except ValueError as e:
        raise LaunchError(f"{path}: not a tdl build manifest ({e})") from None


class Launcher:
    """Starts the planned processes, prefixes their output, and stops them all."""

    def __init__(self, procs: list[dict], env: dict, out=None) -> None:
        self.planned = procs
        self.env = env
        self.out = out or sys.stdout
        self.children: list[tuple[dict, subprocess.Popen]] = []
        self.threads: list[threading.Thread] = []
        self.write_lock = threading.Lock()
        self.stopping = threading.Event()

    def _say(self, line: str) -> None:
        with self.write_lock:
            self.out.write(line if line.endswith("\n") else line + "\n")
            self.out.flush()

    def start(self) -> None:
        for p in self.planned:
            child = subprocess.Popen(p["cmd"], env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True, text=True, bufsize=1,
                                     errors="replace")
            self.children.append((p, child))
            if "loads" in p:
                self._say(f"[tdl launch] started {p['robot']} (pid {child.pid}): "
                          + ", ".join(f"{e['robot']}/{e['node']}" for e in p["loads"]))
            else:
                self._say(f"[tdl launch] started {p['robot']}/{p['node']} (pid {child.pid})")
            t = threading.Thread(target=self._pump, args=(p, child), daemon=True)
            t.start()
            self.threads.append(t)

    def _pump(self, p: dict, child: subprocess.Popen) -> None:
        prefix = f"[{p['robot']}] " if "loads" in p else f"[{p['robot']}/{p['node']}] "
        for line in child.stdout:
            self._say(prefix + line.rstrip("\n"))
        code = child.wait()
        if not self.stopping.is_set():
            what = p['robot'] if "loads" in p else f"{p['robot']}/{p['node']}"
            self._say(f"[tdl launch] {what} (pid {child.pid}) exited with status {code}")

    def wait(self) -> int:
        while any(c.poll() is None for _, c in self.children) and not self.stopping.is_set():
            time.sleep(0.1)
        return self.stop()

    def stop(self) -> int:
        self.stopping.set()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [c for _, c in self.children if c.poll() is None]
            if not alive:
                break
            for c in alive:
                try:
                    os.killpg(c.pid, sig)
                except (ProcessLookupError, PermissionError):
                    pass
            deadline = time.monotonic() + STOP_GRACE
            while time.monotonic() < deadline and any(c.poll() is None for c in alive):
                time.sleep(0.05)
        for t in self.threads:
            t.join(timeout=1.0)
        bad = [(p, c) for p, c in self.children if c.returncode not in (0, None, -signal.SIGINT, -signal.SIGTERM)]
        for p, c in bad:  # say which process made the exit status 1, and how it ended
            what = p['robot'] if "loads" in p else f"{p['robot']}/{p['node']}"
            how = f"signal {-c.returncode}" if c.returncode < 0 else f"status {c.returncode}"
            self._say(f"[tdl launch] {what} (pid {c.pid}) ended with {how} when stopped")
        return 1 if bad else 0


def run(args) -> int:
    build = Path(args.build).resolve()
    try:
        manifest = _manifest(build)
        ws = build / manifest.get("workspace", "ros2_ws")
        names = args.robots or [r["name"] for r in manifest["robots"]]
        packages = [r["package"] for r in manifest["robots"] if r["name"] in names]
        stale = stale_packages(ws, packages)
        if stale and not args.no_build:
            colcon_build(ws, stale)
        elif stale:
            raise LaunchError(f"not installed or older than its sources: {', '.join(stale)} "
                              f"(run without --no-build, or colcon build in {ws})")
        env = process_env(ws / "install")
        procs, skipped = plan(build, args.robots, args.sim_time, args.param, env)
        if args.processes < 0:
            raise LaunchError("--processes must be at least 1")
        if args.container or args.processes:
            procs = containers(procs, args.processes or 1, env)
    except LaunchError as e:
        print(f"tdl launch: {e}", file=sys.stderr)
        return 2
    for s in skipped:
        print(f"tdl launch: {s}", file=sys.stderr, flush=True)
    if args.dry_run:
        print(json.dumps({"processes": procs, "skipped": skipped}, indent=2))
        return 0
    if not procs:
        print("tdl launch: nothing to start", file=sys.stderr)
        return 2
    launcher = Launcher(procs, env)
    stop = lambda *_: launcher.stopping.set()  # noqa: E731
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    launcher.start()
    return launcher.wait()
