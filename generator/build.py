"""`tdl build`: check, then generate one ROS 2 package per robot and the mission bundle.

    OUT/ros2_ws/src/<robot>_tdl/   an ament_python package per robot
    OUT/mission/tasks.json         the task model (composite tasks, tasks, action references, capable robots)
    OUT/mission/robots.json        the robots' capability tables
    OUT/tdl-build.json             the manifest: robots, packages, executables, launch files, source map

Nothing is written unless the workspace checks without errors and every generated Python module
compiles.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import jinja2

from tdl_core import Diagnostic, Position, Range, Severity, Workspace, load_workspace
from tdl_core.diagnostics import sort_key

from . import viewmodel
from .viewmodel import Options, RobotView
from .writer import MANIFEST, WriteStats, previous_files, write_tree

WORKSPACE_DIR = "ros2_ws"
MISSION_DIR = "mission"
TEMPLATES = Path(__file__).parent / "templates"
RUNTIME = Path(__file__).resolve().parent.parent / "runtime"
VENDORED = "tdl_runtime"
"""Every package carries the TDL runtime (runtime/, robot side) in <pkg>/tdl_runtime/, byte for byte."""
VENDOR_SKIP = {"cli.py", "random_instances.py"}


@lru_cache(maxsize=1)
def runtime_files() -> tuple[tuple[str, str], ...]:
    """(path relative to the runtime package, text) of the modules a robot runs: the runtime's own
    modules, its discovery profile and the allocation library (its command line and test helpers
    left out)."""
    files = []
    for path in sorted([*RUNTIME.rglob("*.py"), *RUNTIME.glob("*.xml")]):  # fastdds.xml: see runtime/dds.py
        rel = path.relative_to(RUNTIME).as_posix()
        if path.name in VENDOR_SKIP or "__pycache__" in rel:
            continue
        files.append((rel, path.read_text(encoding="utf-8")))
    return tuple(files)


@dataclass
class Generated:
    files: dict[str, str]
    manifest: dict
    views: list[RobotView]
    diagnostics: list[Diagnostic] = field(default_factory=list)


@dataclass
class BuildResult:
    ok: bool
    out: Path
    workspace: Workspace
    load_errors: list
    diagnostics: list[Diagnostic]
    packages: list[dict] = field(default_factory=list)
    stats: WriteStats | None = None
    seconds: float = 0.0
    timings: dict = field(default_factory=dict)  # seconds per phase: load, check, generate, write


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=False,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                              undefined=jinja2.StrictUndefined)


def render(template: str, context: dict) -> str:
    return environment().get_template(template).render(**context)


def _find_markers(text: str, segments) -> list[tuple[int, int, int, str]]:
    """Locate each block's `# source:` marker: (first generated line, last, .tdl line, element), 1-based."""
    lines = text.split("\n")
    out = []
    pos = 0
    for marker, mapped, tdl_line, element in segments:
        if mapped <= 0:
            continue
        for i in range(pos, len(lines)):
            if lines[i] == marker:
                first = i + 2  # the line after the marker, 1-based
                out.append((first, first + mapped - 1, tdl_line, element))
                pos = i + 1
                break
        else:  # pragma: no cover - the templates always hold the marker
            raise RuntimeError(f"generator: marker {marker!r} not found")
    return out


