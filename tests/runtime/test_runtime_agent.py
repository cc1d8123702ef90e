"""The runtime's rules, without ROS: N agents on an in-memory bus with a fake clock (fakebus.py).

The same Agent/Auctioneer code runs in every robot's task_allocation process; here every message
still goes through the protocol's encoder and validator.
"""

from __future__ import annotations

import pytest
from fakebus import Bus, definition, submit_text

from runtime import protocol as P
from runtime.agent import Timings

MOVE = {"goTo": ("lat", "lng"), "mark": ("label",), "work": ("seconds",)}

RELAY = definition("Relay", {
    "first": [{"name": "goTo", "positional": ["lat", "lng"]}, {"name": "mark", "args": ["first"], "id": "first_done"}],
    "second": [{"name": "goTo", "positional": ["lat", "lng"]}, {"name": "mark", "args": ["second"],
                                                               "after": ["first_done"]}],
})
LIFT = definition("Lift", {"left": [{"name": "mark", "args": ["l"], "sync": 1}],
                           "right": [{"name": "goTo", "positional": ["lat", "lng"]},
                                     {"name": "mark", "args": ["r"], "sync": 1}]})
SOLO = definition("Solo", {"job": [{"name": "work", "args": ["5"]}]})
WELD = definition("Weld", {"job": [{"name": "mark", "args": ["x"]}], "weld": [{"name": "weld", "args": ["seam"]}]})


def team(bus: Bus, n: int = 3, actions=MOVE, lat0: float = 60.0) -> list[str]:
    names = [f"r{i}" for i in range(n)]
    for i, name in enumerate(names):
        bus.add(name, actions, (lat0 + 0.001 * i, 5.0))
    bus.run(bus.now + bus.timings.election + 0.75)
    return names


def finished(mid: str):
    """Every composite task of the mission ended, or waits for a robot that is not there."""
    def done(bus: Bus) -> bool:
        m = bus.mission(mid)
        return m is not None and all(c["status"] in ("completed", "failed", "cancelled", "unallocatable")
                                     for c in m["composites"])
    return done


def composite(bus: Bus, mid: str, cid: str) -> dict:
    return next(c for c in bus.mission(mid)["composites"] if c["id"] == cid)


def test_one_leader_is_elected_and_it_is_the_smallest_name():
    bus = Bus()
    team(bus, 4)
    assert bus.leaders() == ["r0"]
    assert all(a.term == 1 for a in bus.agents.values())


def test_the_nearer_capable_robots_win_and_after_orders_actions_across_robots():
    bus = Bus(behaviour=lambda robot, name, args: (0.5, None))
    team(bus, 4)
    # the composite task is next to r3 and r2
    bus.submit(submit_text("m", {"Relay": RELAY}, [{"id": "c", "name": "Relay", "lat": 60.0031, "lng": 5.0}]))
    bus.run(30, stop=finished("m"))
    c = composite(bus, "m", "c")
    assert bus.mission("m")["status"] == "completed", c
    assert {t["robot"] for t in c["tasks"]} == {"r3", "r2"}
    starts = {(robot, args): t for t, robot, name, args in bus.started if name == "mark"}
    first = next(t for (r, a), t in starts.items() if a == ("first",))
    second = next(t for (r, a), t in starts.items() if a == ("second",))
    assert second >= first + 0.5  # after("first_done"): only once first's mark completed
    goto = [args for _, _, name, args in bus.started if name == "goTo"]
    assert goto == [(60.0031, 5.0), (60.0031, 5.0)]  # positional arguments are the composite's values


