"""From the workspace model to plain dicts: what the templates render and the bundle's JSON.

Everything a template shows is computed here (quoted literals, re-indented code, file lists), so the
templates stay logic-free: substitutions, loops over lists, and presence tests.
"""

from __future__ import annotations

import builtins
import json
import os
import re
import shlex
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from xml.sax.saxutils import escape as _xml_escape

import yaml

from tdl_core import Diagnostic, Position, Range, Robot, Severity, Workspace
from tdl_core.checks import load_parameters

from . import pycode
from .pycode import INDENT

TOOL = "tdl build"
BUNDLE_VERSION = 1
RESERVED_EXECUTABLES = ("task_allocation", "run_action")
TASK_ALLOCATION_NODE = "task_allocation"
TASK_ALLOCATION_PARAMETERS = {
    # the runtime's timings (docs/runtime.md; runtime.agent.Timings, which a test keeps equal), in
    # seconds of the node's clock
    "heartbeat_period": 0.25, "lost_timeout": 1.5, "election_delay": 1.5, "bid_window": 0.2,
    "ack_timeout": 1.0, "action_timeout": 120.0, "max_attempts": 3, "allocation_method": "default",
}
BASE_DEPENDS = ("rclpy", "std_msgs", "nav_msgs")

# Names the generated robot module defines itself: an action called so gets a trailing underscore.
ROBOT_MODULE_NAMES = frozenset({"ROBOT_NAME", "PACKAGE", "PUBLISHED_DATA", "ACTIONS", "robot_name", "tdl",
                                "node", "logger", "setup", "_tdl_support"})
NODE_MODULE_NAMES = frozenset({"run", "main"})

# ROS 1 packages the thesis's robot files use, with no ROS 2 Jazzy package of that name: not declared
# as dependencies (rosdep would fail on them); package.xml names the usual substitute instead.
ROS1_ONLY = {
    "rospy": "rclpy", "roscpp": "rclcpp", "rosbag": "rosbag2", "roslib": "ament_index_python",
    "roslaunch": "launch", "tf": "tf2_ros", "actionlib": "rclpy.action", "actionlib_msgs": "action_msgs",
    "move_base": "nav2_bringup", "move_base_msgs": "nav2_msgs", "gmapping": "slam_toolbox",
    "amcl": "nav2_amcl", "map_server": "nav2_map_server", "dynamic_reconfigure": "ROS 2 parameters",
    "nodelet": "rclcpp_components", "message_runtime": "rosidl_default_runtime", "catkin": "ament_cmake",
}
# Python modules that are ROS 2 packages of the same name (imported without .msg/.srv/.action).
ROS2_PYTHON_PACKAGES = frozenset({"tf2_ros", "tf_transformations", "cv_bridge", "message_filters",
                                  "image_geometry", "sensor_msgs_py", "laser_geometry", "rclpy"})


@dataclass
class Options:
    version: str = "0.1.0"
    maintainer: str = "TDL user"
    email: str = "tdl-user@example.com"
    license: str = "Apache-2.0"


@dataclass
class RobotView:
    robot: Robot
    package: str
    source: str                      # .tdl file, relative to the project root
    context: dict                    # what every template of the package sees
    modules: list[dict] = field(default_factory=list)   # generated Python modules with code blocks
    configs: list[dict] = field(default_factory=list)   # config/<node>.yaml
    executables: list[str] = field(default_factory=list)
    launch_files: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------ literals

def py_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def py_tuple(items) -> str:
    items = [py_str(i) for i in items]
    if not items:
        return "()"
    if len(items) == 1:
        return f"({items[0]},)"
    return "(" + ", ".join(items) + ")"


def py_list(items) -> str:
    return "[" + ", ".join(py_str(i) for i in items) + "]"


