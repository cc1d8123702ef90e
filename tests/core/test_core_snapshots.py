"""Data-driven tests: every case under data/ against its hand-reviewed `.expected` snapshot."""

from __future__ import annotations


def test_snapshot(snapshot_case, snapshots):
    snapshots.compare(snapshot_case)


def test_every_snapshot_has_a_case(snapshots):
    wanted = {snapshots.expected_path(c) for c in snapshots.cases()}
    found = set(snapshots.data.rglob("*.expected"))
    orphans = sorted(p.relative_to(snapshots.data).as_posix() for p in found - wanted)
    assert not orphans, f"snapshots without a case: {orphans}"
    assert len(wanted) >= 20  # the data set has not silently disappeared
