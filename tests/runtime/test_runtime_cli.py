"""`tdl mission submit` refuses a bad mission file before anything is sent (no ROS needed: it exits
before joining the graph), and `tdl launch --dry-run` shows exactly the processes the generated
launch description declares."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from runtime.node import odometry_to_geo
from tdl_cli.mission import MissionFileError, make_submit, read_mission_file

REPO = Path(__file__).resolve().parents[2]
FOOTBALL = REPO / "examples" / "football"
TDL = [sys.executable, "-m", "tdl_cli.main"]


def tdl(*args, cwd=None, timeout=300):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([*TDL, *map(str, args)], capture_output=True, text=True, env=env, cwd=cwd, timeout=timeout)


@pytest.fixture(scope="module")
def football_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("football") / "build"
    r = tdl("build", FOOTBALL, "-o", out)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


@pytest.fixture(scope="module")
def tasks(football_build):
    return {c["name"]: c for c in json.loads((football_build / "mission" / "tasks.json").read_text())["composite_tasks"]}


def test_a_good_mission_becomes_a_submit_carrying_its_definitions(tasks):
    msg = make_submit({"composite_tasks": [{"name": "Play_Ball", "lat": 60.3693, "lng": 5.3509, "timeout": 60}],
                       "action_timeout": 20}, tasks, "m.json", "m1")
    assert msg["schema"] == "tdl.submit" and msg["mission"] == "m1" and msg["action_timeout"] == 20
    entry = msg["composite_tasks"][0]
    assert entry == {"id": "Play_Ball-1", "name": "Play_Ball", "values": {}, "lat": 60.3693, "lng": 5.3509,
                     "timeout": 60}
    kick = msg["definitions"]["Play_Ball"]["tasks"][1]["actions"][2]
    assert kick["name"] == "kickBall" and kick["after"] == ["keeper_ready"]
    assert set(msg["definitions"]) == {"Play_Ball"}  # only what the mission uses travels


@pytest.mark.parametrize("mission, where", [
    ({"composite_tasks": [{"name": "Play_Bal", "lat": 60, "lng": 5}]},
     "composite_tasks[0].name: unknown composite task 'Play_Bal'; did you mean 'Play_Ball'?"),
    ({"composite_tasks": [{"name": "Play_Ball", "lat": 60}]}, "composite_tasks[0]: missing parameter(s) lng"),
    ({"composite_tasks": [{"name": "Play_Ball", "lat": 60, "lng": 5, "speed": 3}]},
     "composite_tasks[0].speed: unknown key"),
    ({"composite_tasks": [{"name": "Play_Ball", "lat": 91, "lng": 5}]}, "composite_tasks[0].lat: must be in"),
    ({"composite_tasks": [{"name": "Play_Ball", "lat": True, "lng": 5}]}, "composite_tasks[0].lat: must be a finite"),
    ({"composite_tasks": []}, "composite_tasks: must be a non-empty list"),
    ({"composite_tasks": [{"id": "a/b", "name": "Play_Ball", "lat": 60, "lng": 5}]}, "composite_tasks[0].id"),
    ({"composite_tasks": [{"id": "x", "name": "Warm_Up", "lat": 60, "lng": 5},
                          {"id": "x", "name": "Warm_Up", "lat": 60, "lng": 5}]}, "composite_tasks[1].id: duplicate"),
    ({"missions": []}, "missions: unknown key"),
])
def test_a_bad_mission_names_the_place(tasks, mission, where):
    with pytest.raises(MissionFileError, match="m.json: " + where.replace("[", r"\[").replace("]", r"\]")
                       .replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        make_submit(mission, tasks, "m.json", "m1")


def test_mission_files_are_read_strictly(tmp_path):
    (tmp_path / "dup.json").write_text('{"composite_tasks": [], "composite_tasks": []}')
    with pytest.raises(MissionFileError, match="duplicate key 'composite_tasks'"):
        read_mission_file(tmp_path / "dup.json")
    (tmp_path / "bad.json").write_text('{"composite_tasks": [\n  {"name": }]}')
    with pytest.raises(MissionFileError, match=r"bad.json:2:12: not JSON"):
        read_mission_file(tmp_path / "bad.json")
    (tmp_path / "m.yaml").write_text("composite_tasks:\n  - name: Warm_Up\n    lat: 60.1\n    lng: 5.3\n")
    assert read_mission_file(tmp_path / "m.yaml")["composite_tasks"][0]["lat"] == 60.1
    (tmp_path / "bad.yaml").write_text("composite_tasks: [\n")
    with pytest.raises(MissionFileError, match=r"bad.yaml:\d+:\d+: not YAML"):
        read_mission_file(tmp_path / "bad.yaml")


def test_submit_exits_2_and_sends_nothing_on_a_bad_file(football_build, tmp_path):
    (tmp_path / "m.json").write_text('{"composite_tasks": [{"name": "Nope", "lat": 60, "lng": 5}]}')
    r = tdl("mission", "submit", tmp_path / "m.json", "--build", football_build, timeout=60)
    assert r.returncode == 2
    assert r.stderr.startswith("tdl mission: ") and "unknown composite task 'Nope'" in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    r = tdl("mission", "submit", tmp_path / "m.json", "--build", tmp_path / "nothing", timeout=60)
    assert r.returncode == 2 and "tasks.json not found" in r.stderr


def test_launch_dry_run_is_the_launch_description(football_build):
    from ros_team import helpers

    if helpers.colcon_executable() is None:
        pytest.skip("colcon is not installed: pip install colcon-common-extensions (the test extra)")
    r = tdl("launch", football_build, "youbot", "--sim-time", "-p", "bid_window:=0.1", "--dry-run", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    plan = json.loads(r.stdout)
    procs = {p["node"]: p for p in plan["processes"]}
    assert list(procs) == ["gps", "task_allocation"]  # launch-file order, the task allocation module last
    ta = procs["task_allocation"]["cmd"]
    assert ta[0].endswith("install/youbot_tdl/lib/youbot_tdl/task_allocation")
    args = ta[ta.index("--ros-args"):]
    assert ["-r", "__node:=task_allocation", "-r", "__ns:=/youbot"] == args[1:5]
    params = args[args.index("--params-file") + 1]
    assert params.endswith("install/youbot_tdl/share/youbot_tdl/config/task_allocation.yaml") and Path(params).exists()
    assert "/tf:=/youbot/tf" in args and "use_sim_time:=true" in args and "bid_window:=0.1" in args
    assert "bid_window:=0.1" not in procs["gps"]["cmd"]  # -p is for the task allocation modules only
    # the provided tf2_ros node is not installed with the wheels: one line, skipped
    assert plan["skipped"] == ["youbot: skipping node base_to_camera: executable 'static_transform_publisher' "
                               "of package 'tf2_ros' is not installed"]
    assert r.stderr.count("skipping node") == 1


def test_launch_refuses_an_unknown_robot_and_a_missing_build(football_build, tmp_path):
    r = tdl("launch", football_build, "r2d2", "--dry-run", timeout=600)
    assert r.returncode == 2 and "no robot 'r2d2'" in r.stderr and "youbot_2" in r.stderr
    r = tdl("launch", tmp_path, timeout=60)
    assert r.returncode == 2 and "tdl-build.json not found" in r.stderr


def test_odometry_converts_to_the_fields_geography():
    lat, lng = odometry_to_geo(0.0, 0.0, 60.36915, 5.35078)
    assert (lat, lng) == (60.36915, 5.35078)
    lat, lng = odometry_to_geo(10.0, 111.32, 60.36915, 5.35078)  # 10 m east, 111.32 m north
    assert lat == pytest.approx(60.36915 + 0.001)
    assert lng == pytest.approx(5.35078 + 10 / (111_320 * 0.4945), rel=1e-3)


def _plan(football_build, *extra):
    r = tdl("launch", football_build, "youbot", "pioneer3at", "--sim-time", "-p", "bid_window:=0.1", *extra,
            "--dry-run", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout)["processes"]


def test_launch_in_containers_hosts_exactly_the_launch_descriptions_nodes(football_build):
    from ros_team import helpers

    if helpers.colcon_executable() is None:
        pytest.skip("colcon is not installed: pip install colcon-common-extensions (the test extra)")
    own = {(p["robot"], p["node"]): p for p in _plan(football_build)}
    hosted = _plan(football_build, "--processes", "2")
    assert [p["robot"] for p in hosted] == ["container1", "container2"]  # robots dealt out, a robot's nodes together
    loads = {(e["robot"], e["node"]): (p["robot"], e) for p in hosted for e in p["loads"]}
    assert {k: v[0] for k, v in loads.items()} == {("youbot", "gps"): "container1",  # in the order asked for
                                                    ("youbot", "task_allocation"): "container1",
                                                    ("pioneer3at", "gps"): "container2",
                                                    ("pioneer3at", "task_allocation"): "container2"}
    for key, (_, e) in loads.items():  # the same arguments as in its own process, only hosted together
        cmd = own[key]["cmd"]
        assert e["ros_args"] == cmd[cmd.index("--ros-args") + 1:], key
        assert e["module"] == f"{key[0]}_tdl." + ("task_allocation" if key[1] == "task_allocation" else "nodes.gps")
    assert [p["robot"] for p in _plan(football_build, "--container")] == ["container1"]


LOAD_CHECK = r"""
import json, sys
from tdl_cli.container import Container
plan = [e for p in json.loads(sys.argv[1]) for e in p["loads"]]
broken = dict(plan[0], robot="ghost", module="ghost_tdl.task_allocation")  # cannot load: the others still do
c = Container([broken] + plan)
c.load_all()
out = {"failures": c.failures, "loaded": len(c.loaded)}
for entry, loaded in c.loaded:
    n = loaded.node
    out[f"{entry['robot']}/{entry['node']}"] = {
        "fqn": n.get_fully_qualified_name(), "sim": n.get_parameter("use_sim_time").value,
        "bid_window": n.get_parameter("bid_window").value if n.has_parameter("bid_window") else None,
        "max_attempts": n.get_parameter("max_attempts").value if n.has_parameter("max_attempts") else None,
        "tf": n.resolve_topic_name("/tf"), "contract": id(loaded.context), "module": sys.modules[entry["module"]].__name__,
        "runtime": loaded.context.__class__.__module__,
        "clock_subs": sum(1 for s in n.subscriptions if s.topic_name == "/clock")}