def py_wrapped_str(s: str, prefix: int, indent: str, width: int = 99) -> str:
    """A string literal that fits `width` columns after `prefix` columns: one literal, or several
    concatenated inside parentheses, one per line at `indent`."""
    one = py_str(s)
    if prefix + len(one) + 1 <= width:
        return one
    room = width - len(indent) - 3
    parts, current = [], ""
    for word in re.split(r"(?<= )", s):
        if current and len(py_str(current + word)) > room:
            parts.append(current)
            current = word
        else:
            current += word
    parts.append(current)
    inner = "\n".join(f"{indent}{py_str(p)}" for p in parts)
    return f"(\n{inner}\n{indent[:-4]})"


def py_wrapped_list(items, prefix: int, indent: str, width: int = 99) -> str:
    """A list literal of strings that fits `width` columns after `prefix` columns."""
    one = py_list(items)
    if prefix + len(one) + 1 <= width:
        return one
    lines, current = [], ""
    for item in (py_str(i) for i in items):
        candidate = f"{current} {item}," if current else f"{item},"
        if current and len(indent) + len(candidate) > width:
            lines.append(current)
            current = f"{item},"
        else:
            current = candidate
    lines.append(current)
    return "[\n" + "\n".join(indent + ln for ln in lines) + f"\n{indent[:-4]}]"


def py_dict(d: dict) -> str:
    return "{" + ", ".join(f"{py_str(k)}: {py_str(v)}" for k, v in d.items()) + "}"


yaml_str = py_str  # a JSON string is a YAML double-quoted scalar


def xml(s: str) -> str:
    return _xml_escape(s, {'"': "&quot;"})


def xml_comment(s: str) -> str:
    return xml(s).replace("--", "- -")


# ------------------------------------------------------------------------ names

def package_name(robot: str) -> str:
    """The ROS 2 package of a robot: `<robot>_tdl`, lower case (REP 144)."""
    base = re.sub(r"_+", "_", robot.lower()).strip("_") or "robot"
    if not base[0].isalpha():
        base = "r_" + base
    return f"{base}_tdl"


def project_root(paths: list[str]) -> Path:
    """The folder `.tdl` paths in the bundle and the source map are relative to."""
    resolved = [Path(p).resolve() for p in paths]
    dirs = [p if p.is_dir() else p.parent for p in resolved]
    if not dirs:
        return Path.cwd()
    return Path(os.path.commonpath([str(d) for d in dirs]))


@lru_cache(maxsize=4096)
def relative_source(file: str, root: Path) -> str:
    p = Path(file).resolve()
    try:
        return p.relative_to(root).as_posix()
    except ValueError:
        return p.as_posix()


def _diag(code: str, severity: Severity, message: str, file: str, rng: Range) -> Diagnostic:
    return Diagnostic(code, severity, message, file, rng)


# ------------------------------------------------------------------------ code blocks

_parsed: dict[int, tuple[object, object]] = {}


def parsed(block):
    """The AST of a Python block, parsed once per build (None if it does not parse)."""
    hit = _parsed.get(id(block))
    if hit is None or hit[0] is not block:
        hit = (block, pycode.parse(block.dedented))
        _parsed[id(block)] = hit
    return hit[1]


def forget_parsed() -> None:
    _parsed.clear()


def code_lines(block, source: str, module_level: bool) -> tuple[list[str], list[str], int, int]:
    """Lines of a function body holding `block` (4-space indented, a `# source:` marker first).

    Returns (global statements, lines, number of mapped lines, 1-based .tdl line of the first). For
    `module_level` blocks (setup:, nodes) the names bound at top level are declared global and
    top-level star imports go through tdl_support.
    """
    if block is None:
        return [], [f"{INDENT}pass"], 0, 0
    text = block.dedented
    tree = parsed(block) if module_level else None  # actions: parsed only when imports need a look
    lines = pycode.reindent(text, INDENT)
    globals_: list[str] = []
    if module_level:
        lines = pycode.rewrite_star_imports(lines, pycode.star_import_lines(tree), "_tdl_support")
        globals_ = pycode.global_statements(pycode.top_level_bindings(tree))
    while lines and not lines[-1].strip():
        lines.pop()
    mapped = len(lines)
    first = block.first_line + 1
    marker = f"{INDENT}# source: {source}:{first}"
    out = [marker] + lines
    if not pycode.has_statements(tree, text):
        out.append(f"{INDENT}pass")
    return globals_, out, mapped, first


