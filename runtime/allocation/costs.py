"""Cost models: how much it costs a robot to perform a sub-task.

A cost model is any callable ``(robots, composite_tasks) -> array`` returning
either one cost per (robot, composite task) — shape ``(R, C)``, the same cost
for every sub-task of a composite task, which is what the thesis uses — or one
cost per (robot, sub-task) with the sub-tasks of all composite tasks laid end to
end in order — shape ``(R, K)`` with ``K`` the total number of sub-tasks.  (The
two shapes only coincide when every composite task has one sub-task, and then
they mean the same thing.)

Costs must be ``>= 0``; ``+inf`` means "this robot cannot do that" (e.g. it is
outside a geofence) and is treated exactly like a missing capability.  NaN or
negative costs are rejected, because "maximise served tasks, then minimise
cost" needs costs that are bounded below.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .model import CompositeTask, Robot

CostModel = Callable[[Sequence[Robot], Sequence[CompositeTask]], np.ndarray]

EARTH_RADIUS_M = 6_371_008.8
"""Mean Earth radius (IUGG), in metres."""


def haversine_m(lat1: np.ndarray, lng1: np.ndarray, lat2: np.ndarray, lng2: np.ndarray) -> np.ndarray:
    """Great-circle distance in metres between points given in degrees (broadcasts)."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dp = p2 - p1
    dl = np.radians(lng2) - np.radians(lng1)
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def _unit_vectors(lat_deg: np.ndarray, lng_deg: np.ndarray) -> np.ndarray:
    lat, lng = np.radians(lat_deg), np.radians(lng_deg)
    return np.stack([np.cos(lat) * np.cos(lng), np.cos(lat) * np.sin(lng), np.sin(lat)], axis=-1)


def geodesic_cost(robots: Sequence[Robot], composite_tasks: Sequence[CompositeTask]) -> np.ndarray:
    """The default cost: great-circle distance (metres) from each robot to each composite task.

    The thesis bids ``-distance``; minimising total distance is the same thing.
    Returns shape ``(R, C)``.  Computed from the straight chord between unit
    vectors (``d = 2R asin(chord / 2)``, exact on the sphere and equal to the
    haversine formula) because that needs trigonometry per point, not per pair.
    """
    a = _unit_vectors(np.array([r.lat for r in robots], dtype=float), np.array([r.lng for r in robots], dtype=float))
    b = _unit_vectors(
        np.array([t.lat for t in composite_tasks], dtype=float),
        np.array([t.lng for t in composite_tasks], dtype=float),
    )
    a, b = a.reshape(-1, 3), b.reshape(-1, 3)
    chord2 = np.zeros((len(a), len(b)))
    for axis in range(3):
        chord2 += np.subtract.outer(a[:, axis], b[:, axis]) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.minimum(np.sqrt(chord2) / 2, 1.0))
