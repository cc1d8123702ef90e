"""The source map: an exception inside generated code reports the `.tdl` file and line. No ROS needed:
the generated modules import rclpy only when an executable starts."""

from __future__ import annotations

import importlib
import subprocess
import sys
import threading

import pytest

from generator import build
from generator_helpers import FIXTURES

MINI = FIXTURES / "mini"
ALPHA = (MINI / "alpha.tdl").resolve()


class FakeLogger:
    def __init__(self):
        self.lines = []

    def _log(self, text):
        self.lines.append(str(text))

    info = warning = error = debug = _log


class FakeNode:
    def __init__(self):
        self.logger = FakeLogger()

    def get_logger(self):
        return self.logger


@pytest.fixture
def alpha(tmp_path):
    result = build([str(MINI)], tmp_path)
    assert result.ok
    src = tmp_path / "ros2_ws" / "src" / "alpha_tdl"
    had_rclpy = "rclpy" in sys.modules
    sys.path.insert(0, str(src))
    try:
        robot = importlib.import_module("alpha_tdl.robot")
        assert had_rclpy or "rclpy" not in sys.modules, "importing a robot module must not need ROS"
        robot.tdl.attach(FakeNode(), robot)
        robot.setup()
        yield robot
    finally:
        sys.path.remove(str(src))
        for name in [m for m in sys.modules if m == "alpha_tdl" or m.startswith("alpha_tdl.")]:
            del sys.modules[name]


def line_of(text: str) -> int:
    """1-based line of `text` in alpha.tdl."""
    return next(i for i, ln in enumerate(ALPHA.read_text().split("\n"), 1) if text in ln)


def test_setup_names_are_module_globals(alpha):
    assert alpha.SPEED == 0.5 and alpha.mode == "fast" and alpha.double(2) == 4
    assert alpha.join("a", "b") == "a/b"  # from os.path import *


def test_actions_are_functions_with_the_tdl_names(alpha):
    from alpha_tdl import tdl_support

    runner = tdl_support.ActionRunner(alpha)
    assert runner.table() == [{"name": "goTo", "parameters": ["lat", "lng"]},
                              {"name": "print", "parameters": ["text"]}, {"name": "fail", "parameters": []}]
    assert runner.call("goTo", ("3", "4")) == 5.0
    assert alpha.count == 1  # `global count` in the action, bound by setup:
    with pytest.raises(TypeError, match=r"goTo\(lat, lng\) takes 2"):
        runner.call("goTo", ("1",))


def test_exception_in_an_action_names_the_tdl_line(alpha):
    from alpha_tdl import tdl_support

    with pytest.raises(ValueError) as info:
        tdl_support.ActionRunner(alpha).call("goTo", ("1000", "0"))
    text = tdl_support.format_exception(info.value)
    assert f'File "{ALPHA}", line {line_of("raise ValueError")}, in goTo [simpleAction goTo, generated robot.py:' in text
    assert 'raise ValueError("too far: " + str(distance))' in text
    assert text.rstrip().endswith("ValueError: too far: 1000.0")


def test_frames_of_setup_code_are_mapped_too(alpha):
    from alpha_tdl import tdl_support

    with pytest.raises(TypeError) as info:
        tdl_support.ActionRunner(alpha).call("fail")
    text = tdl_support.format_exception(info.value)
    fail_at = text.index(f'line {line_of("value = double(None)")}, in fail')
    double_at = text.index(f'line {line_of("return 2 * x")}, in double [setup, generated robot.py:')
    assert fail_at < double_at


def test_worker_thread_failures_are_logged_with_tdl_lines(alpha):
    from alpha_tdl import tdl_support

    done = threading.Event()
    results = []
    tdl_support.ActionRunner(alpha).start("goTo", ("0", "500"), done=lambda r, e: (results.append(e), done.set()))
    assert done.wait(5)
    assert isinstance(results[0], ValueError)
    logged = alpha.tdl.logger.lines[-1]
    assert logged.startswith("simple action goTo failed:") and f"alpha.tdl\", line {line_of('raise ValueError')}" in logged


def test_cancellation(alpha):
    ctx = alpha.tdl
    ctx._begin_action()
    assert not ctx.cancelled() and ctx.sleep(0.01)
    ctx.cancel()
    assert ctx.cancelled() and not ctx.ok() and not ctx.sleep(5)
    with pytest.raises(Exception, match="cancelled"):
        ctx.check()
    ctx._begin_action()
    assert not ctx.cancelled()


def test_uncaught_exceptions_print_tdl_lines(tmp_path):
    (tmp_path / "r.tdl").write_text("robot r:\n    rosNode talker():\n        x = 1\n        raise KeyError(x)\n")
    assert build([str(tmp_path / "r.tdl")], tmp_path / "out").ok
    code = ("import sys; sys.path.insert(0, sys.argv[1])\n"
            "from r_tdl import tdl_support\nfrom r_tdl.nodes import talker\n"
            "tdl_support.install_excepthook()\ntalker.run()\n")
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path / "out/ros2_ws/src/r_tdl")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1
    assert f'File "{(tmp_path / "r.tdl").resolve()}", line 4, in run [rosNode talker, generated talker.py:' in p.stderr
    assert p.stderr.rstrip().endswith("KeyError: 1")
