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
    # nothing was assigned, so "its robots went elsewhere" would be false: the pick itself is why
    assert [u["reason"] for u in out["unassigned"]] == ["sequential_pick", "no_capable_robot"]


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


def test_output_into_a_closed_pipe_exits_quietly(tmp_path):
    """`python -m runtime.allocation.cli … | head -c 1`: exit 0, nothing on stderr (the output is
    larger than a pipe's buffer, so the writer does meet the closed pipe)."""
    import shlex

    many = Instance(robots=INSTANCE.robots, composite_tasks=tuple(
        CompositeTask(f"w{i}", "weld", 48.0, 11.0, (SubTask("w", frozenset({"weld"})),)) for i in range(1500)))
    path = tmp_path / "many.json"
    path.write_text(json.dumps(instance_to_json(many)))
    for cmd in ([sys.executable, "-m", "runtime.allocation.cli"], [sys.executable, "-m", "tdl_cli.main", "allocate"]):
        line = " ".join(map(shlex.quote, cmd + [str(path)])) + " | head -c 1 >/dev/null; echo ${PIPESTATUS[0]}"
        done = subprocess.run(["bash", "-c", line], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert done.stderr == "", done.stderr
        assert done.stdout.strip() == "0", cmd


def test_thesis_reports_its_sequential_pick_as_the_reason():
    """Nothing else was assigned, so 'its robots went elsewhere' would be false: the thesis's own
    sub-task-by-sub-task pick is why (robot a, best for 'carry', was the only one for 'hold')."""
    from runtime.allocation import allocate

    robots = (Robot("a", 48.0, 11.0, frozenset({"move", "grip"})), Robot("b", 48.01, 11.0, frozenset({"move"})))
    tasks = (CompositeTask("t1", "fetch", 48.0, 11.0, (SubTask("carry", frozenset({"move"})),
                                                     SubTask("hold", frozenset({"grip"})))),)
    thesis = allocate(robots, tasks, method="thesis")
    assert thesis.served == 0
    [u] = thesis.unassigned
    assert u.reason.value == "sequential_pick"
    assert "'hold'" in u.detail and "'a' (given to sub-task 'carry')" in u.detail
    assert allocate(robots, tasks).served == 1  # the exact method serves it
    # when the robots really went to another composite task, that is what is said
    two = tasks + (CompositeTask("t0", "grab", 48.0, 11.0, (SubTask("g", frozenset({"grip"})),)),)
    thesis = allocate(robots, two[::-1], method="thesis")
    assert [u.reason.value for u in thesis.unassigned] == ["robots_assigned_elsewhere"]