# ------------------------------------------------------------------------ parameters

def ros2_parameters(value, robot: str, node_name: str, file: str, rng: Range):
    """A Parameters block (rosparam style, as in the thesis) in ROS 2 form: under the fully qualified
    node name, `ros__parameters:`. Values ROS 2 cannot load give warnings."""
    warnings: list[Diagnostic] = []
    fq = f"/{robot}/{node_name}"

    def warn(msg: str) -> None:
        warnings.append(_diag("TDL403", Severity.WARNING, f"Parameters of {node_name}: {msg}", file, rng))

    def clean(v, path: str):
        if isinstance(v, dict):
            out = {}
            for k, sub in v.items():
                key = str(k)
                c = clean(sub, f"{path}.{key}" if path else key)
                if c is not _DROP:
                    out[key] = c
            return out
        if v is None:
            warn(f"{path!r} has no value (ROS 2 parameters cannot be null): left out")
            return _DROP
        if isinstance(v, list):
            if not v:
                warn(f"{path!r} is an empty list (ROS 2 cannot tell its type): left out")
                return _DROP
            if any(isinstance(x, (dict, list)) for x in v):
                warn(f"{path!r} is a list of mappings or lists, which ROS 2 parameters do not support")
                return v
            kinds = {type(x) for x in v}
            if kinds <= {int, float} and len(kinds) > 1:
                return [float(x) for x in v]
            if len(kinds) > 1:
                warn(f"{path!r} mixes types; ROS 2 arrays hold one type: written as strings")
                return [str(x) for x in v]
            return v
        if isinstance(v, (bool, int, float, str)):
            return v
        return str(v)  # dates and the like

    if value is None:
        value = {}
    nodes: dict[str, dict] = {}
    if isinstance(value, dict) and value and all(isinstance(v, dict) and "ros__parameters" in v
                                                  for v in value.values()):
        # Already in ROS 2 form: keep `/**` and absolute names, qualify bare node names.
        for key, v in value.items():
            key = str(key)
            name = key if key.startswith("/") else f"/{robot}/{key}"
            nodes[name] = {"ros__parameters": clean(v["ros__parameters"] or {}, "")}
    elif isinstance(value, dict) and set(value) == {"ros__parameters"}:
        nodes[fq] = {"ros__parameters": clean(value["ros__parameters"] or {}, "")}
    else:
        nodes[fq] = {"ros__parameters": clean(value, "")}
    return nodes, warnings


_DROP = object()


def dump_yaml(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, allow_unicode=True, width=100)


# ------------------------------------------------------------------------ a robot

