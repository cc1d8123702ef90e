"""The project file (tdl.toml / [tool.tdl]): one definition of the workspace for tdl check, tdl build
and the language server."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tdl_core import load_workspace
from tdl_core.project import find_project, load_project, workspace_files

REPO = Path(__file__).resolve().parents[2]

ROBOT = "robot r:\n    simpleAction go():\n        pass\n"
TASK = "compositeTask C():\n    task t():\n        go():\n"


def _tree(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")


def _names(paths, root) -> list[str]:
    return sorted(Path(p).resolve().relative_to(root.resolve()).as_posix() for p in paths)


def test_defaults_skip_hidden_and_build_folders(tmp_path):
    _tree(tmp_path, {"a.tdl": ROBOT, "sub/b.tdl": TASK, ".git/x.tdl": "x", "build/y.tdl": "y",
                     "install/z.tdl": "z", "log/l.tdl": "l", "node_modules/m/n.tdl": "n", "sub/.hidden/h.tdl": "h"})
    files, project = workspace_files(tmp_path)
    assert project.file is None
    assert _names(files, tmp_path) == ["a.tdl", "sub/b.tdl"]


def test_tdl_toml_sources_and_excludes(tmp_path):
    _tree(tmp_path, {"tdl.toml": 'sources = ["robots", "missions"]\nexclude = ["old", "missions/**/draft_*.tdl"]\n',
                     "robots/a.tdl": ROBOT, "robots/old/a.tdl": ROBOT, "missions/m.tdl": TASK,
                     "missions/x/draft_1.tdl": TASK, "elsewhere/e.tdl": TASK})
    files, project = workspace_files(tmp_path)
    assert project.file == tmp_path / "tdl.toml" and project.problems == ()
    assert _names(files, tmp_path) == ["missions/m.tdl", "robots/a.tdl"]
    # a subfolder of the project is searched with the project's rules too
    assert _names(workspace_files(tmp_path / "robots")[0], tmp_path) == ["robots/a.tdl"]
    # a folder the project excludes, named on purpose, is searched (defaults only)
    assert _names(workspace_files(tmp_path / "elsewhere")[0], tmp_path) == ["elsewhere/e.tdl"]


def test_pyproject_tool_table(tmp_path):
    _tree(tmp_path, {"pyproject.toml": '[project]\nname = "x"\n[tool.tdl]\nexclude = ["fixtures"]\n',
                     "a.tdl": ROBOT, "fixtures/bad.tdl": "robot", "deep/fixtures/bad.tdl": "robot"})
    project = find_project(tmp_path / "a.tdl")
    assert project.file == tmp_path / "pyproject.toml" and project.exclude == ("fixtures",)
    assert _names(project.files(), tmp_path) == ["a.tdl"]


def test_pyproject_without_table_is_not_a_project_file(tmp_path):
    _tree(tmp_path, {"pyproject.toml": '[project]\nname = "x"\n', "a.tdl": ROBOT})
    assert find_project(tmp_path).file is None


def test_bad_project_file_is_reported_not_raised(tmp_path):
    _tree(tmp_path, {"tdl.toml": 'sources = 3\nexcluded = ["x"]\n', "a.tdl": ROBOT})
    project = load_project(tmp_path / "tdl.toml")
    assert any("'sources' must be a list" in p for p in project.problems)
    assert any("unknown key 'excluded'" in p for p in project.problems)
    _tree(tmp_path, {"tdl.toml": 'sources = [\n'})
    assert any("not valid TOML" in p for p in load_project(tmp_path / "tdl.toml").problems)


def test_repository_root_excludes_its_fixtures():
    """`tdl check .` at the repository root checks the examples, not the broken test fixtures."""
    files, project = workspace_files(REPO)
    assert project.file == REPO / "tdl.toml"
    names = _names(files, REPO)
    assert names and all(n.startswith("examples/") for n in names), names
    ws, errors = load_workspace([str(REPO)])
    assert errors == [] and not [d for d in ws.all_diagnostics() if d.is_error]
    # and a fixture folder named on purpose is still checked
    ws, errors = load_workspace([str(REPO / "tests" / "core" / "data" / "checks")])
    assert len(ws.files) > 5


def test_check_dot_at_the_root_is_clean():
    r = subprocess.run([sys.executable, "-m", "tdl_cli.main", "check", "."], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
    assert " 0 error(s)" in r.stdout


def test_task_file_alone_gets_one_note(tmp_path):
    _tree(tmp_path, {"tasks.tdl": "compositeTask C():\n    task t():\n        go():\n        come(args=(1)):\n"
                                  "        go(id=\"a\", after(\"b\")):\n"})
    ws, _ = load_workspace([str(tmp_path / "tasks.tdl")])
    diags = ws.all_diagnostics()
    assert sorted(d.code for d in diags) == ["TDL104", "TDL111"]
    assert "3 reference(s)" in next(d for d in diags if d.code == "TDL111").message


def test_without_a_path_the_commands_take_the_whole_project(tmp_path):
    """`tdl check` (and build, format) in a subfolder of a project: the project, as the editor sees it."""
    _tree(tmp_path, {"tdl.toml": 'exclude = ["fixtures"]\n', "robots/r.tdl": ROBOT, "tasks.tdl": TASK,
                     "fixtures/bad.tdl": "robot\n"})
    r = subprocess.run([sys.executable, "-m", "tdl_cli.main", "check"], cwd=tmp_path / "robots", capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout
    assert "2 file(s) checked: 0 error(s)" in r.stdout
    r = subprocess.run([sys.executable, "-m", "tdl_cli.main", "format", "--check"], cwd=tmp_path / "robots",
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "2 already formatted" in r.stderr
    # outside any project: the current folder
    other = tmp_path.parent / (tmp_path.name + "_plain")
    _tree(other, {"a.tdl": ROBOT})
    r = subprocess.run([sys.executable, "-m", "tdl_cli.main", "check"], cwd=other, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and "1 file(s) checked" in r.stdout