def generate(ws: Workspace, root: Path, options: Options | None = None) -> Generated:
    """Render every output file in memory (nothing is written). Diagnostics with errors mean: don't."""
    options = options or Options()
    diagnostics: list[Diagnostic] = []
    files: dict[str, str] = {}
    views: list[RobotView] = []
    seen_packages: dict[str, object] = {}
    for robot in ws.robots():
        if robot.name in {v.robot.name for v in views}:
            continue  # a duplicate robot: TDL101 refused the build already
        view = viewmodel.robot_view(robot, root, options, diagnostics)
        if view.package in seen_packages:
            other = seen_packages[view.package]
            diagnostics.append(Diagnostic("TDL401", Severity.ERROR,
                                          f"robot {robot.name!r} would get package {view.package!r}, as robot "
                                          f"{other.name!r} does (package names are lower case)",
                                          robot.file, robot.name_range))
            continue
        seen_packages[view.package] = robot
        views.append(view)

    source_map: dict[str, list[dict]] = {}
    robots_manifest = []
    for view in views:
        ctx = view.context
        pkg = view.package
        base = f"{WORKSPACE_DIR}/src/{pkg}"
        out: dict[str, str] = {}
        out["package.xml"] = render("package/package.xml.j2", ctx)
        out["setup.py"] = render("package/setup.py.j2", ctx)
        out["setup.cfg"] = render("package/setup.cfg.j2", ctx)
        out[f"resource/{pkg}"] = ""
        out["README.md"] = render("package/README.md.j2", ctx)
        out[f"{pkg}/__init__.py"] = render("package/pkg/__init__.py.j2", ctx)
        out[f"{pkg}/tdl_support.py"] = render("package/pkg/tdl_support.py.j2", ctx)
        for rel, text in runtime_files():
            out[f"{pkg}/{VENDORED}/{rel}"] = text
        out[f"{pkg}/task_allocation.py"] = render("package/pkg/task_allocation.py.j2", ctx)
        out[f"{pkg}/run_action.py"] = render("package/pkg/run_action.py.j2", ctx)
        if len(view.modules) > 1:
            out[f"{pkg}/nodes/__init__.py"] = render("package/pkg/nodes/__init__.py.j2", ctx)
        module_maps = []
        for m in view.modules:
            text = render(m["template"], {**ctx, **m.get("context", {})})
            out[m["path"]] = text
            segs = _find_markers(text, m["segments"])
            rel_in_pkg = m["path"][len(pkg) + 1:]
            if segs:
                module_maps.append({
                    "path_literal": viewmodel.py_str(rel_in_pkg),
                    "segments": [{"first": a, "last": b, "source_literal": viewmodel.py_str(view.source),
                                  "source_line": line, "element_literal": viewmodel.py_str(el)}
                                 for a, b, line, el in segs]})
                source_map[f"{base}/{m['path']}"] = [
                    {"lines": [a, b], "source": view.source, "line": line, "element": el} for a, b, line, el in segs]
        out[f"{pkg}/sourcemap.py"] = render("package/pkg/sourcemap.py.j2", {
            **ctx, "project_root_literal": viewmodel.py_str(root.as_posix()), "modules": module_maps})
        out[f"launch/{ctx['launch_py']}"] = render("package/launch/robot.launch.py.j2", ctx)
        out[f"launch/{ctx['launch_yaml']}"] = render("package/launch/robot.launch.yaml.j2", ctx)
        for c in view.configs:
            out[c["path"]] = render("package/config/parameters.yaml.j2", {**ctx, **c})

        for m in view.modules:  # the modules holding .tdl code; the others are the generator's own
            diagnostics.extend(_compile_check(f"{base}/{m['path']}", out[m["path"]], source_map, ws, view))
        for rel, text in out.items():
            files[f"{base}/{rel}"] = text
        robots_manifest.append({
            "name": view.robot.name, "package": pkg, "source": view.source, "path": base,
            "namespace": f"/{view.robot.name}",
            "executables": view.executables,
            "launch": [f"{base}/{p}" for p in view.launch_files],
            "config": [f"{base}/{c['path']}" for c in view.configs],
            "nodes": [f"/{view.robot.name}/{n['name']}" for n in ctx["nodes"]],
        })

    viewmodel.forget_parsed()
    tasks = viewmodel.tasks_json(ws, root)
    robots = viewmodel.robots_json(views, root)
    files[f"{MISSION_DIR}/tasks.json"] = _json(tasks)
    files[f"{MISSION_DIR}/robots.json"] = _json(robots)
    manifest = {
        "schema": "tdl.build", "version": viewmodel.BUNDLE_VERSION,
        "project_root": root.as_posix(),
        "sources": sorted(viewmodel.relative_source(f, root) for f in ws.files),
        "workspace": WORKSPACE_DIR,
        "robots": sorted(robots_manifest, key=lambda r: r["name"]),
        "mission": {"tasks": f"{MISSION_DIR}/tasks.json", "robots": f"{MISSION_DIR}/robots.json"},
        "source_map": dict(sorted(source_map.items())),
        "files": sorted(files),
    }
    files[MANIFEST] = _json(manifest)
    return Generated(files, manifest, views, sorted(diagnostics, key=sort_key))