def test_sync_members_start_together_once_every_member_is_ready():
    durations = {"goTo": 2.0, "mark": 0.1}
    bus = Bus(behaviour=lambda robot, name, args: (durations[name], None))
    team(bus, 2)
    bus.submit(submit_text("m", {"Lift": LIFT}, [{"id": "c", "name": "Lift", "lat": 60.0, "lng": 5.0}]))
    bus.run(30, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"
    marks = [t for t, _, name, _ in bus.started if name == "mark"]
    goto_end = next(t for t, _, name, _ in bus.started if name == "goTo") + 2.0
    assert len(marks) == 2 and max(marks) - min(marks) < 0.05
    assert min(marks) >= goto_end  # the left robot waited for the right one's goTo


def test_a_sub_task_nobody_implements_is_reported_and_the_rest_goes_on():
    bus = Bus()
    team(bus, 2)
    bus.submit(submit_text("m", {"Weld": WELD, "Solo": SOLO},
                           [{"id": "w", "name": "Weld", "lat": 60, "lng": 5}, {"id": "s", "name": "Solo", "lat": 60, "lng": 5}]))
    bus.run(30, stop=finished("m"))
    w, s = composite(bus, "m", "w"), composite(bus, "m", "s")
    assert w["status"] == "unallocatable" and w["reason"] == "no_capable_robot" and "weld/1" in w["detail"]
    assert s["status"] == "completed"
    assert bus.mission("m")["status"] == "running"  # the weld may still be served by a robot that joins
    assert not any(name == "mark" for _, _, name, _ in bus.started)  # served whole or not at all


def test_an_unallocatable_task_is_served_when_a_capable_robot_joins():
    bus = Bus()
    team(bus, 2)
    bus.submit(submit_text("m", {"Weld": WELD}, [{"id": "w", "name": "Weld", "lat": 60, "lng": 5}]))
    bus.run(bus.now + 2)
    assert composite(bus, "m", "w")["status"] == "unallocatable"
    bus.add("welder", {"weld": ("seam",)}, (60.0, 5.0))
    bus.run(30, stop=lambda b: composite(b, "m", "w")["status"] == "completed")
    assert composite(bus, "m", "w")["status"] == "completed"


def test_queued_work_waits_for_a_free_robot_and_a_late_joiner_takes_it():
    bus = Bus(behaviour=lambda robot, name, args: (10.0, None))
    team(bus, 1)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "a", "name": "Solo", "lat": 60, "lng": 5},
                                                 {"id": "b", "name": "Solo", "lat": 60, "lng": 5}]))
    bus.run(bus.now + 2)
    assert composite(bus, "m", "b")["status"] == "queued"
    assert composite(bus, "m", "b")["reason"] == "no_capable_robot_available"
    joined = bus.now
    bus.add("late", MOVE, (60.0, 5.0))
    bus.run(60, stop=finished("m"))
    b = composite(bus, "m", "b")
    assert b["status"] == "completed" and b["tasks"][0]["robot"] == "late"
    assert b["tasks"][0]["attempts"][0]["awarded"] - joined < 1.5


@pytest.mark.parametrize("outcome", ["raises", "returns False", "times out"])
def test_a_failed_action_is_re_allocated_to_another_robot(outcome):
    def behave(robot, name, args):
        if robot == "r0":
            return {"raises": (0.2, "RuntimeError: boom"), "returns False": (0.2, False),
                    "times out": (99.0, None)}[outcome]
        return (0.2, None)

    bus = Bus(timings=Timings(action=2.0), behaviour=behave)
    team(bus, 2)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.0, "lng": 5.0}]))
    bus.run(30, stop=finished("m"))
    t = composite(bus, "m", "c")["tasks"][0]
    assert bus.mission("m")["status"] == "completed"
    assert [a["robot"] for a in t["attempts"]] == ["r0", "r1"]
    assert t["attempts"][0]["outcome"] == "failed" and t["excluded"] == ["r0"]
    reason = t["attempts"][0]["reason"]
    assert {"raises": "boom", "returns False": "returned False", "times out": "timed out"}[outcome] in reason


def test_a_composite_fails_once_every_capable_robot_failed_it():
    bus = Bus(behaviour=lambda robot, name, args: (0.1, "RuntimeError: always"))
    team(bus, 2)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.0, "lng": 5.0}]))
    bus.run(bus.now + 10)
    c = composite(bus, "m", "c")
    assert c["status"] == "failed" and c["reason"] == "no_capable_robot_left", c
    assert "r0, r1" in c["detail"]
    assert [a["outcome"] for a in c["tasks"][0]["attempts"]] == ["failed", "failed"]
    assert bus.mission("m")["status"] == "failed"


def test_a_robot_that_dies_mid_action_is_replaced_and_nothing_completed_is_lost():
    bus = Bus(behaviour=lambda robot, name, args: (3.0, None) if name == "work" else (0.2, None))
    team(bus, 3)
    d = definition("Two", {"a": [{"name": "mark", "args": ["a"], "id": "a_done"}],
                           "b": [{"name": "work", "args": ["3"]}, {"name": "mark", "args": ["b"], "after": ["a_done"]}]})
    bus.submit(submit_text("m", {"Two": d}, [{"id": "c", "name": "Two", "lat": 60.0, "lng": 5.0}]))
    bus.run(bus.now + 1.0)
    b = composite(bus, "m", "c")["tasks"][1]
    victim = b["robot"]
    assert victim != "r0"  # keep the auctioneer alive in this test
    bus.kill(victim)
    died = bus.now
    bus.run(60, stop=finished("m"))
    c = composite(bus, "m", "c")
    assert bus.mission("m")["status"] == "completed"
    t = c["tasks"][1]
    assert [a["outcome"] for a in t["attempts"]] == ["lost", "completed"] and t["robot"] != victim
    assert t["attempts"][1]["awarded"] - died <= 3.0
    assert [args for _, _, name, args in bus.started if name == "mark" and args == ("a",)] == [("a",)]


