"""Benchmark of the allocation methods against the proven optimum (issue 5).

For 30 seeds of (48, 60, 90) robots x 20 composite tasks and (144, 180, 270)
robots x 60 composite tasks (3 sub-tasks each, 5 robot types, 8 actions) it
measures, for ``thesis`` (the baseline, same process, same instances),
``default``, and ``default`` with the ILP switched off (the heuristic alone):

* how often the served count equals the optimum's;
* the cost gap to the optimum, mean and 90th percentile, where the counts are equal;
* wall time per instance.

The optimum comes from ``method="optimal"`` with a long time limit, computed
first in worker processes (not timed); an instance whose optimality is not
proven is reported and left out of the gaps.  Then 1000 robots x 300 tasks is
timed (and a scarce 700 x 300 for the heuristic's certificate).

    .venv/bin/python bench/bench_allocation.py [--seeds 30] [--jobs 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import runtime.allocation.allocator as allocator  # noqa: E402
from runtime.allocation import allocate, check_allocation  # noqa: E402
from runtime.allocation.random_instances import random_instance  # noqa: E402

CONFIGS = [(48, 20), (60, 20), (90, 20), (144, 60), (180, 60), (270, 60)]
SUBTASKS, TYPES, ACTIONS = 3, 5, 8


@dataclass(frozen=True)
class Run:
    served: int
    cost: float
    seconds: float


def instance(seed: int, robots: int, tasks: int):
    return random_instance(seed, robots, tasks, subtasks=SUBTASKS, n_types=TYPES, n_actions=ACTIONS)


def reference(job: tuple[int, int, int]) -> tuple[int, float, bool]:
    """The optimum (served, cost, proven) of one instance."""
    seed, robots, tasks = job
    result = allocate(*instance(seed, robots, tasks), method="optimal", time_limit=300)
    proven = result.lower_bound is not None and result.lower_bound >= result.total_cost * (1 - 1e-9) - 1e-6
    return result.served, result.total_cost, proven and result.served_upper_bound == result.served


def measure(robots_, tasks_, method: str, time_limit: float | None, heuristic_only: bool = False) -> Run:
    saved = allocator.ILP_MAX_PAIRS
    if heuristic_only:
        allocator.ILP_MAX_PAIRS = -1
    try:
        start = time.perf_counter()
        result = allocate(robots_, tasks_, method=method, time_limit=time_limit)
        seconds = time.perf_counter() - start
    finally:
        allocator.ILP_MAX_PAIRS = saved
    problems = check_allocation(robots_, tasks_, result)
    assert not problems, problems
    return Run(result.served, result.total_cost, seconds)


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def summarise(runs: list[Run], refs: list[tuple[int, float, bool]]) -> dict[str, float]:
    pairs = [(run, ref) for run, ref in zip(runs, refs) if ref[2]]
    equal = [(run, ref) for run, ref in pairs if run.served == ref[0]]
    gaps = [100 * (run.cost - ref[1]) / ref[1] if ref[1] > 0 else 0.0 for run, ref in equal]
    return {
        "equal": 100 * len(equal) / len(pairs) if pairs else float("nan"),
        "fewer": sum(run.served < ref[0] for run, ref in pairs),
        "mean_gap": statistics.fmean(gaps) if gaps else float("nan"),
        "p90_gap": pct(gaps, 90),
        "max_gap": max(gaps) if gaps else float("nan"),
        "time": statistics.fmean(r.seconds for r in runs),
        "time_max": max(r.seconds for r in runs),
        "cost": statistics.fmean(r.cost for r in runs),
        "served": statistics.fmean(r.served for r in runs),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--jobs", type=int, default=2, help="processes for the (untimed) optimum")
    parser.add_argument("--time-limit", type=float, default=None, help="default's budget (library default if unset)")
    parser.add_argument("--large-repeats", type=int, default=5)
    args = parser.parse_args(argv)
    seeds = list(range(args.seeds))

    jobs = [(seed, r, c) for r, c in CONFIGS for seed in seeds]
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        optimum = dict(zip(jobs, pool.map(reference, jobs)))
    print(
        f"optimum of {len(jobs)} instances by ILP in {time.perf_counter() - started:.0f} s (not part of any timing)\n"
    )

    limit = args.time_limit
    header = (
        f"{'robots x tasks':>15} {'method':<16} {'served':>7} {'=opt%':>6} {'fewer':>5} "
        f"{'gap mean%':>9} {'gap p90%':>8} {'gap max%':>8} {'time ms':>8} {'max ms':>7}"
    )
    print(header)
    print("-" * len(header))
    all_summary: dict[tuple[int, int, str], dict[str, float]] = {}
    unproven = 0
    for r, c in CONFIGS:
        refs = [optimum[(seed, r, c)] for seed in seeds]
        unproven += sum(not ref[2] for ref in refs)
        runs: dict[str, list[Run]] = {"thesis": [], "default": [], "heuristic only": []}
        for seed in seeds:
            robots_, tasks_ = instance(seed, r, c)
            runs["thesis"].append(measure(robots_, tasks_, "thesis", None))
            runs["default"].append(measure(robots_, tasks_, "default", limit))
            runs["heuristic only"].append(measure(robots_, tasks_, "default", limit, heuristic_only=True))
        opt_served = statistics.fmean(ref[0] for ref in refs)
        print(
            f"{f'{r} x {c}':>15} {'optimum (ILP)':<16} {opt_served:>7.2f} {'':>6} {'':>5} {'':>9} {'':>8} {'':>8} {'':>8} {'':>7}"
        )
        for method, method_runs in runs.items():
            s = summarise(method_runs, refs)
            all_summary[(r, c, method)] = s
            print(
                f"{'':>15} {method:<16} {s['served']:>7.2f} {s['equal']:>6.1f} {s['fewer']:>5d} "
                f"{s['mean_gap']:>9.2f} {s['p90_gap']:>8.2f} {s['max_gap']:>8.2f} {1000 * s['time']:>8.1f} {1000 * s['time_max']:>7.0f}"
            )
        d, t = all_summary[(r, c, "default")], all_summary[(r, c, "thesis")]
        print(
            f"{'':>15} {'default/thesis':<16} cost x{d['cost'] / t['cost']:.3f}, served x{d['served'] / t['served']:.3f}, time x{d['time'] / t['time']:.1f}"
        )
    if unproven:
        print(f"\n{unproven} instance(s) without a proven optimum were left out of the comparisons")

    print("\n1000 robots x 300 composite tasks x 3 sub-tasks (best and median of repeats, after one warm-up)")
    large = []
    for label, (r, c) in (("1000 x 300", (1000, 300)), ("700 x 300 (scarce)", (700, 300))):
        robots_, tasks_ = instance(0, r, c)
        for method in ("thesis", "default"):
            allocate(robots_, tasks_, method=method, time_limit=limit)  # warm-up (imports, caches)
            times, result = [], None
            for _ in range(args.large_repeats):
                start = time.perf_counter()
                result = allocate(robots_, tasks_, method=method, time_limit=limit)
                times.append(time.perf_counter() - start)
            assert result is not None and not check_allocation(robots_, tasks_, result)
            large.append((label, method, result, times))
    base = {label: res for label, method, res, _ in large if method == "thesis"}
    base_t = {label: min(t) for label, method, _, t in large if method == "thesis"}
    for label, method, result, times in large:
        gap = (
            f"{100 * (result.total_cost - result.lower_bound) / result.lower_bound:.2f}% above its proven lower bound"
            if result.lower_bound
            else "no bound"
        )
        upper = f" (upper bound {result.served_upper_bound})" if result.served_upper_bound is not None else ""
        print(
            f"  {label:<20} {method:<8} best {1000 * min(times):7.1f} ms, median {1000 * statistics.median(times):7.1f} ms; "
            f"served {result.served}{upper}, cost {result.total_cost / 1000:.1f} km, {gap}"
        )
        if method != "thesis":
            b = base[label]
            print(
                f"  {'':<20} {'':<8} vs thesis: time x{min(times) / base_t[label]:.2f}, "
                f"served {result.served} vs {b.served}, cost x{result.total_cost / b.total_cost:.3f}"
            )

    print("\nTargets (issue 5):")
    scarce = [(48, 20), (144, 60)]
    equal_share = statistics.fmean(all_summary[(r, c, "default")]["equal"] for r, c in CONFIGS)
    worst_scarce = max(all_summary[(r, c, "default")]["mean_gap"] for r, c in scarce)
    worst_other = max(all_summary[(r, c, "default")]["mean_gap"] for r, c in CONFIGS if (r, c) not in scarce)
    all_servable = [
        100 * (run_cost - ref[1]) / ref[1]
        for (seed, r, c), ref in optimum.items()
        if ref[2] and ref[0] == c
        for run_cost in [allocate(*instance(seed, r, c), time_limit=limit).total_cost]
    ]
    large_default = [min(t) for label, method, _, t in large if label == "1000 x 300" and method == "default"][0]
    checks = [
        (f"served = optimum on >= 95% of instances: {equal_share:.1f}%", equal_share >= 95),
        (f"mean cost gap <= 6% in the scarce case: worst {worst_scarce:.2f}%", worst_scarce <= 6),
        (f"mean cost gap <= 1% otherwise: worst {worst_other:.2f}%", worst_other <= 1),
        (
            f"0% gap when all are servable: max {max(all_servable, default=0):.4f}% over {len(all_servable)} instances",
            max(all_servable, default=0) <= 1e-6,
        ),
        (f"1000 x 300 x 3 in <= 250 ms: {1000 * large_default:.0f} ms", large_default <= 0.25),
    ]
    for text, ok in checks:
        print(f"  [{'PASS' if ok else 'FAIL'}] {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
