"""A team of desk robots on real ROS 2 for the runtime's process tests: each robot started by its
own `tdl launch BUILD ROBOT`, missions sent with `tdl mission`, all as a user would run them.

The test process never imports rclpy: every ROS participant is a subprocess.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("generator_helpers_for_runtime",
                                               REPO / "tests" / "generator" / "generator_helpers.py")
helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(helpers)
rclpy_problem, shm_files, clean_shm = helpers.rclpy_problem, helpers.shm_files, helpers.clean_shm

TDL = [sys.executable, "-m", "tdl_cli.main"]
STARTED = re.compile(r"\[tdl launch\] started (\S+)/(\S+) \(pid (\d+)\)")


class Team:
    def __init__(self, build: Path, folder: Path, domain: int) -> None:
        self.build = build
        self.folder = folder
        self.log = folder / "desk.log"
        self.env = dict(os.environ)
        self.env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
                        TDL_DESK_LOG=str(self.log), PYTHONUNBUFFERED="1")
        self.env.pop("ROS_LOCALHOST_ONLY", None)
        self.env["PYTHONPATH"] = os.pathsep.join([str(REPO), self.env.get("PYTHONPATH", "")])
        self.launches: dict[str, subprocess.Popen] = {}
        self.outputs: dict[str, Path] = {}
        self.killed: set[str] = set()

    # ------------------------------------------------------------ robots
    def launch(self, *robots: str, params: tuple[str, ...] = (), host: list[str] | None = None) -> None:
        """Start each robot with its own `tdl launch`; `host` prefixes the command (e.g. `ip netns exec A`)."""
        for robot in robots:
            out = self.folder / f"launch-{robot}-{len(self.launches)}.log"
            self.outputs[robot] = out
            args = [*(host or []), *TDL, "launch", str(self.build), robot, "--no-build"]
            for p in params:
                args += ["-p", p]
            self.launches[robot] = subprocess.Popen(args, env=self.env, cwd=str(self.folder),
                                                    stdout=out.open("w"), stderr=subprocess.STDOUT)

    def output(self, robot: str) -> str:
        return self.outputs[robot].read_text(errors="replace")

    def pid(self, robot: str, timeout: float = 20.0) -> int:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for r, node, pid in STARTED.findall(self.output(robot)):
                if r == robot and node == "task_allocation":
                    return int(pid)
            time.sleep(0.05)
        raise AssertionError(f"{robot} did not start:\n{self.output(robot)}")

    def kill(self, robot: str) -> float:
        """SIGKILL the robot's task allocation process (a robot that dies); returns the time."""
        os.kill(self.pid(robot), signal.SIGKILL)
        self.killed.add(robot)
        return time.time()

    def wait_ready(self, *robots: str, leader: str | None = None, timeout: float = 30.0) -> dict:
        """Wait until every robot is idle on /tdl/robots (and `leader` leads)."""
        end = time.monotonic() + timeout
        status = {}
        while time.monotonic() < end:
            status = self.status()
            states = {r["robot"]: r for r in status.get("robots", ())}
            if all(states.get(r, {}).get("state") == "idle" and states[r]["heartbeat_age"] < 1.5 for r in robots) \
                    and (leader is None or status.get("leader") == leader):
                return status
            time.sleep(0.2)
        raise AssertionError(f"robots {robots} not ready: {json.dumps(status)[:2000]}\n" +
                             "\n".join(self.output(r)[-2000:] for r in robots if r in self.outputs))

    def start(self, first: str, *others: str, timeout: float = 30.0) -> dict:
        """Start `first`, wait until it leads, then the others; returns the status once all are
        idle under that leader. (Robots started together elect whichever listened longest first, so
        a test that needs to know the auctioneer starts it first.)"""
        self.launch(first)
        self.wait_ready(first, leader=first, timeout=timeout)
        self.launch(*others)
        return self.wait_ready(first, *others, leader=first, timeout=timeout)

    def stop(self) -> dict[str, int]:
        codes = {}
        for robot, p in self.launches.items():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for robot, p in self.launches.items():
            try:
                codes[robot] = p.wait(timeout=20)
            except subprocess.TimeoutExpired:  # never leave a robot behind
                for _, _, pid in STARTED.findall(self.output(robot)):
                    try:
                        os.killpg(int(pid), signal.SIGKILL)
                    except OSError:
                        pass
                p.kill()
                codes[robot] = p.wait()
        return codes

    def leftovers(self) -> list[int]:
        """Processes `tdl launch` started that are still alive (there must be none after stop)."""
        alive = []
        for robot in self.outputs:
            for _, _, pid in STARTED.findall(self.output(robot)):
                try:
                    os.kill(int(pid), 0)
                except ProcessLookupError:
                    continue
                except PermissionError:
                    pass
                # a zombie is gone for our purposes
                try:
                    with open(f"/proc/{pid}/stat") as f:
                        if f.read().split(") ", 1)[1].startswith("Z"):
                            continue
                except OSError:
                    continue
                alive.append(int(pid))
        return alive

    # ------------------------------------------------------------ missions
    def tdl(self, *args: str, timeout: float = 90.0, host: list[str] | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([*(host or []), *TDL, *args], env=self.env, cwd=str(self.folder), capture_output=True, text=True,
                              timeout=timeout)

    def status(self) -> dict:
        r = self.tdl("mission", "status", "--format", "json")  # its default listen outlasts DDS discovery
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    def submit(self, mission: dict, *flags: str, mission_id: str = "m1", timeout: float = 60.0,
               host: list[str] | None = None):
        path = self.folder / f"{mission_id}.json"
        path.write_text(json.dumps(mission))
        return self.tdl("mission", "submit", str(path), "--build", str(self.build), "--id", mission_id,
                        *flags, timeout=timeout + 30, host=host)

    def start_submit(self, mission: dict, mission_id: str, timeout: float = 60.0) -> subprocess.Popen:
        path = self.folder / f"{mission_id}.json"
        path.write_text(json.dumps(mission))
        return subprocess.Popen([*TDL, "mission", "submit", str(path), "--build", str(self.build), "--id", mission_id,
                                 "--wait", "--format", "json", "--timeout", str(timeout)], env=self.env,
                                cwd=str(self.folder), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def notes(self) -> list[tuple[float, str, str]]:
        """(time, robot, text) of every line the desk actions wrote."""
        if not self.log.exists():
            return []
        out = []
        for line in self.log.read_text().splitlines():
            t, robot, text = line.split(" ", 2)
            out.append((float(t), robot, text))
        return out

    def wait_note(self, text: str, timeout: float = 30.0) -> tuple[float, str, str]:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for n in self.notes():
                if n[2] == text:
                    return n
            time.sleep(0.05)
        raise AssertionError(f"no {text!r} in {self.notes()}")


class Hosts:
    """Two network hosts on this machine: network namespaces joined by a veth pair (the thesis's
    "testing on distributed machines"). Raises OSError saying why where that is not permitted."""

    def __init__(self, tag: str) -> None:
        self.names = [f"tdl{tag}a", f"tdl{tag}b"]
        self.addresses = ["10.213.7.1", "10.213.7.2"]
        self.made: list[str] = []
        try:
            self._make()
        except (OSError, subprocess.CalledProcessError) as e:
            self.close()
            why = getattr(e, "stderr", None) or str(e)
            raise OSError(f"cannot make network namespaces here: {str(why).strip()}") from None

    def _ip(self, *args: str, ns: str | None = None) -> None:
        cmd = (["ip", "netns", "exec", ns] if ns else []) + ["ip", *args]
        subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=10)

    def _make(self) -> None:
        a, b = self.names
        for ns in self.names:
            self._ip("netns", "add", ns)
            self.made.append(ns)
        self._ip("link", "add", f"{a}v", "type", "veth", "peer", "name", f"{b}v")
        self._ip("link", "set", f"{a}v", "netns", a)
        self._ip("link", "set", f"{b}v", "netns", b)
        for ns, addr in zip(self.names, self.addresses):
            dev = f"{ns}v"
            self._ip("addr", "add", f"{addr}/24", "dev", dev, ns=ns)
            self._ip("link", "set", dev, "up", "multicast", "on", ns=ns)
            self._ip("link", "set", "lo", "up", ns=ns)
            self._ip("route", "add", "224.0.0.0/4", "dev", dev, ns=ns)  # DDS discovery is multicast

    def prefix(self, i: int) -> list[str]:
        return ["ip", "netns", "exec", self.names[i]]

    def close(self) -> None:
        for ns in self.made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
        self.made = []