def test_the_auctioneer_dies_and_the_next_robot_takes_over_running_nothing_twice():
    bus = Bus(behaviour=lambda robot, name, args: (2.0, None))
    team(bus, 3)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": f"c{i}", "name": "Solo", "lat": 60.0 + 0.001 * i, "lng": 5.0}
                                                 for i in range(3)]))
    bus.run(bus.now + 0.5)
    assert bus.leaders() == ["r0"]
    bus.kill("r0")
    died = bus.now
    bus.run(bus.now + 3.0, stop=lambda b: b.leaders() == ["r1"])
    assert bus.leaders() == ["r1"] and bus.now - died <= 3.0
    bus.run(60, stop=finished("m"))
    m = bus.mission("m")
    assert m["status"] == "completed"
    # the two survivors ran their sub-task once each; r0's was re-run by a survivor
    runs = [robot for _, robot, _, _ in bus.started]
    assert runs.count("r0") == 1 and len(runs) == 4
    assert bus.ledger()["term"] == 2


def test_progress_lost_with_the_old_leader_is_recovered_from_heartbeats():
    bus = Bus(behaviour=lambda robot, name, args: (1.0, None))
    team(bus, 2)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.001, "lng": 5.0}]))
    bus.run(bus.now + 0.3)
    assert composite(bus, "m", "c")["tasks"][0]["robot"] == "r1"
    bus.partitioned.add("r0")  # the leader hears nothing more: r1's completion is never seen by it
    bus.run(bus.now + 1.0)
    bus.kill("r0")
    bus.partitioned.clear()
    bus.run(30, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"
    assert [robot for _, robot, _, _ in bus.started] == ["r1"]  # not run twice


def test_a_robot_back_from_the_dead_is_fenced_off_its_reassigned_task():
    bus = Bus(behaviour=lambda robot, name, args: (5.0, None))
    team(bus, 3)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.002, "lng": 5.0}]))
    bus.run(bus.now + 0.5)
    t = composite(bus, "m", "c")["tasks"][0]
    assert t["robot"] == "r2"
    first_epoch = t["epoch"]
    bus.partitioned.add("r2")  # r2 goes silent (a network cut) but keeps running its action
    bus.run(bus.now + 2.5)
    t = bus.agents["r0"].leader.ledger["missions"]["m"]["composites"][0]["tasks"][0]
    assert t["robot"] == "r1" and t["epoch"] > first_epoch
    assert bus.agents["r2"].leader is not None  # alone, r2 elected itself (a higher term)
    bus.partitioned.clear()  # r2 comes back: the merged ledger tells it the task is no longer its own
    bus.run(bus.now + 0.5)
    assert bus.leaders() == ["r2"] and bus.ledger()["term"] == 2
    assert bus.agents["r2"].job is None
    assert any(n == "r2" and "no longer this robot's" in text for _, n, _, text in bus.log)
    bus.run(60, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"
    assert composite(bus, "m", "c")["tasks"][0]["attempts"][-1]["robot"] == "r1"


def test_cancel_stops_the_running_action():
    bus = Bus(behaviour=lambda robot, name, args: (30.0, None))
    team(bus, 2)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.0, "lng": 5.0}]))
    bus.run(bus.now + 0.5)
    runner = composite(bus, "m", "c")["tasks"][0]["robot"]
    assert runner in bus.running
    bus.submit(P.encode("tdl.cancel", mission="m"))
    bus.run(bus.now + 0.5)
    assert bus.mission("m")["status"] == "cancelled"
    assert runner not in bus.running and bus.agents[runner].job is None


