"""Compatibility: the thesis's own .tdl files (../shared/compat/original-tdl) parse with zero errors,
and the workspace made of them reports zero errors."""

from __future__ import annotations

import pytest

from tdl_core import Severity, Workspace, load_workspace, parse_document
from tdl_core.checks import check_document


def test_every_original_file_parses_without_errors(compat_dir):
    files = sorted(compat_dir.glob("*.tdl"))
    assert len(files) >= 7, files
    for path in files:
        text = path.read_text(encoding="utf-8")
        doc = parse_document(str(path), text)
        assert list(doc.diagnostics) == [], path.name
        assert check_document(doc) == [], path.name
        assert doc.robots or doc.composite_tasks, f"{path.name} parsed to nothing"


def test_original_files_reach_the_model(compat_dir):
    ws, errors = load_workspace([str(compat_dir)])
    assert errors == []
    robots = {r.name: r for r in ws.robots()}
    assert set(robots) == {"pc", "pioneer3at", "rover", "turtlebot", "youbot", "youbot_2"}
    assert [c.name for c in ws.composite_tasks()] == ["Play_Ball", "Entertain_Humans"]
    youbot = robots["youbot"]
    assert [a.signature for a in youbot.simple_actions][:2] == ["goTo(lat, lng)", "jumpToGoal()"]
    assert {n.name for n in youbot.ros_nodes} == {"odometry_source", "base_controller", "tf", "gmapping",
                                                   "move_base"}
    move_base = next(n for n in youbot.ros_nodes if n.name == "move_base")
    assert move_base.parameters is not None and "local_costmap" in move_base.parameters.dedented
    play = ws.composite_tasks()[0]
    assert [(t.name, [a.name for a in t.actions]) for t in play.tasks] == [
        ("defend_goal", ["goTo", "jumpToGoal"]), ("shot_ball", ["goTo", "jumpToBall", "kickBall"])]


def test_the_workspace_of_original_files_has_no_errors(compat_dir):
    ws = Workspace()
    for path in sorted(compat_dir.glob("*.tdl")):
        ws.set_document(path.name, path.read_text(encoding="utf-8"))
    diags = ws.all_diagnostics()
    assert [d for d in diags if d.severity is Severity.ERROR] == []
    assert [d for d in diags if d.severity is Severity.WARNING] == []
    # Only hints remain: simple actions that no task of the thesis uses.
    assert {d.code for d in diags} <= {"TDL301"}


@pytest.mark.parametrize("name", ["youbot.tdl", "tasks.tdl", "rover.tdl"])
def test_a_copy_with_one_error_is_not_clean(compat_dir, name):
    """The compatibility check can fail: the same files with one planted error are not clean."""
    text = (compat_dir / name).read_text(encoding="utf-8")
    broken = text.replace("):", ")", 1)
    assert broken != text
    doc = parse_document(name, broken)
    assert [d.code for d in doc.diagnostics] == ["TDL001"]
