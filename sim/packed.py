"""Messages the bridge sends many times a second, serialised once and then patched in place.

Building a nav_msgs/Odometry in Python and handing it to `Publisher.publish` costs ~180 µs more
than publishing the same message already serialised (measured here: 265 against 82 µs of CPU per
publish with no subscriber). rclpy publishes `bytes` as they are (`publish_raw`), so the bridge
keeps one serialised message per topic and writes only the fields that change (a stamp, a pose,
a twist) at their offsets. The offsets are found, not assumed: every field to patch is set to a
sentinel value, the message is serialised, and each sentinel must occur exactly once.
"""

from __future__ import annotations

import struct

# Sentinels: bit patterns that do not occur in an otherwise empty message.
_DOUBLE_SENTINEL = 1.2345678901234567e-123
_INT_SENTINEL = 0x5A3C0F00


class Packed:
    """One serialised message of type `kind`, with the fields `fields` ({"a.b.c": "d" | "i" | "I"},
    struct codes) writable by `pack(*values)`, in the order given. `setup(msg)` sets the fields that
    never change (frame ids) before serialising."""

    def __init__(self, kind, fields: dict[str, str], setup=None) -> None:
        from rclpy.serialization import serialize_message

        msg = kind()
        if setup is not None:
            setup(msg)
        sentinels = []
        for i, (path, code) in enumerate(fields.items()):
            value = _DOUBLE_SENTINEL * (1 + i) if code == "d" else _INT_SENTINEL + i
            _set(msg, path, value)
            sentinels.append((code, value))
        raw = serialize_message(msg)
        order = "<" if raw[1] == 1 else ">"  # the CDR encapsulation header: 0x0001 little endian
        self.offsets = []
        for (path, _), (code, value) in zip(fields.items(), sentinels):
            pattern = struct.pack(order + code, value)
            at = raw.find(pattern)
            if at < 0 or raw.find(pattern, at + 1) >= 0:
                raise ValueError(f"cannot locate {kind.__name__}.{path} in its serialised form")
            self.offsets.append(at)
        self._codes = [struct.Struct(order + c) for c in fields.values()]
        self.buf = bytearray(raw)

    def pack(self, *values) -> bytes:
        buf = self.buf
        for s, at, v in zip(self._codes, self.offsets, values):
            s.pack_into(buf, at, v)
        return bytes(buf)


def _set(msg, path: str, value) -> None:
    *parents, last = path.split(".")
    for name in parents:
        msg = getattr(msg, name)
    setattr(msg, last, value)


ODOMETRY_FIELDS = {
    "header.stamp.sec": "i", "header.stamp.nanosec": "I",
    "pose.pose.position.x": "d", "pose.pose.position.y": "d",
    "pose.pose.orientation.z": "d", "pose.pose.orientation.w": "d",
    "twist.twist.linear.x": "d", "twist.twist.linear.y": "d", "twist.twist.angular.z": "d",
}
CLOCK_FIELDS = {"clock.sec": "i", "clock.nanosec": "I"}


def odometry(kind, frame_id: str, child_frame_id: str) -> Packed:
    """An Odometry with its frames; pack(sec, nanosec, x, y, qz, qw, vx, vy, wz)."""
    def frames(m):
        m.header.frame_id, m.child_frame_id = frame_id, child_frame_id

    return Packed(kind, ODOMETRY_FIELDS, frames)