def _json(data) -> str:
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def _compile_check(path: str, text: str, source_map: dict, ws: Workspace, view: RobotView) -> list[Diagnostic]:
    """TDL402: a generated module that does not compile, reported at the .tdl line it comes from."""
    try:
        compile(text, path, "exec", dont_inherit=True)
    except SyntaxError as e:
        line = e.lineno or 1
        for seg in source_map.get(path, ()):
            a, b = seg["lines"]
            if a <= line <= b:
                tdl_line = seg["line"] + (line - a) - 1  # 0-based
                doc = ws.document(view.robot.file)
                src = doc.text.split("\n")[tdl_line] if doc and tdl_line < len(doc.text.split("\n")) else ""
                gen = text.split("\n")[line - 1]
                gen_ws = len(gen) - len(gen.lstrip())
                src_ws = len(src) - len(src.lstrip(" \t"))
                col = src_ws + max((e.offset or 1) - 1 - gen_ws, 0)
                return [Diagnostic("TDL402", Severity.ERROR,
                                   f"Python in {seg['element']}: {e.msg} (in the generated module, where the "
                                   "block is the body of a function)", view.robot.file,
                                   Range(Position(tdl_line, col), Position(tdl_line, max(col + 1, len(src)))))]
        raise RuntimeError(f"tdl build generated a module that does not compile: {path}:{line}: {e.msg}") from e
    except ValueError as e:  # null bytes
        return [Diagnostic("TDL402", Severity.ERROR, f"Python: {e}", view.robot.file, view.robot.name_range)]
    return []


def build(paths: list[str], out: str | os.PathLike, *, clean: bool = False,
          options: Options | None = None) -> BuildResult:
    """Check the `.tdl` files of `paths`, and if there is no error, write the build into `out`."""
    t0 = time.perf_counter()
    ws, load_errors = load_workspace(paths)
    t_load = time.perf_counter()
    out_path = Path(out)
    diagnostics = ws.all_diagnostics()
    t_check = time.perf_counter()
    result = BuildResult(False, out_path, ws, load_errors, diagnostics)
    result.timings = {"load": t_load - t0, "check": t_check - t_load}
    if load_errors or any(d.is_error for d in diagnostics) or not ws.files:
        result.seconds = time.perf_counter() - t0
        return result
    root = viewmodel.project_root(paths)
    gen = generate(ws, root, options)
    t_gen = time.perf_counter()
    result.timings["generate"] = t_gen - t_check
    result.diagnostics = diagnostics + gen.diagnostics
    if any(d.is_error for d in gen.diagnostics):
        result.seconds = time.perf_counter() - t0
        return result
    previous = previous_files(out_path)
    if not clean:
        # Files of an earlier build this one no longer makes stay listed, so that a later --clean
        # still knows they are ours.
        stale = sorted(f for f in set(previous) - set(gen.files) if (out_path / f).is_file())
        if stale:
            gen.manifest["stale"] = stale
            gen.files[MANIFEST] = _json(gen.manifest)
    result.stats = write_tree(out_path, gen.files, previous, clean)
    result.timings["write"] = time.perf_counter() - t_gen
    result.packages = [{"robot": r["name"], "package": r["package"], "path": r["path"]}
                       for r in gen.manifest["robots"]]
    result.ok = True
    result.seconds = time.perf_counter() - t0
    return result
