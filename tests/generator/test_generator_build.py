"""`tdl build` end to end, without ROS: refusal, idempotency, --clean, summaries, and what a ROS 2 user
finds in the packages (package.xml, setup.py/cfg, launch files, parameter files, the bundle)."""

from __future__ import annotations

import ast
import importlib
import json
import os
import shutil
import sys
import types
from pathlib import Path

import pytest
import yaml

from generator import build
from generator_helpers import FIXTURES, FOOTBALL, run_build

MINI = FIXTURES / "mini"
runtime_files = importlib.import_module("generator.build").runtime_files


def packages(out: Path) -> list[Path]:
    return sorted(p for p in (out / "ros2_ws" / "src").iterdir() if p.is_dir())


# ------------------------------------------------------------------------ the command

def test_refuses_to_build_on_errors_and_prints_them_as_check_does(tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(MINI, bad)
    (bad / "beta.tdl").write_text((bad / "beta.tdl").read_text().replace("return True", "return (True"))
    r = run_build([bad], tmp_path / "out", check=False)
    assert r.returncode == 1
    assert "beta.tdl:9:" in r.stdout and "error: Python:" in r.stdout and "[TDL201]" in r.stdout
    assert "3 file(s) checked: 1 error(s)" in r.stdout
    assert "not built" in r.stderr
    assert not (tmp_path / "out").exists()


def test_generator_errors_point_into_the_tdl_file(tmp_path):
    (tmp_path / "r.tdl").write_text("robot r:\n    simpleAction a():\n        from os import *\n"
                                    "    rosNode task_allocation():\n        pass\n")
    r = run_build([tmp_path / "r.tdl"], tmp_path / "out", "--format", "json", check=False)
    assert r.returncode == 1
    data = json.loads(r.stdout)
    assert not data["ok"]
    found = {(d["code"], d["line"]) for d in data["diagnostics"]}
    assert ("TDL402", 3) in found      # import * inside the action's function
    assert ("TDL401", 4) in found      # a node named like a generated executable
    assert not (tmp_path / "out").exists()


def test_summary_idempotency_and_json(tmp_path):
    out = tmp_path / "out"
    first = run_build([MINI], out)
    *warnings, summary = first.stdout.splitlines()
    assert warnings == ["tests/generator/fixtures/mini/alpha.tdl:45:1: warning: Parameters of controller: "
                        "'unused' has no value (ROS 2 parameters cannot be null): left out [TDL403]"]
    assert summary.startswith("built 2 packages in ") and summary.endswith(f"→ {out}/ ({34 + 2 * len(runtime_files())} file(s) written, 0 unchanged)")
    files = [p for p in out.rglob("*") if p.is_file()]
    stamps = {p: p.stat().st_mtime_ns for p in files}
    second = run_build([MINI], out, "--format", "json")
    data = json.loads(second.stdout)
    assert data["ok"] and data["files"]["written"] == 0 and data["files"]["unchanged"] == len(files)
    assert [p["package"] for p in data["packages"]] == ["alpha_tdl", "beta_tdl"]
    assert {p: p.stat().st_mtime_ns for p in files} == stamps, "an unchanged file was rewritten"


def test_a_changed_action_rewrites_only_what_depends_on_it(tmp_path):
    project = tmp_path / "p"
    shutil.copytree(MINI, project)
    out = tmp_path / "out"
    build([str(project)], out)
    (project / "beta.tdl").write_text((project / "beta.tdl").read_text().replace("float(seconds)", "float(seconds) / 2"))
    result = build([str(project)], out)
    assert result.ok
    assert set(result.stats.written) == {"ros2_ws/src/beta_tdl/beta_tdl/robot.py"}


def test_clean_removes_the_package_of_a_deleted_robot(tmp_path):
    project = tmp_path / "p"
    shutil.copytree(MINI, project)
    out = tmp_path / "out"
    build([str(project)], out)
    (out / "ros2_ws" / "src" / "beta_tdl" / "notes.txt").write_text("mine")  # not generated: kept
    (project / "beta.tdl").unlink()
    (project / "tasks.tdl").unlink()
    kept = run_build([project], out)
    assert "stale file(s)" in kept.stdout and (out / "ros2_ws/src/beta_tdl/setup.py").exists()
    cleaned = run_build([project], out, "--clean")
    assert "stale removed" in cleaned.stdout
    assert not (out / "ros2_ws/src/beta_tdl/setup.py").exists()
    assert (out / "ros2_ws/src/beta_tdl/notes.txt").read_text() == "mine"
    assert not (out / "ros2_ws/src/beta_tdl/beta_tdl").exists()
    assert [p.name for p in packages(out)] == ["alpha_tdl", "beta_tdl"]  # only because of notes.txt
    manifest = json.loads((out / "tdl-build.json").read_text())
    assert [r["name"] for r in manifest["robots"]] == ["alpha"]
    assert not any("beta" in f for f in manifest["files"])


def test_options_reach_package_xml(tmp_path):
    run_build([MINI], tmp_path, "--maintainer", "Ada <Lovelace>", "--email", "ada@example.org",
              "--license", "MIT", "--package-version", "2.0.1")
    text = (tmp_path / "ros2_ws/src/alpha_tdl/package.xml").read_text()
    assert '<maintainer email="ada@example.org">Ada &lt;Lovelace&gt;</maintainer>' in text
    assert "<license>MIT</license>" in text and "<version>2.0.1</version>" in text
    assert run_build([MINI], tmp_path, "--email", "nobody", check=False).returncode == 2


# ------------------------------------------------------------------------ the packages

@pytest.fixture(scope="module", params=["football", "thesis"])
def built(request) -> Path:
    return request.getfixturevalue(f"{request.param}_out")


def test_every_generated_python_file_compiles(built):
    count = 0
    for p in built.rglob("*.py"):
        compile(p.read_text(encoding="utf-8"), str(p), "exec", dont_inherit=True)
        count += 1
    assert count >= 20


def test_generated_code_is_indented_with_spaces(built):
    for p in built.rglob("*.py"):
        tree = ast.parse(p.read_text(encoding="utf-8"))
        strings = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.end_lineno > node.lineno:
                strings.update(range(node.lineno + 1, node.end_lineno + 1))
        for i, line in enumerate(p.read_text(encoding="utf-8").split("\n"), 1):
            if i not in strings:
                assert not line[: len(line) - len(line.lstrip())].count("\t"), f"{p}:{i}"


def test_package_xml_is_valid_format_3(built):
    parse_package = pytest.importorskip("catkin_pkg.package", reason="catkin_pkg comes with colcon").parse_package

    for pkg in packages(built):
        p = parse_package(str(pkg / "package.xml"))  # validates name, version, maintainer e-mail, ...
        assert p.package_format == 3 and p.name == pkg.name
        assert p.get_build_type() == "ament_python"
        assert p.maintainers[0].email and p.licenses
        deps = {d.name for d in p.exec_depends}
        assert {"rclpy", "std_msgs", "nav_msgs"} <= deps
        assert not deps & {"rospy", "tf", "move_base", "gmapping", "actionlib"}  # ROS 1 only: in a comment


def test_thesis_dependencies_and_ros1_note(thesis_out):
    text = (thesis_out / "ros2_ws/src/turtlebot_tdl/package.xml").read_text()
    assert "<exec_depend>geometry_msgs</exec_depend>" in text and "<exec_depend>gazebo_msgs</exec_depend>" in text
    assert "move_base (ROS 2: nav2_bringup)" in text


def test_setup_files(built):
    for pkg in packages(built):
        name = pkg.name
        assert (pkg / "resource" / name).is_file()
        assert (pkg / "setup.cfg").read_text() == (f"[develop]\nscript_dir=$base/lib/{name}\n"
                                                   f"[install]\ninstall_scripts=$base/lib/{name}\n")
        setup = (pkg / "setup.py").read_text()
        assert f"task_allocation = {name}.task_allocation:main" in setup
        for f in [*(pkg / "launch").iterdir(), *(pkg / "config").iterdir()]:
            assert f'"{f.parent.name}/{f.name}"' in setup, f"{f} is not installed"


class _Recorder:
    def __init__(self, **kw):
        self.kw = kw


def load_launch_py(path: Path, share: Path) -> list[dict]:
    """Run generate_launch_description() against stand-ins of launch and launch_ros."""
    fake = {
        "launch": types.SimpleNamespace(LaunchDescription=lambda items: list(items)),
        "launch_ros": types.ModuleType("launch_ros"),
        "launch_ros.actions": types.SimpleNamespace(Node=_Recorder),
        "ament_index_python": types.ModuleType("ament_index_python"),
        "ament_index_python.packages": types.SimpleNamespace(get_package_share_directory=lambda p: str(share)),
    }
    saved = {k: sys.modules.get(k) for k in fake}
    sys.modules.update(fake)
    try:
        ns: dict = {"__name__": "launch_file"}
        exec(compile(path.read_text(), str(path), "exec"), ns)
        return [n.kw for n in ns["generate_launch_description"]()]
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def test_launch_py_and_yaml_describe_the_same_nodes(built):
    for pkg in packages(built):
        robot = pkg.name[: -len("_tdl")]
        py_nodes = load_launch_py(pkg / "launch" / f"{robot}.launch.py", Path("/share") / pkg.name)
        doc = yaml.safe_load((pkg / "launch" / f"{robot}.launch.yaml").read_text())
        yaml_nodes = [item["node"] for item in doc["launch"]]
        assert len(py_nodes) == len(yaml_nodes) >= 1
        for p, y in zip(py_nodes, yaml_nodes):
            assert (p["package"], p["executable"], p["name"], p["namespace"]) == \
                (y["pkg"], y["exec"], y["name"], y["namespace"])
            assert p["namespace"] == robot
            assert p.get("arguments", []) == (y["args"].split() if "args" in y else [])
            assert [tuple(r) for r in p["remappings"]] == [(r["from"], r["to"]) for r in y["remap"]]
            assert ("/tf", f"/{robot}/tf") in p["remappings"]
            files = [os.path.basename(f) for f in p.get("parameters", [])]
            assert files == [f["from"].rsplit("/", 1)[1] for f in y.get("param", [])]
            for f in y.get("param", []):
                assert f["from"].startswith(f"$(find-pkg-share {pkg.name})/config/")
                assert (pkg / "config" / os.path.basename(f["from"])).is_file()
        assert py_nodes[-1]["executable"] == "task_allocation"


def test_thesis_provided_nodes_keep_their_arguments(thesis_out):
    nodes = load_launch_py(thesis_out / "ros2_ws/src/youbot_tdl/launch/youbot.launch.py", Path("/s"))
    tf = next(n for n in nodes if n["name"] == "base_to_laser")
    assert tf["package"] == "tf" and tf["executable"] == "static_transform_publisher"
    assert tf["arguments"] == "0 0 0 0 0 0 base_link laser 100".split()
    move_base = next(n for n in nodes if n["name"] == "move_base_node")
    assert move_base["parameters"] == ["/s/config/move_base_node.yaml"]


def test_parameter_files_are_ros2_form_under_fully_qualified_names(built):
    for pkg in packages(built):
        robot = pkg.name[: -len("_tdl")]
        for f in (pkg / "config").iterdir():
            data = yaml.safe_load(f.read_text())
            assert list(data) == [f"/{robot}/{f.stem}"], "a bare node name would match no node"
            assert list(data[f"/{robot}/{f.stem}"]) == ["ros__parameters"]


def test_thesis_rosparams_are_converted(thesis_out):
    data = yaml.safe_load((thesis_out / "ros2_ws/src/pioneer3at_tdl/config/move_base_node.yaml").read_text())
    params = data["/pioneer3at/move_base_node"]["ros__parameters"]
    assert params["local_costmap"]["laser_scan_sensor"]["topic"] == "scan"
    assert params["TrajectoryPlannerROS"]["max_vel_x"] == 2


def test_parameters_already_in_ros2_form_and_bad_values(tmp_path):
    (tmp_path / "r.tdl").write_text(
        'robot r:\n    rosNode a("x", "one"):\n        Parameters:\n            one:\n              ros__parameters:\n'
        '                k: 1\n    rosNode b("x", "two"):\n        Parameters:\n            gone:\n'
        '            empty: []\n            mixed: [1, "a"]\n            fine: [1, 2.5]\n')
    result = build([str(tmp_path / "r.tdl")], tmp_path / "out")
    assert result.ok
    one = yaml.safe_load((tmp_path / "out/ros2_ws/src/r_tdl/config/one.yaml").read_text())
    assert one == {"/r/one": {"ros__parameters": {"k": 1}}}
    two = yaml.safe_load((tmp_path / "out/ros2_ws/src/r_tdl/config/two.yaml").read_text())
    assert two == {"/r/two": {"ros__parameters": {"mixed": ["1", "a"], "fine": [1.0, 2.5]}}}
    warnings = sorted(d.message for d in result.diagnostics if d.code == "TDL403")
    assert len(warnings) == 3 and all(w.startswith("Parameters of two:") for w in warnings)


# ------------------------------------------------------------------------ the bundle and the manifest

def test_mission_bundle(football_out):
    tasks = json.loads((football_out / "mission/tasks.json").read_text())
    assert (tasks["schema"], tasks["version"]) == ("tdl.tasks", 1)
    play = next(c for c in tasks["composite_tasks"] if c["name"] == "Play_Ball")
    assert play["parameters"] == ["lat", "lng"]
    defend, shoot = play["tasks"]
    assert defend["capable_robots"] == ["pioneer3at", "turtlebot", "youbot", "youbot_2"]
    assert shoot["capable_robots"] == ["pioneer3at", "youbot", "youbot_2"]  # the turtlebot cannot kick
    goto, _, kick = shoot["actions"]
    assert goto["positional"] == ["lat", "lng"] and goto["argument_count"] == 2
    assert kick["after"] == ["keeper_ready"] and defend["actions"][1]["id"] == "keeper_ready"
    assert kick["source"] == {"file": "tasks.tdl", "line": 14, "column": 3}
    spin = next(c for c in tasks["composite_tasks"] if c["name"] == "Entertain_Humans")["tasks"][0]
    assert spin["actions"][1]["args"] == ["360"]
    robots = json.loads((football_out / "mission/robots.json").read_text())
    assert (robots["schema"], robots["version"]) == ("tdl.robots", 1)
    turtle = next(r for r in robots["robots"] if r["name"] == "turtlebot")
    assert {"name": "turnLeft", "parameters": ["degrees"], "arity": 1} == \
        {k: v for k, v in turtle["actions"][3].items() if k != "source"}
    assert turtle["topics"] == {"cmd_vel": "/turtlebot/cmd_vel", "odom": "/turtlebot/odom"}
    assert turtle["published_data"] == [{"name": "lat", "topic": "/turtlebot/lat"},
                                        {"name": "lng", "topic": "/turtlebot/lng"}]


def test_sync_in_bundle(tmp_path):
    build([str(MINI)], tmp_path)
    tasks = json.loads((tmp_path / "mission/tasks.json").read_text())
    lead, follow = tasks["composite_tasks"][0]["tasks"]
    assert lead["actions"][2]["sync"] == 1 and follow["actions"][2]["sync"] == 1
    assert lead["capable_robots"] == ["beta"] and follow["capable_robots"] == ["alpha"]


def test_manifest_lists_everything_and_its_source_map_is_exact(built):
    m = json.loads((built / "tdl-build.json").read_text())
    assert (m["schema"], m["version"]) == ("tdl.build", 1)
    on_disk = sorted(p.relative_to(built).as_posix() for p in built.rglob("*")
                     if p.is_file() and p.name != "tdl-build.json")
    assert m["files"] == on_disk
    root = Path(m["project_root"])
    for r in m["robots"]:
        assert "task_allocation" in r["executables"] and "run_action" in r["executables"]
        assert all((built / f).is_file() for f in r["launch"] + r["config"])
    assert m["source_map"]
    for generated, segments in m["source_map"].items():
        gen_lines = (built / generated).read_text().split("\n")
        for seg in segments:
            src_lines = (root / seg["source"]).read_text().split("\n")
            first, last = seg["lines"]
            for k in range(last - first + 1):
                assert gen_lines[first - 1 + k].strip() == src_lines[seg["line"] - 1 + k].strip() \
                    or "import_star" in gen_lines[first - 1 + k], (generated, first + k)


def test_example_passes_check_with_zero_errors():
    from tdl_core import Severity, load_workspace

    ws, errors = load_workspace([str(FOOTBALL)])
    assert not errors
    assert len(ws.robots()) == 4 and len(ws.composite_tasks()) == 3
    assert not [d for d in ws.all_diagnostics() if d.severity in (Severity.ERROR, Severity.WARNING)]


def test_example_follows_the_topic_conventions():
    for f in FOOTBALL.glob("*.tdl"):
        text = f.read_text()
        if text.lstrip().startswith("compositeTask") or "robot " not in text:
            continue
        assert 'node.create_publisher(Twist, "cmd_vel", 10)' in text, f
        assert 'lat: "lat"' in text and 'lng: "lng"' in text, f
        assert 'tdl.publish("lat"' in text and "rospy" not in text, f


def test_generated_python_fits_99_columns_outside_tdl_code(built):
    """ament_flake8's limit; the code from .tdl blocks is the author's own business."""
    m = json.loads((built / "tdl-build.json").read_text())
    for p in built.rglob("*.py"):
        rel = p.relative_to(built).as_posix()
        if "/tdl_runtime/" in rel:
            continue  # the vendored runtime is the project's own code (ruff, 120 columns)
        user = {n for seg in m["source_map"].get(rel, ()) for n in range(seg["lines"][0], seg["lines"][1] + 1)}
        for i, line in enumerate(p.read_text().split("\n"), 1):
            assert i in user or len(line) <= 99, f"{rel}:{i} is {len(line)} columns"
