"""Helpers of the generator tests (a module of its own name: the tests folders are not packages)."""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
FIXTURES = HERE / "fixtures"
GOLDEN = HERE / "golden"
EXAMPLES = REPO / "examples"
FOOTBALL = EXAMPLES / "football"
THESIS = REPO.parent / "shared" / "compat" / "original-tdl"


@functools.lru_cache(maxsize=None)
def rclpy_problem() -> str | None:
    """Why rclpy cannot be used here (None if it can). Checked in a subprocess: importing the ROS
    wheels in the test process itself is left to the processes the tests start."""
    try:
        r = subprocess.run([sys.executable, "-c", "import rclpy, std_msgs.msg, nav_msgs.msg, geometry_msgs.msg"],
                           capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"cannot run {sys.executable}: {e}"
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["?"])[-1]
        return f"rclpy cannot be imported ({last}); install the ros extra: pip install -e '.[ros]'"
    return None


def colcon_executable() -> str | None:
    beside = Path(sys.executable).with_name("colcon")
    if beside.exists():
        return str(beside)
    return shutil.which("colcon")


def run_build(paths, out, *args, check=True):
    """Run `tdl build` in a subprocess, as a user would."""
    cmd = [sys.executable, "-m", "tdl_cli.main", "build", *map(str, paths), "-o", str(out), *args]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=str(REPO), timeout=120)
    if check and r.returncode != 0:
        raise AssertionError(f"tdl build failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def colcon_build(ws: Path, timeout: float = 240) -> Path:
    """`colcon build` the workspace `ws`; returns its install folder."""
    colcon = colcon_executable()
    if colcon is None:
        pytest.skip("colcon is not installed: pip install colcon-common-extensions (the test extra)")
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    r = subprocess.run([colcon, "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
                        "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
                        "--event-handlers", "console_direct-", "summary+"],
                       cwd=str(ws), capture_output=True, text=True, env=env, timeout=timeout)
    assert r.returncode == 0, f"colcon build failed:\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return ws / "install"


def shm_files() -> set[str]:
    try:
        return {f for f in os.listdir("/dev/shm") if "fastrtps" in f}
    except OSError:
        return set()


def mapped_shm() -> set[str]:
    """Names of /dev/shm files some live process has mapped (those are not ours to remove)."""
    names = set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps", encoding="utf-8", errors="replace") as f:
                for line in f:
                    i = line.find("/dev/shm/")
                    if i != -1:
                        names.add(line[i + 9:].split()[0])
        except OSError:
            continue
    return names


def clean_shm(before: set[str]) -> None:
    new = shm_files() - before
    if not new:
        return
    in_use = mapped_shm()
    for name in new:
        base = name[4:] if name.startswith("sem.") else name
        if name in in_use or base in in_use or base.removesuffix("_el") in in_use:
            continue
        try:
            os.unlink(f"/dev/shm/{name}")
        except OSError:
            pass


def sourced(install: Path, argv: list[str]) -> list[str]:
    """The command that runs `argv` as a user would: after `source install/setup.bash`."""
    return ["bash", "-c", f'source "{install}/setup.bash" && exec "$@"', "bash", *argv]


def ros_process_env(env: dict) -> dict:
    """AMENT_PREFIX_PATH starts at the venv (the ROS wheels set none); setup.bash prepends the packages."""
    env = dict(env)
    env["AMENT_PREFIX_PATH"] = str(Path(sys.executable).parent.parent)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env
