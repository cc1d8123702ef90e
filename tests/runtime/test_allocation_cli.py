"""``tdl allocate`` end to end, as a subprocess (so it keeps working once mounted in the main CLI)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from runtime.allocation import CompositeTask, Instance, Robot, SubTask, instance_to_json

ROOT = Path(__file__).resolve().parents[2]

INSTANCE = Instance(
    robots=(
        Robot("a", 48.0, 11.0, frozenset({"move", "grip"})),
        Robot("b", 48.001, 11.0, frozenset({"move"})),
        Robot("c", 48.0, 11.002, frozenset({"grip"}), available=False),
    ),
    composite_tasks=(
        CompositeTask(
            "t1", "fetch", 48.0, 11.0005, (SubTask("carry", frozenset({"move"})), SubTask("hold", frozenset({"grip"})))
        ),
        CompositeTask("t2", "weld", 48.0, 11.0, (SubTask("w", frozenset({"weld"})),)),
    ),
)


def tdl_allocate(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "runtime.allocation.cli", *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )


@pytest.fixture
def instance_file(tmp_path: Path) -> Path:
    path = tmp_path / "instance.json"
    path.write_text(json.dumps(instance_to_json(INSTANCE)))
    return path


def test_default_output_is_the_documented_json(instance_file):
    done = tdl_allocate(str(instance_file))
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert set(out) == {
        "assignments",
        "unassigned",
        "served",
        "total_cost",
        "lower_bound",
        "served_upper_bound",
        "method",
        "seconds",
    }
    assert out["method"] == "default"
    assert out["served"] == 1
    teams = {(a["composite_task"], a["task"]): a["robot"] for a in out["assignments"]}
    assert teams == {("t1", "carry"): "b", ("t1", "hold"): "a"}  # a is nearer for carry, but only a can hold
    assert all(set(a) == {"composite_task", "task", "robot", "cost"} for a in out["assignments"])
    assert out["total_cost"] == pytest.approx(sum(a["cost"] for a in out["assignments"]))
    assert out["unassigned"] == [
        {
            "composite_task": "t2",
            "reason": "no_capable_robot",
            "detail": "no robot implements every action of sub-task 'w' (weld)",
        }
    ]
    assert out["lower_bound"] == pytest.approx(out["total_cost"])
    assert out["seconds"] >= 0


def test_thesis_method_falls_into_the_sequential_trap(instance_file):
    done = tdl_allocate(str(instance_file), "--method", "thesis", "--time-limit", "0.5")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert (out["method"], out["served"], out["lower_bound"]) == ("thesis", 0, None)
    assert [u["reason"] for u in out["unassigned"]] == ["robots_assigned_elsewhere", "no_capable_robot"]


def test_a_bad_instance_exits_2_with_a_precise_message(tmp_path: Path):
    data = instance_to_json(INSTANCE)
    data["robots"][1]["lat"] = float("nan")
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))  # json.dumps writes NaN, as a careless producer would
    done = tdl_allocate(str(path))
    assert done.returncode == 2
    assert done.stdout == ""
    assert "robots[1].lat: must be a finite number, got nan" in done.stderr


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"robots": [], "composite_tasks": [], "tasks": []}', "instance: unknown key 'tasks'"),
        ('{"robots": [}', "invalid JSON"),
    ],
)
def test_other_bad_inputs_exit_2(tmp_path: Path, content: str, message: str):
    path = tmp_path / "bad.json"
    path.write_text(content)
    done = tdl_allocate(str(path))
    assert done.returncode == 2 and message in done.stderr


def test_bad_options_and_missing_files_exit_2(instance_file, tmp_path: Path):
    done = tdl_allocate(str(instance_file), "--time-limit", "-1")
    assert done.returncode == 2 and "--time-limit" in done.stderr
    done = tdl_allocate(str(instance_file), "--method", "fastest")
    assert done.returncode == 2 and "--method" in done.stderr
    done = tdl_allocate(str(tmp_path / "missing.json"))
    assert done.returncode == 2 and "cannot read" in done.stderr


def test_add_arguments_and_run_mount_on_another_parser(instance_file, capsys):
    """How the main `tdl` CLI will use it: a subparser gets the options, `run` does the work."""
    import argparse

    from runtime.allocation import cli

    parser = argparse.ArgumentParser(prog="tdl")
    sub = parser.add_subparsers(dest="command")
    cli.add_arguments(sub.add_parser("allocate"))
    args = parser.parse_args(["allocate", str(instance_file), "--method", "optimal"])
    assert cli.run(args) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "optimal"
