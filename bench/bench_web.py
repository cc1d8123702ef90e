"""Benchmark of the mission server: many viewers, robot updates at the simulation's rate, over real
ROS 2 and real websockets.

    .venv/bin/python bench/bench_web.py [--viewers 50] [--seconds 10]

A `tdl serve` process (the desk example's build) joins a ROS 2 domain of its own. A publisher
process (rclpy) plays robots: each publishes its tdl.robot heartbeat at a fixed rate, stamped with
the wall clock. This process connects the viewers (websockets clients on one asyncio loop) and
measures, per viewer, every robot update it receives:

- latency: receive time minus the heartbeat's stamp (publisher -> DDS -> server -> websocket);
- delivered: the share of (robot, seq) heartbeats each viewer saw (coalescing may merge two
  beats of one robot only if they arrive within one 20 ms flush);
- behind: whether any viewer was disconnected for falling behind, and the p95 of the last tenth of
  the run against the first (a queue that grows shows as a rising latency).

Scenarios: the football simulation's rate (4 robots, 8 Hz each: heartbeat 0.625 s of sim time at
5x) and a stress rate (20 robots at 10 Hz). Each with 1 viewer (the baseline, same run) and with
--viewers. Target (issue 10): p95 <= 50 ms with 50 viewers.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests" / "web")]

from webtools import TDL, Serve  # noqa: E402

PUBLISHER = r'''
import json, sys, time
import rclpy
from std_msgs.msg import String
from runtime import protocol as P
from runtime.node import TOPICS, _qos
robots, rate, seconds, tag = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
from runtime.dds import use_tdl_discovery  # noqa: E402

use_tdl_discovery()  # as every tdl process does
rclpy.init()
node = rclpy.create_node("bench_web_robots")
latched, depth, _ = TOPICS[P.ROBOTS]
pub = node.create_publisher(String, P.ROBOTS, _qos(latched, depth))
names = [f"{tag}r{i:02d}" for i in range(robots)]
print("ready", flush=True)
end = time.monotonic() + 20.0
while pub.get_subscription_count() == 0 and time.monotonic() < end:  # the server has discovered us
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(0.5)
start = time.monotonic()
seq = 0
period = 1.0 / rate
while time.monotonic() - start < seconds:
    seq += 1
    for i, n in enumerate(names):
        msg = P.message("tdl.robot", robot=n, state="busy", seq=seq, stamp=time.time(), term=1, role="member",
                        actions=[{"name": "goTo", "parameters": ["lat", "lng"]}],
                        position={"lat": 60.369 + i * 1e-5, "lng": 5.3507 + seq * 1e-7},
                        pose={"x": 0.0, "y": 0.0, "yaw": 0.1 * seq}, assignment=None, finished=[])
        pub.publish(String(data=json.dumps(msg)))
    rclpy.spin_once(node, timeout_sec=0)
    time.sleep(max(0.0, start + seq * period - time.monotonic()))
print("sent", seq, flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.shutdown()
'''


async def viewer(url: str, tag: str, stop: asyncio.Event, out: dict) -> None:
    from websockets.asyncio.client import connect

    lat: list[tuple[float, float]] = []  # (receive time, latency)
    seen: set = set()
    closed = None
    try:
        async with connect(url, max_size=None) as ws:
            while not stop.is_set():
                try:
                    text = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                now = time.time()
                m = json.loads(text)
                if m["type"] == "robots":
                    for r in m["robots"]:
                        if r["name"].startswith(tag) and (r["name"], r["seq"]) not in seen:
                            seen.add((r["name"], r["seq"]))
                            lat.append((now, now - r["stamp"]))
    except Exception as e:  # a disconnect is a result, not a crash of the benchmark
        closed = f"{type(e).__name__}: {e}"
    out.update(lat=lat, seen=seen, closed=closed)


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


async def scenario(serve: Serve, env: dict, viewers: int, robots: int, rate: float, seconds: float) -> dict:
    stop = asyncio.Event()
    tag = f"s{time.monotonic_ns() % 100000}"  # this scenario's robots (earlier ones stay in the server's view)
    results = [dict() for _ in range(viewers)]
    tasks = [asyncio.ensure_future(viewer(serve.ws_url, tag, stop, results[i])) for i in range(viewers)]
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(robots), str(rate), str(seconds), tag], env=env,
                           stdout=subprocess.PIPE, text=True)
    loop = asyncio.get_running_loop()
    out = await loop.run_in_executor(None, pub.communicate)
    sent = int(out[0].split("sent", 1)[1].split()[0]) if "sent" in out[0] else 0
    await asyncio.sleep(0.5)
    stop.set()
    await asyncio.gather(*tasks)
    all_lat = [l for r in results for _, l in r["lat"]]
    expected = sent * robots
    delivered = [len(r["seen"]) / expected if expected else 0.0 for r in results]
    first, last = [], []
    for r in results:
        if r["lat"]:
            t0, t1 = r["lat"][0][0], r["lat"][-1][0]
            span = max(1e-9, t1 - t0)
            first += [l for t, l in r["lat"] if t <= t0 + span / 10]
            last += [l for t, l in r["lat"] if t >= t1 - span / 10]
    return {"viewers": viewers, "robots": robots, "rate": rate, "updates": expected,
            "p50": pct(all_lat, 0.5) * 1000, "p95": pct(all_lat, 0.95) * 1000, "max": max(all_lat or [0]) * 1000,
            "delivered_min": min(delivered or [0]), "closed": sum(1 for r in results if r["closed"]),
            "p95_first": pct(first, 0.95) * 1000, "p95_last": pct(last, 0.95) * 1000}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--viewers", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-web-"))
    build = tmp / "build"
    r = subprocess.run([*TDL, "build", str(REPO / "examples" / "desk"), "-o", str(build)], capture_output=True,
                       text=True, cwd=str(REPO))
    if r.returncode:
        print(r.stdout + r.stderr)
        return 1
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.randint(1, 101)))
    serve = Serve(build, env, log=tmp / "serve.log")
    rows = []
    try:
        for robots, rate, label in ((4, 8.0, "football sim rate"), (20, 10.0, "stress")):
            for viewers in (1, args.viewers):
                res = asyncio.run(scenario(serve, env, viewers, robots, rate, args.seconds))
                res["label"] = label
                rows.append(res)
                print(f"  {label}: {viewers} viewer(s) done", file=sys.stderr, flush=True)
        with urllib.request.urlopen(serve.url + "/api/health", timeout=5) as h:
            health = json.loads(h.read())
    finally:
        serve.stop()
    load = os.getloadavg()
    print(f"\nbench_web: {args.seconds:g} s per scenario, load average {load[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'scenario':<20} {'viewers':>7} {'updates/s':>9} {'p50 ms':>7} {'p95 ms':>7} {'max ms':>7} "
          f"{'delivered':>9} {'p95 first/last 10%':>19} {'dropped':>7} {'p95 vs 1 viewer':>15}")
    base = {}
    for r in rows:
        if r["viewers"] == 1:
            base[r["label"]] = r["p95"]
        ratio = r["p95"] / base[r["label"]] if base.get(r["label"]) else float("nan")
        print(f"{r['label']:<20} {r['viewers']:>7} {r['robots'] * r['rate']:>9.0f} {r['p50']:>7.1f} {r['p95']:>7.1f} "
              f"{r['max']:>7.1f} {r['delivered_min'] * 100:>8.1f}% {r['p95_first']:>9.1f} / {r['p95_last']:<7.1f} "
              f"{r['closed']:>7} {ratio:>14.2f}x")
    print(f"server: {health['sent']} websocket messages sent, {health['dropped_clients']} clients dropped for "
          f"falling behind, {health['rejected_ros']} ROS messages rejected")
    for r in rows:
        if r["viewers"] == args.viewers:
            ok = r["p95"] <= 50 and r["delivered_min"] >= 0.999 and r["closed"] == 0
            print(f"target p95 <= 50 ms, every update, nobody behind, {args.viewers} viewers, {r['label']} "
                  f"({r['robots'] * r['rate']:.0f} updates/s): {'met' if ok else 'NOT met'} (p95 {r['p95']:.1f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
