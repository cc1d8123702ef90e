"""Desk robots for the runtime's ROS tests: the thesis's "pc" robots, whose actions print, sleep or
append a line to a log file (TDL_DESK_LOG). Each robot publishes its PublishedData lat/lng from a
timer made in setup:, so the auction sees where it is, as in the thesis.

    write_project(dir, {"alpha": (60.0, 5.0, ["say", "work"]), ...}) -> dir
"""

from __future__ import annotations

from pathlib import Path

ACTIONS = {
    "say": '''    simpleAction say(text):
        note("say " + str(text))
''',
    "work": '''    simpleAction work(seconds):
        note("start work")
        ok = tdl.sleep(float(seconds))
        note("end work" if ok else "work cancelled")
        return ok
''',
    "mark": '''    simpleAction mark(label):
        note("mark " + str(label))
''',
    "goTo": '''    simpleAction goTo(lat, lng):
        note("goTo %.5f %.5f" % (float(lat), float(lng)))
        tdl.sleep(0.2)
''',
    "fail": '''    simpleAction fail():
        note("fail")
        raise RuntimeError("this action always fails")
''',
    "refuse": '''    simpleAction refuse():
        note("refuse")
        return False
''',
    "weld": '''    simpleAction weld(seam):
        note("weld " + str(seam))
''',
    "flaky": '''    simpleAction flaky():
        note("flaky")
        if robot_name == "alpha":
            raise RuntimeError("flaky fails on alpha")
        if robot_name == "bravo":
            return False
        if robot_name == "charlie":
            while tdl.sleep(0.05):
                pass
            note("flaky cancelled")
            return None
        note("flaky done")
''',
    "stall": '''    simpleAction stall():
        note("stall")
        while tdl.sleep(0.05):
            pass
''',
}

ROBOT = '''robot {name}:
    PublishedData:
        lat: "lat"
        lng: "lng"
    setup:
        import os
        import time
        LAT, LNG = {lat!r}, {lng!r}
        LOG = os.environ.get("TDL_DESK_LOG", "desk.log")
        def note(text):
            with open(LOG, "a") as f:
                f.write("%.6f %s %s\\n" % (time.time(), robot_name, text))
        def where():
            tdl.publish("lat", LAT)
            tdl.publish("lng", LNG)
        node.create_timer(0.1, where)
        where()
{actions}'''

TASKS = '''compositeTask Greet(lat, lng):
    task hello():
        say(args=("hello")):

compositeTask Relay(lat, lng):
    task first():
        goTo(lat, lng):
        mark(args=("first"), id="first_done"):
    task second():
        goTo(lat, lng):
        mark(after("first_done"), args=("second")):

compositeTask Lift(lat, lng):
    task left():
        mark(args=("left"), sync(1)):
    task right():
        mark(args=("right"), sync(1)):

compositeTask Long(lat, lng):
    task job():
        work(args=("30")):

compositeTask Short(lat, lng):
    task job():
        work(args=("1")):

compositeTask Medium(lat, lng):
    task job():
        work(args=("3")):

compositeTask Flaky(lat, lng):
    task job():
        flaky():

compositeTask Weld(lat, lng):
    task job():
        say(args=("weld")):
    task weld():
        weld(args=("seam")):
'''


def robot_text(name: str, lat: float, lng: float, actions: list[str]) -> str:
    return ROBOT.format(name=name, lat=lat, lng=lng, actions="".join(ACTIONS[a] for a in actions))


def write_project(folder: Path, robots: dict[str, tuple[float, float, list[str]]]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, (lat, lng, actions) in robots.items():
        (folder / f"{name}.tdl").write_text(robot_text(name, lat, lng, actions), encoding="utf-8")
    (folder / "tasks.tdl").write_text(TASKS, encoding="utf-8")
    return folder