def test_forged_and_stale_messages_change_nothing():
    bus = Bus(behaviour=lambda robot, name, args: (5.0, None))
    team(bus, 2)
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.0, "lng": 5.0}]))
    bus.run(bus.now + 0.5)
    before = composite(bus, "m", "c")["tasks"][0]
    key = "m/c/job"
    leader = bus.agents["r0"]
    # progress from the wrong robot, of a wrong epoch, an award of a stale term, a bid of no auction
    forged = [
        (P.REPORTS, P.encode("tdl.progress", robot="r9", key=key, epoch=before["epoch"], step=0, event="completed", time=1.0)),
        (P.REPORTS, P.encode("tdl.progress", robot=before["robot"], key=key, epoch=99, step=0, event="failed", time=1.0)),
        (P.AUCTION, P.encode("tdl.award", term=1, auction=1, robot="r1", key="m/c/job", epoch=1, steps=[])),
        (P.REPORTS, P.encode("tdl.bid", term=1, auction=999, robot="r1", costs={key: 0.0})),
        (P.MISSIONS, P.encode("tdl.cancel", mission="no-such-mission")),
    ]
    for topic, text in forged:
        bus._effects("intruder", [])
        for n in bus.agents:
            bus._at(bus.now, ("deliver", n, topic, text))
    bus.run(bus.now + 0.3)
    after = composite(bus, "m", "c")["tasks"][0]
    assert (after["status"], after["robot"], after["epoch"], after["done"]) == \
           (before["status"], before["robot"], before["epoch"], before["done"])
    # a leader of an older term is ignored once a newer term is known
    for a in bus.agents.values():
        a.term = 5
    stale = P.decode(P.encode("tdl.call", term=1, auction=1, items=[{"key": key, "actions": [["work", 1]]}]))
    assert bus.agents["r1"].handle(P.AUCTION, stale, bus.now) == []
    assert leader.leader is not None


@pytest.mark.parametrize("text, why", [
    ("not json", "not JSON"),
    ('{"schema": "tdl.bid", "version": 1, "term": 1, "auction": 1, "robot": "a", "costs": {}, "robot": "b"}',
     "duplicate key"),
    ('{"schema": "tdl.bid", "version": 1, "term": 1, "auction": 1, "robot": "a", "costs": {"k": NaN}}',
     "not a JSON number"),
    ('{"schema": "tdl.nope", "version": 1}', "unknown schema"),
    ('{"schema": "tdl.bid", "version": 7, "term": 1, "auction": 1, "robot": "a", "costs": {}}', "not supported"),
    ('{"schema": "tdl.bid", "version": 1, "term": -1, "auction": 1, "robot": "a", "costs": {}}', "term"),
    ('{"schema": "tdl.bid", "version": 1, "term": 1, "auction": 1, "robot": "a", "costs": {"k": -3}}', "costs.k"),
    ('[1, 2]', "JSON object"),
    ('[' * 100000 + ']' * 100000, "not JSON"),
])
def test_malformed_messages_are_rejected_with_the_reason(text, why):
    with pytest.raises(P.ProtocolError, match=why):
        P.decode(text, P.REPORTS)


def test_a_message_on_the_wrong_topic_is_rejected():
    text = P.encode("tdl.award", term=1, auction=1, robot="a", key="m/c/t", epoch=1, steps=[])
    assert P.decode(text, P.AUCTION)["robot"] == "a"
    with pytest.raises(P.ProtocolError, match="does not belong"):
        P.decode(text, P.REPORTS)


def test_a_text_decoded_again_is_an_equal_message_of_its_own_and_the_memory_of_texts_is_bounded():
    """Robots in one process each decode every message: a text validated once is parsed plainly the
    next times (protocol._valid), and each robot still gets a message of its own to keep."""
    text = P.encode("tdl.award", term=1, auction=1, robot="a", key="m/c/t", epoch=1, steps=[{"name": "go", "args": [1]}])
    for robot in range(3):  # the first robot's decode validates; the others' parse plainly
        mine = P.decode("".join(list(text)), P.AUCTION)  # an equal text in a str of its own, as each delivery is
        assert mine["steps"] == [{"name": "go", "args": [1]}] and mine == P.decode(text)
        mine["steps"][0]["args"].append(f"changed by robot {robot}")
    bad = '{"schema": "tdl.bid", "version": 1, "term": 1, "auction": 1, "robot": "a", "costs": {}, "robot": "b"}'
    for _ in range(2):  # a rejected text is never remembered as valid
        with pytest.raises(P.ProtocolError, match="duplicate key"):
            P.decode(bad, P.REPORTS)
    for i in range(3 * P._VALID_MAX_ENTRIES):
        P.decode(P.encode("tdl.award", term=1, auction=i + 1, robot="a", key="m/c/t", epoch=1, steps=[]), P.AUCTION)
    assert len(P._valid) <= P._VALID_MAX_ENTRIES
    assert P._valid_bytes == sum(P._valid.values()) <= P._VALID_MAX_BYTES


