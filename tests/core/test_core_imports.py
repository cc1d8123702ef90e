"""tdl_core is pure: it imports no editor, ROS, simulation, templating or web library."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FORBIDDEN = {"pygls", "lsprotocol", "jinja2", "rclpy", "pybullet", "websockets"}

# Import every module of tdl_core and use it, so that lazy imports happen too.
PROGRAM = r"""
import json, pkgutil, sys, importlib, tempfile, pathlib
import tdl_core
for m in pkgutil.iter_modules(tdl_core.__path__):
    importlib.import_module("tdl_core." + m.name)
from tdl_core import Workspace, load_workspace, parse_document
d = pathlib.Path(tempfile.mkdtemp())
(d / "a.tdl").write_text('robot r:\n\trosNode n("pkg", "node"):\n\t\tParameters:\n\t\t\ta: 1\n'
                         '\tsimpleAction go(x):\n\t\tprint(x\ncompositeTask c():\n\ttask t():\n\t\tgo(args="1"):\n')
ws, errors = load_workspace([str(d)])
assert ws.all_diagnostics(), "the program did not run the checks"
EXTRA
print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
"""


def imported(extra: str = "") -> set[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", PROGRAM.replace("EXTRA", extra)], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_tdl_core_imports_no_heavy_library():
    modules = imported()
    assert {"tdl_core", "lark", "yaml"} <= modules  # the probe sees what was imported
    assert modules & FORBIDDEN == set()


def test_the_probe_would_notice_a_forbidden_import():
    assert "jinja2" in imported("import jinja2")
