"""The command line on hostile input: one message and a clean exit status, never a traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from runtime.allocation.instance import InstanceError, loads, parse_instance

REPO = Path(__file__).resolve().parents[2]
GOOD = {"robots": [{"name": "a", "lat": 1, "lng": 2, "actions": ["go"], "available": False}],
        "composite_tasks": [{"id": "c", "name": "C", "lat": 0, "lng": 0, "tasks": [{"name": "t", "actions": ["go"]}]}]}


def run(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    r = subprocess.run([sys.executable, "-m", "tdl_cli.main", *args], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=120)
    if "-v" not in args:
        assert "Traceback" not in r.stderr + r.stdout, r.stderr
    return r


@pytest.mark.parametrize("text, message", [
    ("[" * 1500 + "]" * 1500, "nested more than 64 levels deep"),
    (json.dumps(GOOD).replace('"lat": 1', '"lat": 1' + "0" * 309), "robots[0].lat: must be between -90 and 90, "
                                                                   "got an integer of 310 digits"),
    (json.dumps(GOOD).replace('"lat": 1', '"lat": 1' + "0" * 4300), "robots[0].lat: must be between -90 and 90, "
                                                                    "got a number of 4301 digits"),
    (json.dumps(GOOD).replace('"available": false', '"available": false, "available": true'),
     "robots[0]: key 'available' appears more than once"),
    (json.dumps(GOOD).replace('"name": "a"', '"name": ' + "7" * 5000), "robots[0].name: must be a string, got a number "
                                                                      "of 5000 digits"),
])
def test_allocate_rejects_hostile_instances_with_one_message(tmp_path, text, message):
    path = tmp_path / "i.json"
    path.write_text(text)
    r = run("allocate", str(path))
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_strict_loads_reports_duplicates_where_they_are():
    data = loads('{"robots": [], "composite_tasks": [], "robots": []}')
    with pytest.raises(InstanceError, match="instance: key 'robots' appears more than once"):
        parse_instance(data)
    assert parse_instance(loads(json.dumps(GOOD))).robots[0].available is False
    with pytest.raises(json.JSONDecodeError) as e:
        loads('{"a": ' + "[" * 100 + "]" * 100 + "}")
    assert (e.value.lineno, e.value.colno) == (1, 70)
    assert loads('"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[["') .startswith("[")


def test_an_internal_error_exits_3_with_one_line_and_the_traceback_only_with_v(tmp_path, monkeypatch):
    # A crash planted in the checks through sitecustomize (a fresh interpreter imports it first).
    (tmp_path / "sitecustomize.py").write_text(
        "import tdl_core.checks as c\n"
        "def boom(doc):\n    raise KeyError('planted')\n"
        "c.check_document = boom\n")
    (tmp_path / "a.tdl").write_text("robot r:\n    simpleAction go():\n        pass\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{REPO}")
    cmd = [sys.executable, "-m", "tdl_cli.main", "check", str(tmp_path / "a.tdl")]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 3
    assert r.stderr.strip().splitlines() == ["tdl check: internal error: KeyError: 'planted' "
                                             "(run with -v for the traceback)"]
    r = subprocess.run(cmd + ["-v"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 3 and "Traceback" in r.stderr and "raise KeyError('planted')" in r.stderr


def test_check_accepts_what_build_can_write_and_build_writes_it(tmp_path):
    name = "r" * 243
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "a.tdl").write_text(f"robot {name}:\n    simpleAction go():\n        pass\n")
    assert run("check", str(tmp_path / "p")).returncode == 0
    r = run("build", str(tmp_path / "p"), "-o", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "ros2_ws" / "src" / f"{name}_tdl" / "launch" / f"{name}.launch.yaml").is_file()
    (tmp_path / "p" / "a.tdl").write_text(f"robot {name}r:\n    simpleAction go():\n        pass\n")
    r = run("check", str(tmp_path / "p"))
    assert r.returncode == 1 and "[TDL401]" in r.stdout
    r = run("build", str(tmp_path / "p"), "-o", str(tmp_path / "out2"))
    assert r.returncode == 1 and "[TDL401]" in r.stdout and not (tmp_path / "out2").exists()


def test_allocate_says_up_front_when_the_time_limit_cannot_be_met(tmp_path):
    from runtime.allocation import allocate
    from runtime.allocation.allocator import TooLarge
    from runtime.allocation.random_instances import random_instance

    robots, tasks = random_instance(1, 2000, 200)  # 2000 x 600 = 1.2M pairs
    with pytest.raises(TooLarge, match=r"2000 robots x 600 sub-tasks = 1,200,000 .* at least 1 s"):
        allocate(robots, tasks, time_limit=0.05)
    assert allocate(robots, tasks, time_limit=1.0).served > 0
    assert allocate(robots, tasks, method="thesis").served > 0  # no time limit: never refused