def robot_view(robot: Robot, root: Path, options: Options, diagnostics: list[Diagnostic]) -> RobotView:
    source = relative_source(robot.file, root)
    package = package_name(robot.name)
    ns = robot.name
    header = f"Generated by `{TOOL}` from {source}: edit that file, not this one."
    published = {t.name: t.topic for t in robot.published_data}

    # ----- names: executables, nodes, functions
    node_names: dict[str, object] = {}

    def claim(name: str, rng: Range, what: str) -> None:
        if name in node_names:
            diagnostics.append(_diag("TDL401", Severity.ERROR,
                                     f"{what} {name!r}: robot {robot.name!r} already has a node of this "
                                     f"name in namespace /{ns} (node names must be unique)",
                                     robot.file, rng))
        node_names[name] = rng

    claim(TASK_ALLOCATION_NODE, robot.name_range, "task allocation node")
    for n in robot.ros_nodes:
        if n.is_custom:
            if n.name in RESERVED_EXECUTABLES:
                diagnostics.append(_diag("TDL401", Severity.ERROR,
                                         f"rosNode {n.name!r}: the name of an executable tdl build "
                                         f"generates ({', '.join(RESERVED_EXECUTABLES)}); rename the node",
                                         robot.file, n.name_range))
                continue
            claim(n.name, n.name_range, "rosNode")
        else:
            claim(n.node_name or n.executable or n.name, n.node_name_range or n.name_range, "rosNode")

    # ----- setup and actions
    modules: list[dict] = []
    tree_sources = []
    s_globals, s_lines, s_mapped, s_first = code_lines(robot.setup, source, True)
    segments = []  # (marker, mapped, first tdl line, element)
    if robot.setup:
        segments.append((s_lines[0], s_mapped, s_first, "setup"))
        tree_sources.append(parsed(robot.setup))
    taken = set(ROBOT_MODULE_NAMES) | set(dir(builtins))
    functions = {}
    action_views = []
    for a in robot.simple_actions:
        if a.name in functions:
            continue  # a duplicate: TDL101 already refused the build
        fn = pycode.identifier(a.name, taken)
        taken.add(fn)
        functions[a.name] = fn
        params = [pycode.identifier(p.name) for p in a.parameters]
        _, lines, mapped, first = code_lines(a.code, source, False)
        if a.code:
            text = a.code.dedented
            tree = parsed(a.code) if ("import" in text or "yield" in text) else None
            if tree is not None:
                tree_sources.append(tree)
            y = pycode.yields_at_top(tree) if "yield" in text else None
            if y is not None:
                line, col = a.code.source_position(y.lineno - 1, y.col_offset)
                diagnostics.append(_diag("TDL402", Severity.ERROR,
                                         f"simpleAction {a.name}: 'yield' would make the action a generator, "
                                         "whose code never runs when the action is called",
                                         robot.file, Range(Position(line, col), Position(line, col + 5))))
            segments.append((lines[0], mapped, first, f"simpleAction {a.name}"))
        action_views.append({
            "function": fn, "parameters": ", ".join(params), "signature": a.signature,
            "name_literal": py_str(a.name), "parameters_literal": py_tuple(p.name for p in a.parameters),
            "lines": lines,
        })
    modules.append({"path": f"{package}/robot.py", "template": "package/pkg/robot.py.j2",
                    "segments": segments})

    # ----- custom nodes
    custom_nodes = []
    entry_points = [f"task_allocation = {package}.task_allocation:main",
                    f"run_action = {package}.run_action:main"]
    executables = [{"name": "task_allocation",
                    "what": "the task allocation module: runs setup:, then bids for, runs and (when "
                            "elected) auctions the team's sub-tasks over /tdl/*"},
                   {"name": "run_action", "what": "runs setup: and one simple action: `run_action NAME [ARG ...]`"}]
    module_names: set[str] = {"__init__"}
    for n in robot.ros_nodes:
        if not n.is_custom or n.name in RESERVED_EXECUTABLES:
            continue
        mod = pycode.identifier(n.name, module_names)
        module_names.add(mod)
        g, lines, mapped, first = code_lines(n.code, source, True)
        if n.code:
            tree_sources.append(parsed(n.code))
        seg = [(lines[0], mapped, first, f"rosNode {n.name}")] if n.code else []
        modules.append({"path": f"{package}/nodes/{mod}.py", "template": "package/pkg/node.py.j2",
                        "segments": seg,
                        "context": {"name": n.name, "name_literal": py_str(n.name), "executable": n.name,
                                    "globals": g, "lines": lines}})
        entry_points.append(f"{n.name} = {package}.nodes.{mod}:main")
        executables.append({"name": n.name, "what": f"custom rosNode {n.name}() of {source}"})
        custom_nodes.append(n)

    # ----- launch nodes and parameters
    remaps = [("/tf", f"/{ns}/tf"), ("/tf_static", f"/{ns}/tf_static")]
    configs = []
    launch_nodes = []
    readme_nodes = []
    custom_set = {id(n) for n in custom_nodes}
    for n in robot.ros_nodes:
        if n.is_custom:
            if id(n) not in custom_set:
                continue
            launch_nodes.append(_launch_node(package, n.name, n.name, None, [], package))
            readme_nodes.append({"fq_name": f"/{ns}/{n.name}", "package": package, "executable": n.name,
                                 "note": " (custom rosNode)"})
            continue
        node_name = n.node_name or n.executable
        files = []
        if n.parameters is not None:
            value, error, _ = load_parameters(n.parameters)
            if error is None:
                data, warns = ros2_parameters(value, ns, node_name, robot.file, n.parameters.range)
                diagnostics.extend(warns)
                cfg = f"config/{node_name}.yaml"
                configs.append({"path": cfg, "fq_node": ", ".join(data), "text": dump_yaml(data).rstrip("\n"),
                                "origin": f", from the Parameters: of rosNode {n.name} in {source}"})
                files.append(f"{node_name}.yaml")
        launch_nodes.append(_launch_node(n.name, n.executable, node_name, n.arguments, files, package))
        readme_nodes.append({"fq_name": f"/{ns}/{node_name}", "package": n.name, "executable": n.executable,
                             "note": f" (arguments `{n.arguments}`)" if n.arguments else ""})
    ta_cfg = {f"/{ns}/{TASK_ALLOCATION_NODE}": {"ros__parameters": dict(TASK_ALLOCATION_PARAMETERS)}}
    configs.append({"path": f"config/{TASK_ALLOCATION_NODE}.yaml", "fq_node": f"/{ns}/{TASK_ALLOCATION_NODE}",
                    "text": dump_yaml(ta_cfg).rstrip("\n"), "origin": " (the task allocation module)"})
    launch_nodes.append(_launch_node(package, "task_allocation", TASK_ALLOCATION_NODE, None,
                                     [f"{TASK_ALLOCATION_NODE}.yaml"], package))
    readme_nodes.append({"fq_name": f"/{ns}/{TASK_ALLOCATION_NODE}", "package": package,
                         "executable": "task_allocation", "note": " (the task allocation module)"})

    # ----- dependencies
    interfaces: set[str] = set()
    pymods: set[str] = set()
    for t in tree_sources:
        i, m = pycode.imports(t)
        interfaces |= i
        pymods |= m
    wanted = set(BASE_DEPENDS) | interfaces | {m for m in pymods if m in ROS2_PYTHON_PACKAGES}
    wanted |= {n.name for n in robot.ros_nodes if not n.is_custom}
    wanted |= {m for m in pymods if m in ROS1_ONLY}
    wanted.discard(package)
    ros1 = sorted(w for w in wanted if w in ROS1_ONLY)
    exec_depends = sorted(w for w in wanted if w not in ROS1_ONLY)
    notes = []
    if ros1:
        notes.append(f"ROS 1 packages named in {source}, with no ROS 2 Jazzy package of that name, are not "
                     "declared: " + ", ".join(f"{p} (ROS 2: {ROS1_ONLY[p]})" for p in ros1))

    launch_py = f"{ns}.launch.py"
    launch_yaml = f"{ns}.launch.yaml"
    config_files = [c["path"] for c in configs]
    data_files = [
        {"destination_literal": py_str(f"share/{package}/launch"),
         "files": [py_str(f"launch/{launch_py}"), py_str(f"launch/{launch_yaml}")]},
        {"destination_literal": py_str(f"share/{package}/config"), "files": [py_str(c) for c in config_files]},
    ]
    description = (f"TDL robot {robot.name}: its simple actions, ROS nodes and task allocation module, "
                   f"generated by {TOOL} from {source}")
    context = {
        "header": header, "robot": robot.name, "robot_literal": py_str(robot.name), "source": source,
        "package": package, "package_literal": py_str(package), "namespace": ns,
        "namespace_literal": py_str(ns), "namespace_yaml": yaml_str(ns),
        "version": xml(options.version), "version_literal": py_str(options.version),
        "description_xml": xml(description),
        "description_literal": py_wrapped_str(description, len("    description="), " " * 8),
        "maintainer_xml": xml(options.maintainer), "maintainer_literal": py_str(options.maintainer),
        "email_xml": xml(options.email), "email_literal": py_str(options.email),
        "license_xml": xml(options.license), "license_literal": py_str(options.license),
        "exec_depends": exec_depends, "depend_notes": [xml_comment(n) for n in notes],
        "published_literal": py_dict(published),
        "setup": {"globals": s_globals, "lines": s_lines},
        "actions": action_views,
        "entry_points": [py_str(e) for e in entry_points],
        "data_files": data_files,
        "launch_py": launch_py, "launch_yaml": launch_yaml,
        "remappings": [{"from_literal": py_str(a), "to_literal": py_str(b), "from_yaml": yaml_str(a),
                        "to_yaml": yaml_str(b)} for a, b in remaps],
        "nodes": launch_nodes,
        "executables": executables,
        "readme_nodes": readme_nodes,
        "action_list": ", ".join(f"`{a.signature}`" for a in robot.simple_actions) or "none",
    }
    view = RobotView(robot, package, source, context, modules, configs,
                     [e["name"] for e in executables], [f"launch/{launch_py}", f"launch/{launch_yaml}"])
    return view