def test_a_submit_missing_a_parameter_value_is_rejected():
    with pytest.raises(P.ProtocolError, match="no value for parameter"):
        P.decode(submit_text("m", {"Relay": RELAY}, [{"id": "c", "name": "Relay", "lat": 60.0}]), P.MISSIONS)


def test_thesis_method_allocates_too():
    bus = Bus()
    for i in range(3):
        bus.add(f"r{i}", MOVE, (60.0 + 0.001 * i, 5.0), method="thesis")
    bus.run(1.5)
    bus.submit(submit_text("m", {"Relay": RELAY}, [{"id": "c", "name": "Relay", "lat": 60.0, "lng": 5.0}]))
    bus.run(30, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"
    assert {t["robot"] for t in composite(bus, "m", "c")["tasks"]} == {"r0", "r1"}


def test_a_mission_submitted_before_any_auctioneer_exists_is_served():
    bus = Bus()
    for i in range(2):
        bus.add(f"r{i}", MOVE, (60.0 + 0.001 * i, 5.0))
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.0, "lng": 5.0}]))
    bus.run(0.2)
    assert bus.leaders() == []  # still listening before the election
    bus.run(30, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"


def test_ties_go_to_robots_in_name_order_and_real_differences_are_kept():
    import numpy as np

    from runtime.auctioneer import canonical_ties

    keys, robots = ["m/c/left", "m/c/right", "m/d/x"], ["a", "b", "c"]
    cost = np.array([[5.0, 5.0, 1.0], [5.0 + 1e-9, 5.0, 9.0], [7.0, 2.0, 9.0]])
    assert canonical_ties([("m/c/left", "b"), ("m/c/right", "a")], robots, keys, cost) == \
        [("m/c/left", "a"), ("m/c/right", "b")]  # a tie (within rounding): name order
    assert canonical_ties([("m/c/left", "a"), ("m/c/right", "c")], robots, keys, cost) == \
        [("m/c/left", "a"), ("m/c/right", "c")]  # c is really cheaper on the right: kept
    assert canonical_ties([("m/d/x", "a"), ("m/c/left", "b")], robots, keys, cost) == \
        [("m/c/left", "b"), ("m/d/x", "a")]  # swapping would cost more


def test_an_award_the_dead_auctioneer_never_published_is_adopted_not_run_twice():
    bus = Bus(behaviour=lambda robot, name, args: (3.0, None))
    team(bus, 3)
    leader = bus.agents["r0"].leader
    leader.STATE_INTERVAL = 1e9  # the leader publishes no ledger after the award ...
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.002, "lng": 5.0}]))
    bus.run(bus.now + 0.3)
    assert [robot for _, robot, _, _ in bus.started] == ["r2"]
    assert bus.mission("m") is None  # no ledger with the mission, let alone the award, went out
    bus.kill("r0")  # ... and dies
    bus.run(60, stop=finished("m"))
    t = composite(bus, "m", "c")["tasks"][0]
    assert bus.mission("m")["status"] == "completed"
    assert [robot for _, robot, _, _ in bus.started] == ["r2"]  # adopted from r2's heartbeat, run once
    assert t["attempts"][-1]["reason"] == "adopted from the robot's heartbeat"


