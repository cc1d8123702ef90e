"""`tdl new robot|project`, `tdl --version`, option help and misspelt options."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from tdl_cli.main import SUBCOMMANDS, build_parser
from tdl_core import load_workspace
from tdl_core.format import format_text

TDL = [sys.executable, "-m", "tdl_cli.main"]


def tdl(*args, cwd=None):
    return subprocess.run(TDL + list(args), capture_output=True, text=True, timeout=120, cwd=cwd)


def test_new_project_checks_builds_and_is_formatted(tmp_path):
    root = tmp_path / "proj"
    r = tdl("new", "project", str(root), "--robot", "scout")
    assert r.returncode == 0, r.stderr
    names = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
    assert names == ["README.md", "mission.yaml", "robots/scout.tdl", "tasks.tdl", "tdl.toml"]
    ws, errors = load_workspace([str(root)])
    assert errors == [] and ws.all_diagnostics() == []  # no error, warning or note
    robot = ws.robots()[0]
    assert robot.name == "scout" and [t.name for t in robot.published_data] == ["lat", "lng"]
    assert "cmd_vel" in robot.setup.text and len(robot.simple_actions) == 1
    for f in root.rglob("*.tdl"):
        assert format_text(f.read_text(encoding="utf-8")).changed is False
    # another robot into the project; never overwritten
    assert tdl("new", "robot", "rover", "-o", str(root / "robots")).returncode == 0
    again = tdl("new", "robot", "rover", "-o", str(root / "robots"))
    assert again.returncode == 2 and "not overwritten" in again.stderr
    assert tdl("new", "project", str(root)).returncode == 2  # not an empty folder
    assert tdl("new", "robot", "9lives").returncode == 2
    ws, errors = load_workspace([str(root)])
    assert len(ws.robots()) == 2 and not [d for d in ws.all_diagnostics() if d.is_error]


def test_new_project_mission_file_names_its_task(tmp_path):
    yaml = pytest.importorskip("yaml")
    root = tmp_path / "p"
    assert tdl("new", "project", str(root)).returncode == 0
    mission = yaml.safe_load((root / "mission.yaml").read_text(encoding="utf-8"))
    ws, _ = load_workspace([str(root)])
    assert [c["name"] for c in mission["composite_tasks"]] == [c.name for c in ws.composite_tasks()]
    assert set(mission["composite_tasks"][0]) == {"name", "lat", "lng"}


def test_version():
    r = tdl("--version")
    assert r.returncode == 0 and r.stdout.startswith("tdl ")


def test_a_misspelt_option_gets_the_subcommands_usage_and_a_suggestion(tmp_path):
    r = tdl("check", "--formt", "json", str(tmp_path))
    assert r.returncode == 2
    assert r.stderr.startswith("usage: tdl check")
    assert "did you mean --format?" in r.stderr


@pytest.mark.parametrize("command", ["check", "build", "format", "new", "allocate"])
def test_every_option_has_help(command):
    parser = build_parser(command)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    parsers = [sub] + [p for a in sub._actions if isinstance(a, argparse._SubParsersAction) for p in a.choices.values()]
    for p in parsers:
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                continue
            assert action.help, f"tdl {command}: {action.option_strings or action.dest} has no help"


def test_subcommands_are_listed():
    assert {"format", "new"} <= set(SUBCOMMANDS)
