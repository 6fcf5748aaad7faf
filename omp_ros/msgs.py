"""Conversions between messages and the core's numbers, with the checks that guard them.

Every ``*_from_msg`` raises BadMessage (with the reason) for a malformed or non-finite
message; nodes count and drop those, so nothing bad reaches a motor command.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import Image

from omp_control.errors import BadMessage

MAX_IMAGE_PIXELS = 4096 * 4096
UNIT_TOLERANCE = 1e-3  # [1] on |q|^2 of a received quaternion
CLOCK_TOLERANCE = 1.0  # [s] a message stamped further than this from the receiver's clock is dropped


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def checked_stamp(stamp: Time, clock_ns: int = 0) -> int:
    """stamp_ns of a received message's stamp, or BadMessage if it is no time at all or, when
    the receiver's clock runs (``clock_ns`` > 0), more than CLOCK_TOLERANCE off it: a stamp
    from the future would make every later message look old."""
    if stamp.sec < 0 or stamp.nanosec >= 1_000_000_000:
        raise BadMessage(f"stamp {stamp.sec} s {stamp.nanosec} ns is no time (negative, or nanosec >= 1e9)")
    ns = stamp_ns(stamp)
    if clock_ns > 0 and abs(ns - clock_ns) > CLOCK_TOLERANCE * 1e9:
        raise BadMessage(f"stamp {ns} ns more than {CLOCK_TOLERANCE} s off the clock ({clock_ns} ns)")
    return ns


def received_stamp(node, msg) -> int:
    """checked_stamp of a message's header stamp against the receiving node's clock."""
    return checked_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)


def to_stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def finite(*values: float) -> tuple[float, ...]:
    """The values, or BadMessage if any is NaN or infinite."""
    for v in values:
        if not math.isfinite(v):
            raise BadMessage(f"non-finite value {v}")
    return values


def image_from_msg(msg: Image, shape: tuple[int, int] | None = None) -> np.ndarray:
    """A mono8 image as a (height, width) uint8 array (a view of the message's data)."""
    if msg.encoding != "mono8":
        raise BadMessage(f"encoding {msg.encoding!r}, expected mono8")
    h, w, step = msg.height, msg.width, msg.step
    if h == 0 or w == 0 or h * w > MAX_IMAGE_PIXELS:
        raise BadMessage(f"image size {w}x{h} out of range")
    if step < w:
        raise BadMessage(f"step {step} < width {w} (1 byte a pixel)")
    if h * step != len(msg.data):
        raise BadMessage(f"height * step = {h * step} != {len(msg.data)} bytes of data")
    if shape is not None and (h, w) != shape:
        raise BadMessage(f"image size {w}x{h}, expected {shape[1]}x{shape[0]}")
    data = np.frombuffer(msg.data, dtype=np.uint8).reshape(h, step)
    return data[:, :w]


def image_to_msg(image: np.ndarray, stamp: int, frame_id: str) -> Image:
    msg = Image()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width = image.shape
    msg.encoding = "mono8"
    msg.is_bigendian = 0
    msg.step = image.shape[1]
    msg.data = image.tobytes()
    return msg


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by yaw [rad] about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def checked_yaw(x: float, y: float, z: float, w: float) -> float:
    """The yaw [rad] of a received orientation, or BadMessage unless it is a finite unit quaternion."""
    finite(x, y, z, w)
    norm2 = x * x + y * y + z * z + w * w
    if not abs(norm2 - 1.0) <= UNIT_TOLERANCE:
        raise BadMessage(f"orientation ({x}, {y}, {z}, {w}) is not a unit quaternion (|q|^2 = {norm2})")
    return quaternion_to_yaw(x, y, z, w)


def diagnostic(stamp: int, name: str, ok: bool, message: str):
    """A DiagnosticArray with one status: OK, or WARN with the cause."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    array = DiagnosticArray()
    array.header.stamp = to_stamp(stamp)
    level = DiagnosticStatus.OK if ok else DiagnosticStatus.WARN
    array.status = [DiagnosticStatus(level=level, name=name, message=message, hardware_id="omp_backstepping")]
    return array
