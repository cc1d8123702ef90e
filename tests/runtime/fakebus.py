"""An in-memory bus with a fake clock for N-agent scenario tests of the pure runtime.

Every message goes through `protocol.decode` as on the real topics; latched topics keep each
publisher's last message (STATE, ROBOTS) or every message (MISSIONS) for late joiners. Actions are
simulated: `behaviour(robot, name, args)` returns (duration, result-or-exception-text); the bus
calls `action_done` when the duration has passed on the fake clock.
"""

from __future__ import annotations

import heapq
import itertools

from runtime import protocol as P
from runtime.agent import Agent, CancelAction, Log, Publish, StartAction, Timings

LATCHED_LAST = (P.ROBOTS, P.STATE)


class Bus:
    def __init__(self, timings: Timings | None = None, behaviour=None, latency: float = 0.002):
        self.now = 0.0
        self.timings = timings or Timings()
        self.agents: dict[str, Agent] = {}
        self.dead: set[str] = set()
        self.partitioned: set[str] = set()
        self.queue: list = []
        self.counter = itertools.count()
        self.latched: dict[tuple[str, str], str] = {}
        self.missions_log: list[str] = []
        self.behaviour = behaviour or (lambda robot, name, args: (1.0, None))
        self.running: dict[str, tuple] = {}  # robot -> (name, args, token)
        self.tokens = itertools.count(1)
        self.log: list[tuple[float, str, str, str]] = []
        self.started: list[tuple[float, str, str, tuple]] = []  # (time, robot, action, args)
        self.published: list[tuple[str, dict]] = []
        self.latency = latency

    # ------------------------------------------------------------ agents
    def add(self, name: str, actions: dict, position=None, method="default") -> Agent:
        a = Agent(name, {k: tuple(v) for k, v in actions.items()}, timings=self.timings, method=method,
                  incarnation=f"{name}-{len(self.agents)}-{self.now}")
        a.position = position
        a.ready(True)
        self.agents[name] = a
        self.dead.discard(name)
        # a late joiner receives what is latched
        for (topic, _), text in list(self.latched.items()):
            self._at(self.now + self.latency, ("deliver", name, topic, text))
        for text in self.missions_log:
            self._at(self.now + self.latency, ("deliver", name, P.MISSIONS, text))
        return a

    def kill(self, name: str) -> None:
        """The robot's process dies: nothing more from or to it."""
        self.dead.add(name)
        self.running.pop(name, None)

    def submit(self, text: str) -> None:
        self.missions_log.append(text)
        for n in self.agents:
            self._at(self.now + self.latency, ("deliver", n, P.MISSIONS, text))

    # ------------------------------------------------------------ the loop
    def _at(self, when: float, event) -> None:
        heapq.heappush(self.queue, (when, next(self.counter), event))

    def _effects(self, name: str, effects: list) -> None:
        for e in effects:
            if isinstance(e, Publish):
                msg = P.decode(e.text, e.topic)  # what we send must validate
                self.published.append((e.topic, msg))
                if e.topic in LATCHED_LAST:
                    self.latched[(e.topic, name)] = e.text
                for n in self.agents:
                    if n in self.partitioned and n != name or name in self.partitioned and n != name:
                        continue
                    self._at(self.now + self.latency, ("deliver", n, e.topic, e.text))
            elif isinstance(e, StartAction):
                token = next(self.tokens)
                duration, result = self.behaviour(name, e.name, e.args)
                self.running[name] = (e.name, e.args, token)
                self.started.append((self.now, name, e.name, e.args))
                if e.timeout is not None and duration > e.timeout:
                    self._at(self.now + e.timeout, ("timeout", name, token))
                else:
                    self._at(self.now + duration, ("done", name, token, result))
            elif isinstance(e, CancelAction):
                if name in self.running:
                    _, _, token = self.running.pop(name)
                    self._at(self.now, ("done", name, token, "cancelled"))
            elif isinstance(e, Log):
                self.log.append((self.now, name, e.level, e.text))

    def run(self, until: float, step: float = 0.05, stop=None) -> None:
        next_tick = self.now
        while self.now < until:
            if stop is not None and stop(self):
                return
            if self.queue and self.queue[0][0] <= next_tick:
                when, _, event = heapq.heappop(self.queue)
                self.now = max(self.now, when)
                self._dispatch(event)
                continue
            self.now = next_tick
            for n, a in list(self.agents.items()):
                if n not in self.dead:
                    self._effects(n, a.tick(self.now))
            next_tick = self.now + step

    def _dispatch(self, event) -> None:
        kind, name = event[0], event[1]
        if name in self.dead:
            return
        a = self.agents[name]
        if kind == "deliver":
            _, _, topic, text = event
            self._effects(name, a.handle(topic, P.decode(text, topic), self.now))
        elif kind == "done":
            _, _, token, result = event
            cur = self.running.get(name)
            if result == "cancelled":
                self._effects(name, a.action_done(self.now, None, "cancelled"))
                return
            if cur is None or cur[2] != token:
                return
            del self.running[name]
            error = result if isinstance(result, str) else None
            self._effects(name, a.action_done(self.now, None if error else result, error))
        elif kind == "timeout":
            _, _, token = event
            cur = self.running.get(name)
            if cur is None or cur[2] != token:
                return
            del self.running[name]
            self._effects(name, a.action_done(self.now, None, None, timed_out=True))

    # ------------------------------------------------------------ reading the outcome
    def ledger(self) -> dict:
        best = None
        for (topic, _), text in self.latched.items():
            if topic == P.STATE:
                m = P.decode(text)
                if best is None or (m["term"], m["seq"]) > (best["term"], best["seq"]):
                    best = m
        return best

    def mission(self, mid: str) -> dict | None:
        led = self.ledger()
        return None if led is None else led["missions"].get(mid)

    def leaders(self) -> list[str]:
        return [n for n, a in self.agents.items() if a.leader is not None and n not in self.dead]


def submit_text(mission: str, definitions: dict, entries: list[dict], **extra) -> str:
    return P.encode("tdl.submit", mission=mission, definitions=definitions, composite_tasks=entries, **extra)


def definition(name: str, tasks: dict[str, list[dict]], parameters=("lat", "lng")) -> dict:
    """A composite-task definition as tasks.json has it: tasks = {task: [action ref, ...]}."""
    return {"name": name, "parameters": list(parameters),
            "tasks": [{"name": t, "actions": [dict({"after": [], "args": [], "positional": []}, **a) for a in acts]}
                      for t, acts in tasks.items()]}
