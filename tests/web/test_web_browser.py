"""The web interface end to end in a real browser: Playwright driving Debian's chromium (headless)
against `tdl sim examples/football` (PyBullet, the generated packages on real ROS 2, `tdl serve`).
The user's path: open the printed URL, place the thesis's two composite tasks on the field, read
the allocation preview, start, watch the assignment lines and the statuses reach "completed", and
find the mission in the history. A screenshot is kept as an artifact (TDL_ARTIFACTS, default
build/test-artifacts/)."""

from __future__ import annotations

import os
import random
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from webtools import REPO, TDL

sys.path.insert(0, str(REPO / "tests" / "runtime"))
from ros_team import clean_shm, rclpy_problem, shm_files  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
CHROMIUM = Path("/usr/bin/chromium")
URL = re.compile(r"\[web\] tdl serve: (http://\S+)/#token=(\S+)")
PENALTY, SHOW = (60.369172, 5.350889), (60.369150, 5.350671)  # examples/football/mission.json


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def sim(tmp_path):
    problem = rclpy_problem()
    if problem:
        pytest.skip(f"ROS 2 test skipped: {problem}")
    if not CHROMIUM.exists():
        if os.environ.get("CI"):
            pytest.fail("CI must install Debian's chromium (.ci/run does)")
        pytest.skip("no /usr/bin/chromium (apt-get install chromium)")
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(1, 101)), PYTHONUNBUFFERED="1")
    log = tmp_path / "sim.log"
    before = shm_files()
    proc = subprocess.Popen([*TDL, "sim", str(REPO / "examples" / "football"), "--build", str(tmp_path / "build"),
                             "--port", str(free_port())], env=env, cwd=str(tmp_path), stdout=log.open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        end = time.monotonic() + 240
        url = None
        while time.monotonic() < end and proc.poll() is None:
            text = log.read_text()
            url = url or URL.search(text)
            if url and "robots ready" in text:
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"tdl sim did not come up:\n{log.read_text()[-4000:]}")
        yield {"url": url.group(1), "token": url.group(2), "log": log, "build": tmp_path / "build"}
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10)
        clean_shm(before)


def until(page, expression: str, timeout: float = 30.0) -> None:
    """Poll a JavaScript expression from outside the page (the app's CSP forbids the eval that
    page.wait_for_function uses: no 'unsafe-eval')."""
    end = time.monotonic() + timeout
    while not page.evaluate(expression):
        if time.monotonic() > end:
            raise AssertionError(f"still false after {timeout:g} s: {expression}")
        time.sleep(0.1)