def _launch_node(pkg: str, executable: str, name: str, arguments: str | None, param_files: list[str],
                 own_package: str) -> dict:
    try:
        args = shlex.split(arguments) if arguments else []
    except ValueError:
        args = arguments.split() if arguments else []
    return {
        "package": pkg, "executable": executable, "name": name, "arguments": args,
        "package_literal": py_str(pkg), "executable_literal": py_str(executable), "name_literal": py_str(name),
        "package_yaml": yaml_str(pkg), "executable_yaml": yaml_str(executable), "name_yaml": yaml_str(name),
        "arguments_py": py_wrapped_list(args, len(" " * 12 + "arguments="), " " * 16) if args else "",
        "arguments_yaml": yaml_str(arguments) if arguments else "",
        "parameter_files": [{"file_literal": py_str(f), "file": f,
                             "yaml_path": yaml_str(f"$(find-pkg-share {own_package})/config/{f}")}
                            for f in param_files],
    }


# ------------------------------------------------------------------------ the mission bundle

def _loc(file: str, rng: Range, root: Path) -> dict:
    return {"file": relative_source(file, root), "line": rng.start.line + 1, "column": rng.start.column + 1}


def tasks_json(ws: Workspace, root: Path) -> dict:
    composites = []
    for ct in ws.composite_tasks():
        tasks = []
        for t in ct.tasks:
            actions = []
            for i, ref in enumerate(t.actions):
                actions.append({
                    "index": i, "name": ref.name, "id": ref.id, "after": list(ref.after), "sync": ref.sync,
                    "args": list(ref.args), "positional": list(ref.positional),
                    "argument_count": ref.argument_count, "source": _loc(ct.file, ref.range, root),
                })
            capable = sorted(r.name for r in ws.capable_robots(t))
            tasks.append({"name": t.name, "actions": actions, "capable_robots": capable,
                          "source": _loc(ct.file, t.range, root)})
        composites.append({"name": ct.name, "parameters": [p.name for p in ct.parameters], "tasks": tasks,
                           "source": _loc(ct.file, ct.range, root)})
    return {"schema": "tdl.tasks", "version": BUNDLE_VERSION, "composite_tasks": composites}


def robots_json(views: list[RobotView], root: Path) -> dict:
    robots = []
    for v in sorted(views, key=lambda v: v.robot.name):
        r = v.robot
        ns = r.name
        robots.append({
            "name": r.name, "package": v.package, "namespace": f"/{ns}", "source": _loc(r.file, r.name_range, root),
            "actions": [{"name": a.name, "parameters": [p.name for p in a.parameters], "arity": a.arity,
                         "source": _loc(r.file, a.name_range, root)} for a in r.simple_actions],
            "published_data": [{"name": t.name, "topic": t.topic if t.topic.startswith("/") else f"/{ns}/{t.topic}"}
                               for t in r.published_data],
            "topics": {"cmd_vel": f"/{ns}/cmd_vel", "odom": f"/{ns}/odom"},
            "nodes": [{"name": n["name"], "package": n["package"], "executable": n["executable"],
                       "fq_name": f"/{ns}/{n['name']}"} for n in v.context["nodes"]],
        })
    return {"schema": "tdl.robots", "version": BUNDLE_VERSION, "robots": robots}