out["container_clock_subs"] = sum(1 for s in c.clock_node.subscriptions if s.topic_name == "/clock")
c.shutdown()
print(json.dumps(out))
"""


def test_a_container_loads_each_node_with_its_own_name_parameters_and_remaps(football_build):
    from ros_team import helpers

    from tdl_cli.launch import process_env

    if helpers.colcon_executable() is None or helpers.rclpy_problem():
        pytest.skip("needs colcon and rclpy")
    plan = _plan(football_build, "--container")
    env = process_env(football_build / "ros2_ws" / "install")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env["PYTHONPATH"]])
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run([sys.executable, "-c", LOAD_CHECK, json.dumps(plan)], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    for robot in ("youbot", "pioneer3at"):
        ta, gps = got[f"{robot}/task_allocation"], got[f"{robot}/gps"]
        assert ta["fqn"] == f"/{robot}/task_allocation" and gps["fqn"] == f"/{robot}/gps"
        assert ta["sim"] is True and gps["sim"] is True
        assert ta["bid_window"] == 0.1 and gps["bid_window"] is None  # -p: task allocation modules only
        assert ta["max_attempts"] == 3  # from the robot's own params file
        assert ta["tf"] == gps["tf"] == f"/{robot}/tf"  # the launch description's remaps, per node
        assert ta["module"] == f"{robot}_tdl.task_allocation"
        assert ta["runtime"] == f"{robot}_tdl.tdl_runtime.support"  # each package's own runtime copy
        assert ta["clock_subs"] == gps["clock_subs"] == 0  # sim time from the container's one /clock
    assert got["youbot/task_allocation"]["contract"] != got["pioneer3at/task_allocation"]["contract"]
    assert got["container_clock_subs"] == 1
    assert got["failures"] == 1 and got["loaded"] == 4
    assert "[tdl container] cannot load ghost/gps: ModuleNotFoundError" in r.stdout


def test_a_teardown_that_hangs_ends_the_process_anyway():
    # Fast DDS deleting a writer while 40 peers die at once hung a robot process for good: the
    # teardown has a grace period, then the process exits with the status it meant to
    code = ("import threading, runtime.support as s\n"
            "s.SHUTDOWN_GRACE = 0.3\n"
            "class Hang:\n"
            "    def shutdown(self, timeout_sec=None): pass\n"
            "    def destroy_node(self): threading.Event().wait()\n"
            "class R:\n"
            "    def try_shutdown(self): pass\n"
            "s._shutdown(Hang(), Hang(), R(), 3)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert r.returncode == 3 and "shutdown did not finish in 0.3 s; exiting" in r.stderr, r.stderr


def test_a_container_shares_a_pure_runtime_module_only_between_packages_with_the_same_source(tmp_path, monkeypatch):
    import importlib
    import sys

    from tdl_cli.container import share_pure_modules

    sources = {"pkg_a_tdl": "MARK = 'one'\n", "pkg_b_tdl": "MARK = 'one'\n", "pkg_c_tdl": "MARK = 'other'\n"}
    for pkg, source in sources.items():
        (tmp_path / pkg / "tdl_runtime").mkdir(parents=True)
        (tmp_path / pkg / "__init__.py").write_text("")
        (tmp_path / pkg / "tdl_runtime" / "__init__.py").write_text("")
        (tmp_path / pkg / "tdl_runtime" / "protocol.py").write_text(source)
        (tmp_path / pkg / "tdl_runtime" / "agent.py").write_text("from . import protocol as P\n")
    (tmp_path / "pkg_d_tdl").mkdir()  # no runtime of its own: nothing to share
    (tmp_path / "pkg_d_tdl" / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    shared: dict = {}
    try:
        counts = [share_pure_modules(pkg, shared) for pkg in (*sources, "pkg_d_tdl", "no_such_pkg")]
        agents = [importlib.import_module(f"{pkg}.tdl_runtime.agent") for pkg in sources]
        assert counts == [0, 1, 0, 0, 0]
        assert agents[0].P is agents[1].P and agents[0].P.MARK == "one"
        assert agents[2].P is not agents[0].P and agents[2].P.MARK == "other"
    finally:
        for name in [m for m in sys.modules if m.split(".")[0] in sources or m.startswith("pkg_d_tdl")]:
            del sys.modules[name]