def test_place_preview_start_and_watch_the_thesis_mission_complete_in_a_browser(sim):
    from playwright.sync_api import sync_playwright

    artifacts = Path(os.environ.get("TDL_ARTIFACTS", REPO / "build" / "test-artifacts"))
    artifacts.mkdir(parents=True, exist_ok=True)
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.goto(f"{sim['url']}/#token={sim['token']}")
            page.wait_for_selector("[data-testid=connection][data-state=connected]")
            page.wait_for_selector("[data-testid=mode][data-control=yes]")
            assert "token" not in page.url  # it left the address bar
            assert page.locator("#palette li").count() == 3
            until(page, "document.querySelectorAll('#robots tbody tr').length === 4")
            until(page, "document.querySelectorAll('.robot-marker').length === 4")
            page.click("#robots tr[data-robot=pioneer3at]")  # the robot panel: its actions, where it is
            details = page.locator("[data-details=pioneer3at]").inner_text()
            assert "kickBall" in details and "position 60.36" in details
            box = page.locator("#map").bounding_box()
            for name, (lat, lng) in (("Play_Ball", PENALTY), ("Entertain_Humans", SHOW)):
                page.click(f"#palette li[data-task={name}]")
                pt = page.evaluate(f"tdl.map.toPoint({lat}, {lng})")
                page.mouse.click(box["x"] + pt["x"], box["y"] + pt["y"])
            until(page, "document.querySelectorAll('[data-preview=assignment]').length === 4")
            penalty = page.locator("[data-planned='Play_Ball-1']").inner_text()
            assert "defend_goal → turtlebot" in penalty and "shoot_ball → pioneer3at" in penalty  # the nearer team
            assert page.locator("[data-preview=unassigned]").count() == 0
            # a third task needs two more robots than there are: the preview says why, before Start
            page.click("#palette li[data-task=Play_Ball]")
            pt = page.evaluate("tdl.map.toPoint(60.36915, 5.35078)")
            page.mouse.click(box["x"] + pt["x"], box["y"] + pt["y"])
            page.locator("[data-planned='Play_Ball-2'] [data-preview=unassigned]").wait_for()
            why = page.locator("[data-planned='Play_Ball-2'] [data-preview=unassigned]").inner_text()
            assert "cannot be served" in why and ("robots_assigned_elsewhere" in why or "too_few_robots" in why), why
            page.click("[data-remove='Play_Ball-2']")
            until(page, "document.querySelectorAll('[data-preview=unassigned]').length === 0 && "
                        "document.querySelectorAll('[data-preview=assignment]').length === 4")
            # drag a placed task: its position follows
            before = page.locator("[data-planned='Entertain_Humans-1'] .row span").inner_text()
            marker = page.locator("[data-planned-marker='Entertain_Humans-1']").bounding_box()
            cx, cy = marker["x"] + marker["width"] / 2, marker["y"] + marker["height"] / 2
            page.mouse.move(cx, cy)
            page.mouse.down()
            page.mouse.move(cx + 10, cy + 4, steps=5)
            page.mouse.up()
            until(page, f"document.querySelector(\"[data-planned='Entertain_Humans-1'] .row span\").textContent !== {before!r}")
            until(page, "document.querySelectorAll('[data-preview=assignment]').length === 4")
            until(page, "document.querySelectorAll('.ball-marker').length === 1")
            ball_before = page.evaluate("tdl.map.ball.getLatLng()")
            page.click("[data-testid=start]")
            page.wait_for_selector(".mission[data-status=running]", timeout=30_000)
            mid = page.locator(".mission[data-status=running]").first.get_attribute("data-mission")
            until(page, "tdl.map.assignmentLines() > 0")
            page.wait_for_selector(".assign-line", state="attached")
            page.screenshot(path=str(artifacts / "web-mission-running.png"))
            page.wait_for_selector(f".mission[data-mission='{mid}'][data-status=completed]", timeout=180_000)
            mission = page.locator(f".mission[data-mission='{mid}']")
            assert mission.locator(".comp[data-status=completed]").count() == 2
            assert mission.locator(".task[data-status=completed]").count() == 4
            assert mission.locator(".step").count() == mission.locator(".step.completed").count() == 9  # 2 + 3 + 2 + 2
            shooter = mission.locator(".task[data-task=shoot_ball]").inner_text()
            assert "pioneer3at" in shooter and "turtlebot" not in shooter
            until(page, f"tdl.map.ball.getLatLng().distanceTo([{ball_before['lat']}, {ball_before['lng']}]) > 0.05",
                  timeout=10)  # the kick moved the ball, on the map too
            log = page.locator("#events").inner_text()
            assert f"mission {mid}: completed" in log and "kickBall" in log
            page.screenshot(path=str(artifacts / "web-mission.png"))
            page.click("[data-testid=tab-history]")
            row = page.locator(f"[data-history='{mid}']")
            row.wait_for()
            assert row.get_attribute("data-status") == "completed"
            row.click()
            page.wait_for_selector("[data-testid=history-detail] li")
            assert "kickBall" in page.locator("[data-testid=history-detail]").inner_text()
        finally:
            browser.close()
    assert not errors, errors
    hist = subprocess.run([*TDL, "history", str(sim["build"]), "--format", "json"], capture_output=True, text=True,
                          cwd=str(REPO), timeout=60)
    assert hist.returncode == 0 and f'"id": "{mid}"' in hist.stdout