def test_two_leaders_of_one_term_end_with_the_smaller_name_leading_and_one_ledger():
    """Two robots that elected themselves before they heard each other (slow DDS discovery): the
    smaller name keeps leading, merges the other's ledger, and never steps down itself."""
    bus = Bus(behaviour=lambda robot, name, args: (1.0, None))
    bus.add("r1", MOVE, (60.001, 5.0))
    bus.partitioned.add("r1")  # r1 hears nobody yet
    bus.add("r0", MOVE, (60.0, 5.0))
    bus.run(bus.now + 2.0)
    assert sorted(bus.leaders()) == ["r0", "r1"] and {a.term for a in bus.agents.values()} == {1}
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.001, "lng": 5.0}]))
    bus.run(bus.now + 0.3)  # only r0 hears the submit (r1 is still cut off)
    bus.partitioned.clear()
    bus.run(bus.now + 3.0)
    assert bus.leaders() == ["r0"]
    assert not [t for _, robot, _, t in bus.log if robot == "r0" and "stepping down" in t]
    assert [t for _, robot, _, t in bus.log if robot == "r1" and "stepping down" in t]
    bus.run(30, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"
    assert bus.ledger()["leader"] == "r0" and bus.ledger()["term"] == 1


def test_the_generated_parameter_defaults_are_the_runtimes():
    """generator/viewmodel.py writes each robot's task_allocation.yaml; runtime.agent.Timings is what
    a node without that file runs with: the two must not drift apart."""
    from generator.viewmodel import TASK_ALLOCATION_PARAMETERS as GEN

    d = Timings()
    runtime = {"heartbeat_period": d.heartbeat, "lost_timeout": d.lost, "election_delay": d.election,
               "bid_window": d.bid_window, "ack_timeout": d.ack, "action_timeout": d.action,
               "max_attempts": d.max_attempts}
    assert {k: GEN[k] for k in runtime} == runtime


def test_only_the_leader_and_its_successor_may_lead_and_load_the_allocation_library():
    """The task allocation node loads scipy (~0.9 s of CPU) ahead of need only where
    `Agent.may_lead` says so: the leader and the robot an election would pick if it were lost."""
    bus = Bus()
    for i, name in enumerate(("r2", "r0", "r3", "r1")):
        bus.add(name, MOVE, (60.0 + 0.001 * i, 5.0))
    assert not any(a.may_lead(bus.now) for a in bus.agents.values())  # none has heard the others yet
    bus.run(bus.now + 3.0)
    assert bus.leaders() == ["r0"]
    assert {n for n, a in bus.agents.items() if a.may_lead(bus.now)} == {"r0", "r1"}
    bus.kill("r0")
    bus.run(bus.now + 6.0)
    assert bus.leaders() == ["r1"]  # the successor took over, and the next successor is ready
    assert {n for n, a in bus.agents.items() if n not in bus.dead and a.may_lead(bus.now)} == {"r1", "r2"}


def test_a_member_preloading_the_library_says_so_and_a_simulation_waits_for_it():
    """The successor's preload (about a second of CPU) is in its heartbeat, and `tdl sim` submits
    its mission only once no robot is loading, so the import does not take the mission's CPU."""
    from types import SimpleNamespace

    from sim.cli import SimClient

    bus = Bus()
    for i, name in enumerate(("r0", "r1", "r2")):
        bus.add(name, MOVE, (60.0 + 0.001 * i, 5.0))
    preload = {"r1": "loading"}
    bus.agents["r1"].library_preload = lambda: preload["r1"]
    bus.run(bus.now + 3.0)
    assert bus.leaders() == ["r0"]

    def beats():
        return {name: P.decode(text) for (topic, name), text in bus.latched.items() if topic == P.ROBOTS}

    assert {n: b["allocator"] for n, b in beats().items()} == {"r0": "ready", "r1": "loading", "r2": None}
    assert not SimClient.allocator_ready(SimpleNamespace(robots=beats()))
    preload["r1"] = "ready"
    bus.run(bus.now + 2 * bus.timings.heartbeat)
    assert beats()["r1"]["allocator"] == "ready"
    assert SimClient.allocator_ready(SimpleNamespace(robots=beats()))


def test_an_auction_waits_for_the_allocation_library_without_blocking_the_robot():
    """The leader's allocation library (scipy) may still be loading when the first auction is due:
    the auction stays open, with its bids, and closes once it is loaded; meanwhile the leader keeps
    beating, so nobody declares it lost and no award is made on a stale clock."""
    bus = Bus()
    loaded = {"now": False}
    for i, name in enumerate(("r0", "r1")):
        bus.add(name, MOVE, (60.0 + 0.001 * i, 5.0))
    bus.agents["r0"].library_ready = lambda: loaded["now"]
    bus.run(bus.now + 3.0)
    assert bus.leaders() == ["r0"]
    bus.submit(submit_text("m", {"Solo": SOLO}, [{"id": "c", "name": "Solo", "lat": 60.0, "lng": 5.0}]))
    bus.run(bus.now + 4 * bus.timings.lost)  # far past the bid window and any ack timeout
    assert bus.leaders() == ["r0"]  # still leading: it kept beating
    assert bus.mission("m")["composites"][0]["status"] == "queued"
    assert not [t for _, _, _, t in bus.log if "award" in t]
    loaded["now"] = True
    bus.run(bus.now + 30, stop=finished("m"))
    assert bus.mission("m")["status"] == "completed"
    assert not [t for _, _, _, t in bus.log if "unacknowledged" in t or "stepping down" in t]
