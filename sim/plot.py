"""A PNG of the field seen from above: trajectories, task positions and the ball (for --record).

numpy and zlib only (no plotting library): lines are drawn as dense dots.
"""

from __future__ import annotations

import csv
import struct
import zlib
from pathlib import Path

import numpy as np

from .world import FIELD_LENGTH, FIELD_WIDTH, GOAL_WIDTH

PX_PER_M = 30
MARGIN = 1.0
COLORS = [(230, 60, 60), (60, 120, 240), (250, 160, 30), (170, 60, 200), (40, 200, 200), (240, 240, 60)]


def write_png(path: Path, rgb: np.ndarray) -> None:
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].astype(np.uint8).tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    path.write_bytes(png)


class Canvas:
    def __init__(self) -> None:
        self.w = int((FIELD_LENGTH + 2 * MARGIN) * PX_PER_M)
        self.h = int((FIELD_WIDTH + 2 * MARGIN) * PX_PER_M)
        self.img = np.zeros((self.h, self.w, 3), dtype=np.uint8)
        self.img[:] = (40, 130, 50)

    def px(self, x: float, y: float) -> tuple[int, int]:
        return int((x + FIELD_LENGTH / 2 + MARGIN) * PX_PER_M), int((FIELD_WIDTH / 2 + MARGIN - y) * PX_PER_M)

    def dot(self, x: float, y: float, color, r: int = 1) -> None:
        cx, cy = self.px(x, y)
        self.img[max(0, cy - r):min(self.h, cy + r + 1), max(0, cx - r):min(self.w, cx + r + 1)] = color

    def line(self, a, b, color, r: int = 1) -> None:
        n = max(2, int(np.hypot(b[0] - a[0], b[1] - a[1]) * PX_PER_M * 2))
        for t in np.linspace(0, 1, n):
            self.dot(a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, color, r)

    def field(self) -> None:
        white = (235, 235, 235)
        hl, hw = FIELD_LENGTH / 2, FIELD_WIDTH / 2
        for a, b in (((-hl, -hw), (hl, -hw)), ((hl, -hw), (hl, hw)), ((hl, hw), (-hl, hw)), ((-hl, hw), (-hl, -hw)),
                     ((0, -hw), (0, hw))):
            self.line(a, b, white)
        for x in (-hl, hl):
            self.line((x, -GOAL_WIDTH / 2), (x, GOAL_WIDTH / 2), (255, 255, 255), 3)


def read_trail(path: Path) -> list[tuple[float, float]]:
    with open(path) as f:
        return [(float(r["x"]), float(r["y"])) for r in csv.DictReader(f)]


def plot(folder: Path, tasks: list[tuple[str, float, float]], out: Path) -> Path:
    """Draw every trajectory_*.csv of `folder`, the task positions (label, x, y) and the ball."""
    c = Canvas()
    c.field()
    robots = sorted(p for p in folder.glob("trajectory_*.csv") if p.stem != "trajectory_ball")
    for i, path in enumerate(robots):
        pts = read_trail(path)
        color = COLORS[i % len(COLORS)]
        for a, b in zip(pts, pts[1:]):
            c.line(a, b, color)
        if pts:
            c.dot(*pts[0], color, 4)
            c.dot(*pts[-1], (0, 0, 0), 3)
    ball = folder / "trajectory_ball.csv"
    if ball.exists():
        pts = read_trail(ball)
        for a, b in zip(pts, pts[1:]):
            c.line(a, b, (255, 255, 255))
        if pts:
            c.dot(*pts[-1], (255, 255, 255), 4)
    for _, x, y in tasks:
        c.line((x - 0.3, y - 0.3), (x + 0.3, y + 0.3), (255, 0, 255), 1)
        c.line((x - 0.3, y + 0.3), (x + 0.3, y - 0.3), (255, 0, 255), 1)
    write_png(out, c.img)
    return out


def field_image(folder: Path) -> dict:
    """The empty field seen from above (folder/field.png) and its geographic bounds (folder/field.json):
    the web interface's offline base layer. Returns the bounds record."""
    import json

    from .world import field_to_geo

    c = Canvas()
    c.field()
    c.dot(0.0, 0.0, (235, 235, 235), 2)
    folder.mkdir(parents=True, exist_ok=True)
    write_png(folder / "field.png", c.img)
    hl, hw = FIELD_LENGTH / 2 + MARGIN, FIELD_WIDTH / 2 + MARGIN
    south, west = field_to_geo(-hl, -hw)
    north, east = field_to_geo(hl, hw)
    from .world import M_PER_DEG_LAT

    record = {"bounds": [[south, west], [north, east]], "center": list(field_to_geo(0.0, 0.0)),
              "m_per_deg_lat": M_PER_DEG_LAT,  # field (x east, y north, metres) -> geo about the centre
              "size_m": [2 * hl, 2 * hw], "pixels": [c.w, c.h]}
    (folder / "field.json").write_text(json.dumps(record, indent=1))
    return record
