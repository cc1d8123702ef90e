"""Properties over instances drawn by hypothesis (small enough for the brute force)."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from runtime.allocation import CompositeTask, Robot, SubTask, allocate, check_allocation
from runtime.allocation.costs import geodesic_cost

ACTIONS = ["a0", "a1", "a2", "a3"]
action_sets = st.frozensets(st.sampled_from(ACTIONS), min_size=1, max_size=3)
# A coarse grid makes equal distances (ties) common.
coordinate = st.integers(0, 4).map(lambda i: 48.0 + i * 0.001)


@st.composite
def instances(draw, max_robots: int = 7, max_tasks: int = 4):
    robots = tuple(
        Robot(f"r{i}", draw(coordinate), draw(coordinate), draw(action_sets), draw(st.booleans() | st.just(True)))
        for i in range(draw(st.integers(0, max_robots)))
    )
    tasks = tuple(
        CompositeTask(
            f"c{c}",
            "job",
            draw(coordinate),
            draw(coordinate),
            tuple(
                SubTask(f"s{j}", draw(st.frozensets(st.sampled_from(ACTIONS), min_size=1, max_size=2)))
                for j in range(draw(st.integers(1, 3)))
            ),
        )
        for c in range(draw(st.integers(0, max_tasks)))
    )
    return robots, tasks


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-7, abs_tol=1e-6)


common = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@common
@given(instances())
def test_every_method_is_valid(instance):
    robots, tasks = instance
    for method in ("thesis", "default", "optimal"):
        assert check_allocation(robots, tasks, allocate(robots, tasks, method=method)) == []


@common
@given(instances())
def test_default_is_the_optimum_and_never_worse_than_thesis(optimum, instance):
    robots, tasks = instance
    default = allocate(robots, tasks)
    thesis = allocate(robots, tasks, method="thesis")
    served, cost = optimum(robots, tasks)  # brute force (conftest.py)
    assert default.served == served and close(default.total_cost, cost)
    assert default.served >= thesis.served
    if default.served == thesis.served:
        assert default.total_cost <= thesis.total_cost + 1e-6
    assert default.served_upper_bound >= served
    assert default.lower_bound <= cost + 1e-6


@common
@given(instances(), st.data())
def test_more_robots_never_serve_fewer_tasks(instance, data):
    robots, tasks = instance
    if not robots:
        return
    i = data.draw(st.integers(0, len(robots) - 1))
    fewer = robots[:i] + robots[i + 1 :]
    busier = (
        robots[:i] + (Robot(robots[i].name, robots[i].lat, robots[i].lng, robots[i].actions, False),) + robots[i + 1 :]
    )
    full = allocate(robots, tasks).served
    assert allocate(fewer, tasks).served <= full
    assert allocate(busier, tasks).served <= full


@common
@given(instances(), st.randoms(use_true_random=False))
def test_robot_order_does_not_change_the_optimum(instance, rnd):
    robots, tasks = instance
    shuffled = list(robots)
    rnd.shuffle(shuffled)
    a, b = allocate(robots, tasks), allocate(tuple(shuffled), tasks)
    assert a.served == b.served and close(a.total_cost, b.total_cost)


@common
@given(instances(), st.floats(0.01, 100))
def test_scaling_costs_scales_the_total_only(instance, factor):
    robots, tasks = instance

    def scaled(rs, ts):
        return geodesic_cost(rs, ts) * factor

    plain, scaled_result = allocate(robots, tasks), allocate(robots, tasks, cost_model=scaled)
    assert plain.served == scaled_result.served
    assert math.isclose(scaled_result.total_cost, plain.total_cost * factor, rel_tol=1e-7, abs_tol=1e-6)
    assert check_allocation(robots, tasks, scaled_result, cost_model=scaled) == []
