"""
Messages.

The builders every node and test uses, the conversions to the core's numbers with the checks that
guard them, and messages by type name (classes, decoding recorded bytes).

Every ``checked_*`` and ``*_from_msg`` raises BadMessage (with the reason) for a malformed,
non-finite or implausible message; nodes count and drop those, so nothing bad reaches a
motor command.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import importlib
import math
import struct
from typing import NamedTuple, Sequence, TYPE_CHECKING

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from omp_bag.errors import BagError
from omp_bag.typesupport import split
from omp_control.errors import BadMessage
from omp_control.model import body_to_world, world_to_body
from omp_perception.compass import roll_pitch
from omp_ros import topics
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, JointState
from visualization_msgs.msg import ImageMarker

if TYPE_CHECKING:  # a node imports neither mcap nor, unless it handles images, OpenCV
    from omp_bag.reader import BagMessage
    from omp_perception.camera import CameraParams

MAX_IMAGE_PIXELS = 4096 * 4096
UNIT_TOLERANCE = 1e-3  # [1] on |q|^2 of a received quaternion
# [s] a message stamped further than this from the receiver's clock is dropped
CLOCK_TOLERANCE = 1.0
PERIODS_STATUS = 'periods'  # a node's status name on /diagnostics ends so: its period counts


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def checked_stamp(stamp: Time, clock_ns: int = 0) -> int:
    """
    Return stamp_ns of a received message's stamp.

    BadMessage if it is no time at all or, when the receiver's clock runs (``clock_ns`` > 0),
    more than CLOCK_TOLERANCE off it: a stamp from the future would make every later message
    look old.
    """
    if stamp.sec < 0 or stamp.nanosec >= 1_000_000_000:
        raise BadMessage(
            f'stamp {stamp.sec} s {stamp.nanosec} ns is no time (negative, or nanosec >= 1e9)')
    ns = stamp_ns(stamp)
    if clock_ns > 0 and abs(ns - clock_ns) > CLOCK_TOLERANCE * 1e9:
        raise BadMessage(
            f'stamp {ns} ns more than {CLOCK_TOLERANCE} s off the clock ({clock_ns} ns)')
    return ns


def received_stamp(node, msg) -> int:
    """checked_stamp of a message's header stamp against the receiving node's clock (now_ns)."""
    return checked_stamp(msg.header.stamp, node.now_ns())


def to_stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def checked_finite(*values: float) -> tuple[float, ...]:
    """Return the values, or raise BadMessage if any is NaN or infinite."""
    for v in values:
        if not math.isfinite(v):
            raise BadMessage(f'non-finite value {v}')
    return values


def image_from_msg(msg: Image, shape: tuple[int, int] | None = None) -> np.ndarray:
    """
    Return an image's grey (height, width) uint8 array (mono8: a view of the message's data).

    Any encoding of omp_perception.line_detector.ENCODINGS, rows read by ``step``; ``shape``
    (height, width): the size the camera's calibration says.
    """
    from omp_perception.line_detector import grey_image, pixel_bytes  # OpenCV: only here
    size = pixel_bytes(msg.encoding)
    h, w, step = msg.height, msg.width, msg.step
    if h == 0 or w == 0 or h * w > MAX_IMAGE_PIXELS:
        raise BadMessage(f'image size {w}x{h} out of range')
    if step < w * size:
        raise BadMessage(f'step {step} < width {w} times {size} bytes a pixel ({msg.encoding})')
    if h * step != len(msg.data):
        raise BadMessage(f'height * step = {h * step} != {len(msg.data)} bytes of data')
    checked_size(h, w, shape)
    rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(h, step)
    return grey_image(rows, w, msg.encoding, bool(msg.is_bigendian))


def compressed_from_msg(
        msg: CompressedImage, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Return a CompressedImage's grey (height, width) uint8 array (JPEG or PNG)."""
    from omp_perception.line_detector import decompressed  # OpenCV: only here
    if not msg.data:
        raise BadMessage(f'compressed image ({msg.format!r}) without data')
    image = decompressed(bytes(msg.data), msg.format)
    checked_size(*image.shape, shape)
    return image


def checked_size(h: int, w: int, shape: tuple[int, int] | None) -> None:
    """Raise BadMessage unless an image of w x h [px] is of ``shape`` (height, width), if given."""
    if shape is not None and (h, w) != shape:
        raise BadMessage(f'image size {w}x{h}, expected {shape[1]}x{shape[0]}')


def image_to_msg(image: np.ndarray, stamp: int, frame_id: str, encoding: str = 'mono8') -> Image:
    """Return the Image of image_bytes (the same arguments) as a message."""
    return deserialize_message(image_bytes(image, stamp, frame_id, encoding), Image)


def compressed_to_msg(data: bytes, fmt: str, stamp: int, frame_id: str) -> CompressedImage:
    """Return the CompressedImage of encoded bytes in ``fmt`` ('mono8; jpeg compressed mono8')."""
    msg = CompressedImage()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.format = fmt
    msg.data = data
    return msg


def camera_info(camera: CameraParams, stamp: int, frame_id: str) -> CameraInfo:
    """Return the CameraInfo of a calibration (CameraInfoBytes) as a message."""
    return deserialize_message(CameraInfoBytes(camera, frame_id).encode(stamp), CameraInfo)


@dataclass(frozen=True)
class Intrinsics:
    """A validated CameraInfo: K row by row [px], the distortion model and its D."""

    k: tuple[float, ...]
    distortion_model: str
    d: tuple[float, ...]


def checked_camera_info(msg: CameraInfo, shape: tuple[int, int]) -> Intrinsics:
    """
    Return the intrinsics of a CameraInfo of the camera's size ``shape`` (height, width).

    BadMessage for another size, a focal length (K's fx, fy) that is not finite and > 0, a
    distortion model other than plumb_bob (5 numbers D) and rational_polynomial (8), or a D
    of another length or not finite.
    """
    if (msg.height, msg.width) != shape:
        raise BadMessage(
            f'camera_info size {msg.width}x{msg.height}, expected {shape[1]}x{shape[0]} '
            '(camera.width x camera.height)')
    k = tuple(float(v) for v in msg.k)
    fx, fy = k[0], k[4]
    if not (math.isfinite(fx) and math.isfinite(fy) and fx > 0.0 and fy > 0.0):
        raise BadMessage(f'camera_info K has fx = {fx}, fy = {fy}: each must be finite and > 0')
    if not all(math.isfinite(v) for v in k):
        raise BadMessage(f'camera_info K has a number that is not finite: {list(k)}')
    from omp_perception.camera import DISTORTION_MODELS  # OpenCV: only here
    models = {name: n for n, name in DISTORTION_MODELS.items()}
    if msg.distortion_model not in models:
        raise BadMessage(f'camera_info distortion model {msg.distortion_model!r} unsupported '
                         f"(one of {', '.join(models)})")
    d = tuple(float(v) for v in msg.d)
    if len(d) != models[msg.distortion_model] or not all(math.isfinite(v) for v in d):
        raise BadMessage(f'camera_info D of {msg.distortion_model} must be '
                         f'{models[msg.distortion_model]} finite numbers, got {list(d)}')
    return Intrinsics(k, msg.distortion_model, d)


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by yaw [rad] about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion(yaw: float) -> Quaternion:
    """Return the orientation of a heading yaw [rad] (a rotation about z)."""
    x, y, z, w = yaw_to_quaternion(yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def checked_yaw(x: float, y: float, z: float, w: float) -> float:
    """
    Return the yaw [rad] of a received orientation.

    BadMessage unless it is a finite unit quaternion.
    """
    checked_finite(x, y, z, w)
    norm2 = x * x + y * y + z * z + w * w
    if not abs(norm2 - 1.0) <= UNIT_TOLERANCE:
        raise BadMessage(
            f'orientation ({x}, {y}, {z}, {w}) is not a unit quaternion (|q|^2 = {norm2})')
    return quaternion_to_yaw(x, y, z, w)


def checked_orientation(msg: Imu) -> tuple[float, float]:
    """
    Return the yaw [rad] of an Imu's orientation and its variance [rad^2].

    BadMessage if the IMU gives no orientation (orientation_covariance[0] = -1, REP 145), it
    is not a finite unit quaternion, or its yaw variance (orientation_covariance[8]) is no
    variance (negative or not finite; 0 is REP 145's "unknown").
    """
    if msg.orientation_covariance[0] == -1.0:
        raise BadMessage('no orientation (orientation_covariance[0] = -1)')
    q = msg.orientation
    yaw = checked_yaw(q.x, q.y, q.z, q.w)
    variance = msg.orientation_covariance[8]
    if not (math.isfinite(variance) and variance >= 0.0):
        raise BadMessage(f'yaw variance orientation_covariance[8] = {variance} is no variance')
    return yaw, variance


def checked_gravity(msg: Imu) -> tuple[float, float, float]:
    """
    Return the linear acceleration [m/s^2] of an Imu (the gravity it reads at rest).

    BadMessage if it gives none (linear_acceleration_covariance[0] = -1, REP 145), or it is
    not finite or zero (no roll and pitch from it).
    """
    if msg.linear_acceleration_covariance[0] == -1.0:
        raise BadMessage('no linear acceleration (linear_acceleration_covariance[0] = -1)')
    a = msg.linear_acceleration
    gravity = checked_finite(a.x, a.y, a.z)
    roll_pitch(gravity)
    return gravity


def imu(stamp: int, frame_id: str, yaw: float, orientation_variance: Sequence[float],
        turn_rate: float | None = None,
        acceleration: Sequence[float] | None = None) -> Imu:
    """Return the sensor_msgs/Imu of imu_bytes (the same arguments) as a message."""
    return deserialize_message(
        imu_bytes(stamp, frame_id, yaw, orientation_variance, turn_rate, acceleration), Imu)


def diagnostic(stamp: int, name: str, ok: bool, message: str,
               values: dict | None = None) -> DiagnosticArray:
    """Return a DiagnosticArray with one status: OK, or WARN with the cause; ``values``: keys."""
    array = DiagnosticArray()
    array.header.stamp = to_stamp(stamp)
    level = DiagnosticStatus.OK if ok else DiagnosticStatus.WARN
    pairs = [KeyValue(key=k, value=str(v)) for k, v in (values or {}).items()]
    array.status = [DiagnosticStatus(level=level, name=name, message=message,
                                     hardware_id='omp_backstepping', values=pairs)]
    return array


def period_report(stamp: int, node: str, periods: int, missed: int, late: int):
    """
    Return a node's word on its control periods: how many got no command in time, how many late.

    The status ``<node>: periods`` with the values periods, missed and late (omp_ros.supervisor
    reads them into the run's summary).
    """
    return diagnostic(
        stamp, f'{node}: {PERIODS_STATUS}', missed == 0,
        f'{missed} of {periods} periods without a command in time ({late} came late)',
        {'periods': periods, 'missed': missed, 'late': late})


# --- decoding received CDR -----------------------------------------------------------------------


class Stamp(NamedTuple):
    """builtin_interfaces/Time as decoded: ``sec``, ``nanosec``."""

    sec: int
    nanosec: int


class Header(NamedTuple):
    """std_msgs/Header as decoded: ``stamp``, ``frame_id``."""

    stamp: Stamp
    frame_id: str


class JointStateData(NamedTuple):
    """sensor_msgs/JointState as decoded (decode_joint_state): its fields, read-only."""

    header: Header
    name: list[str]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class Vector3(NamedTuple):
    """geometry_msgs/Vector3 as decoded."""

    x: float
    y: float
    z: float


class QuaternionData(NamedTuple):
    """geometry_msgs/Quaternion as decoded."""

    x: float
    y: float
    z: float
    w: float


class Vector3StampedData(NamedTuple):
    """geometry_msgs/Vector3Stamped as decoded (decode_vector3_stamped)."""

    header: Header
    vector: Vector3


class MagneticFieldData(NamedTuple):
    """sensor_msgs/MagneticField as decoded (decode_magnetic_field)."""

    header: Header
    magnetic_field: Vector3
    magnetic_field_covariance: tuple[float, ...]


class ImuData(NamedTuple):
    """sensor_msgs/Imu as decoded (decode_imu)."""

    header: Header
    orientation: QuaternionData
    orientation_covariance: tuple[float, ...]
    angular_velocity: Vector3
    angular_velocity_covariance: tuple[float, ...]
    linear_acceleration: Vector3
    linear_acceleration_covariance: tuple[float, ...]


class PoseData(NamedTuple):
    """geometry_msgs/Pose as decoded."""

    position: Vector3
    orientation: QuaternionData


class PoseWithCovarianceData(NamedTuple):
    """geometry_msgs/PoseWithCovariance as decoded."""

    pose: PoseData
    covariance: tuple[float, ...]


class TwistData(NamedTuple):
    """geometry_msgs/Twist as decoded."""

    linear: Vector3
    angular: Vector3


class TwistWithCovarianceData(NamedTuple):
    """geometry_msgs/TwistWithCovariance as decoded."""

    twist: TwistData
    covariance: tuple[float, ...]


class OdometryData(NamedTuple):
    """nav_msgs/Odometry as decoded (decode_odometry)."""

    header: Header
    child_frame_id: str
    pose: PoseWithCovarianceData
    twist: TwistWithCovarianceData


class ImageData(NamedTuple):
    """sensor_msgs/Image as decoded (decode_image): ``data`` a view of the received bytes."""

    header: Header
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


#: CDR encapsulation kind (the serialized message's second byte) -> struct byte order
CDR_ORDER = {0: '>', 1: '<'}  # CDR_BE, CDR_LE
CDR_ORIGIN = 4  # [B] alignment counts from the end of the encapsulation header


def _cdr_order(data: bytes) -> str:
    """Return the struct byte order of a serialized (CDR) message; BadMessage if it is none."""
    order = CDR_ORDER.get(data[1]) if len(data) >= CDR_ORIGIN and data[0] == 0 else None
    if order is None:
        raise BadMessage(f'not a CDR message (encapsulation {bytes(data[:2]).hex()})')
    return order


def serialized_stamp_ns(data: bytes) -> int:
    """
    Return stamp_ns of a serialized message that begins with its stamp, without decoding it.

    A message with a std_msgs/Header (its stamp first) or a rosgraph_msgs/Clock: past the CDR
    encapsulation, the stamp's sec (int32) and nanosec (uint32). BadMessage if it has none.
    """
    try:
        sec, nanosec = struct.unpack_from(_cdr_order(data) + 'iI', data, CDR_ORIGIN)
    except struct.error as err:
        raise BadMessage(f'no stamp in {len(data)} bytes: {err}') from None
    return sec * 1_000_000_000 + nanosec


def _aligned(pos: int, size: int) -> int:
    """Return ``pos`` moved up to the next multiple of ``size`` from CDR_ORIGIN."""
    return pos + (-(pos - CDR_ORIGIN) % size)


def _cdr_string(data: bytes, pos: int, order: str) -> tuple[str, int]:
    """
    Return a CDR string at ``pos`` (its length with the NUL, then its bytes) and the end.

    BadMessage unless its one NUL ends it (rclpy reads one without its NUL, or with a NUL
    before its end, as some other string) and the rest is UTF-8 (rclpy: U+FFFD in its place).
    """
    pos = _aligned(pos, 4)
    (n,) = struct.unpack_from(order + 'I', data, pos)
    pos += 4
    if n == 0 or pos + n > len(data):
        raise BadMessage(f'string of {n} bytes at {pos} in {len(data)} bytes')
    text = data[pos:pos + n - 1]
    if data[pos + n - 1] != 0 or 0 in text:
        raise BadMessage(f'string of {n} bytes at {pos} not ended by its one NUL')
    return text.decode(), pos + n


def _cdr_doubles(data: bytes, pos: int, order: str) -> tuple[tuple[float, ...], int]:
    """Return a CDR sequence of float64 at ``pos`` (its count, then the numbers) and its end."""
    pos = _aligned(pos, 4)
    (n,) = struct.unpack_from(order + 'I', data, pos)
    pos += 4
    if not n:
        return (), pos  # no numbers: no alignment to 8 either
    pos = _aligned(pos, 8)
    if pos + 8 * n > len(data):
        raise BadMessage(f'{n} numbers at {pos} in {len(data)} bytes')
    return struct.unpack_from(f'{order}{n}d', data, pos), pos + 8 * n


def _cdr_header(data: bytes, order: str) -> tuple[Header, int]:
    """Return the std_msgs/Header a serialized message begins with, and where it ends."""
    sec, nanosec = struct.unpack_from(order + 'iI', data, CDR_ORIGIN)
    frame_id, pos = _cdr_string(data, CDR_ORIGIN + 8, order)
    return Header(Stamp(sec, nanosec), frame_id), pos


def _stamped_doubles(data: bytes, n: int, what: str) -> tuple[Header, tuple[float, ...]]:
    """Return the header of a CDR message that is a header and ``n`` float64, and those."""
    try:
        order = _cdr_order(data)
        header, pos = _cdr_header(data, order)
        values = struct.unpack_from(f'{order}{n}d', data, _aligned(pos, 8))
    except (struct.error, UnicodeDecodeError) as err:
        raise BadMessage(f'malformed {what} ({len(data)} bytes): {err}') from None
    return header, values


def deserialized(data: bytes, msg_type):
    """Return rclpy's message of ``msg_type`` from serialized bytes; BadMessage if none."""
    try:
        return deserialize_message(data, msg_type)
    except RuntimeError as err:  # rclpy's RMWError: Fast CDR could not read them
        reason = str(err).split(', at ')[0]  # without the C source location
        raise BadMessage(f'malformed {msg_type.__name__} ({len(data)} bytes): {reason}') from None


def decode_vector3_stamped(data: bytes) -> Vector3StampedData:
    """Return the fields of a serialized geometry_msgs/Vector3Stamped (BadMessage if none)."""
    header, v = _stamped_doubles(data, 3, 'Vector3Stamped')
    return Vector3StampedData(header, Vector3(*v))


def decode_magnetic_field(data: bytes) -> MagneticFieldData:
    """Return the fields of a serialized sensor_msgs/MagneticField (BadMessage if none)."""
    header, v = _stamped_doubles(data, 12, 'MagneticField')
    return MagneticFieldData(header, Vector3(*v[:3]), v[3:])


def decode_imu(data: bytes) -> ImuData:
    """Return the fields of a serialized sensor_msgs/Imu (BadMessage if none)."""
    header, v = _stamped_doubles(data, 37, 'Imu')
    return ImuData(header, QuaternionData(*v[:4]), v[4:13], Vector3(*v[13:16]), v[16:25],
                   Vector3(*v[25:28]), v[28:])


def decode_odometry(data: bytes) -> OdometryData:
    """Return the fields of a serialized nav_msgs/Odometry (BadMessage if none)."""
    try:
        order = _cdr_order(data)
        header, pos = _cdr_header(data, order)
        child_frame_id, pos = _cdr_string(data, pos, order)
        # the pose, its covariance, the twist, its covariance: 7 + 36 + 6 + 36 float64
        v = struct.unpack_from(f'{order}85d', data, _aligned(pos, 8))
    except (struct.error, UnicodeDecodeError) as err:
        raise BadMessage(f'malformed Odometry ({len(data)} bytes): {err}') from None
    pose = PoseData(Vector3(*v[:3]), QuaternionData(*v[3:7]))
    twist = TwistData(Vector3(*v[43:46]), Vector3(*v[46:49]))
    return OdometryData(header, child_frame_id, PoseWithCovarianceData(pose, v[7:43]),
                        TwistWithCovarianceData(twist, v[49:]))


def decode_image(data: bytes) -> ImageData:
    """
    Return the fields of a serialized (CDR) sensor_msgs/Image, its pixels not copied.

    rclpy's deserialisation to a message object copies the pixels into an array byte by byte,
    some twenty times this. BadMessage if the bytes are no Image.
    """
    try:
        order = _cdr_order(data)
        header, pos = _cdr_header(data, order)
        pos = _aligned(pos, 4)
        height, width = struct.unpack_from(order + 'II', data, pos)
        encoding, pos = _cdr_string(data, pos + 8, order)
        is_bigendian = data[pos]
        pos = _aligned(pos + 1, 4)
        step, size = struct.unpack_from(order + 'II', data, pos)
        pos += 8
        if pos + size > len(data):
            raise BadMessage(f'{size} bytes of pixels at {pos} in {len(data)} bytes')
    except (struct.error, UnicodeDecodeError, IndexError) as err:
        raise BadMessage(f'malformed Image ({len(data)} bytes): {err}') from None
    return ImageData(header, height, width, encoding, is_bigendian, step,
                     memoryview(data)[pos:pos + size])


class _JointStateLayout(NamedTuple):
    """Where a serialized JointState's fields are, for one encapsulation, frame_id and names."""

    encapsulation: bytes  # its first CDR_ORIGIN bytes
    names_bytes: bytes  # from the stamp's end to ``end``: frame_id and the names
    end: int  # [B] where the names end
    frame_id: str
    names: tuple[str, ...]
    counts: tuple[int, int, int]  # of positions, velocities, efforts
    stamp: struct.Struct  # the stamp's sec and nanosec, in its byte order
    numbers: struct.Struct  # from ``end``: each sequence's count, then its numbers


#: the JointState layouts read so far, by message size [B] (decode_joint_state)
_JOINT_STATE_LAYOUTS: dict[int, list[_JointStateLayout]] = {}
JOINT_STATE_LAYOUTS = 64  # at most this many layouts are kept (bytes of any kind may come)


def decode_joint_state(data: bytes) -> JointStateData:
    """
    Return the fields of a serialized (CDR) sensor_msgs/JointState.

    For a subscription that reads a few numbers of each message: a quarter of rclpy's
    deserialisation to a message object. BadMessage if the bytes are no JointState. Bytes of
    a layout read before (the same size, encapsulation, frame_id, names and counts: a
    publisher's every message) are unpacked at once (_JOINT_STATE_LAYOUTS); any other are
    read field by field (_read_joint_state: what either gives), and their layout kept.
    """
    for layout in _JOINT_STATE_LAYOUTS.get(len(data), ()):
        if data[:CDR_ORIGIN] != layout.encapsulation or \
                data[CDR_ORIGIN + 8:layout.end] != layout.names_bytes:
            continue
        values = layout.numbers.unpack_from(data, layout.end)
        n_p, n_v, n_e = layout.counts
        if values[0] == n_p and values[1 + n_p] == n_v and values[2 + n_p + n_v] == n_e:
            stamp = Stamp(*layout.stamp.unpack_from(data, CDR_ORIGIN))
            return JointStateData(Header(stamp, layout.frame_id), list(layout.names),
                                  values[1:1 + n_p], values[2 + n_p:2 + n_p + n_v],
                                  values[3 + n_p + n_v:])
    msg, end = _read_joint_state(data)
    if sum(map(len, _JOINT_STATE_LAYOUTS.values())) < JOINT_STATE_LAYOUTS:
        _JOINT_STATE_LAYOUTS.setdefault(len(data), []).append(_joint_state_layout(data, msg, end))
    return msg


def _read_joint_state(data: bytes) -> tuple[JointStateData, int]:
    """Return decode_joint_state of ``data`` read field by field, and where its names end."""
    try:
        order = _cdr_order(data)
        header, pos = _cdr_header(data, order)
        pos = _aligned(pos, 4)
        (count,) = struct.unpack_from(order + 'I', data, pos)
        if 4 * count > len(data):
            raise BadMessage(f'{count} names in {len(data)} bytes')
        pos += 4
        names = []
        for _ in range(count):
            name, pos = _cdr_string(data, pos, order)
            names.append(name)
        end = pos
        position, pos = _cdr_doubles(data, pos, order)
        velocity, pos = _cdr_doubles(data, pos, order)
        effort, pos = _cdr_doubles(data, pos, order)
    except (struct.error, UnicodeDecodeError) as err:
        raise BadMessage(f'malformed JointState ({len(data)} bytes): {err}') from None
    return JointStateData(header, names, position, velocity, effort), end


def _joint_state_layout(data: bytes, msg: JointStateData, end: int) -> _JointStateLayout:
    """Return the layout of the JointState ``msg`` read from ``data``, its names ending at end."""
    counts = (len(msg.position), len(msg.velocity), len(msg.effort))
    order = _cdr_order(data)
    fmt, pos = order, end
    for n in counts:  # as _cdr_doubles reads them: the count aligned to 4, the numbers to 8
        pad = -(pos - CDR_ORIGIN) % 4
        fmt, pos = fmt + f'{pad}xI', pos + pad + 4
        if n:
            pad = -(pos - CDR_ORIGIN) % 8
            fmt, pos = fmt + f'{pad}x{n}d', pos + pad + 8 * n
    return _JointStateLayout(bytes(data[:CDR_ORIGIN]), bytes(data[CDR_ORIGIN + 8:end]), end,
                             msg.header.frame_id, tuple(msg.name), counts,
                             struct.Struct(order + 'iI'), struct.Struct(fmt))


# --- builders ---------------------------------------------------------------------------------


def joint_state(
        stamp: int, names: Sequence[str], position: Sequence[float] = (),
        velocity: Sequence[float] = (), effort: Sequence[float] = ()) -> JointState:
    """
    Return a JointState stamped ``stamp`` [ns].

    The wheels' angles [rad], speeds [rad/s] or voltages [V].
    """
    msg = JointState()
    msg.header.stamp = to_stamp(stamp)
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = (
        [float(v) for v in position], [float(v) for v in velocity], [float(v) for v in effort])
    return msg


class JointStateBytes:
    """
    JointStates of the joints ``names`` (frame_id ''), as the CDR bytes a publisher sends.

    What does not change from message to message (the names) is encoded once; ``encode``
    fills in the stamp and the numbers: a third of building the message (joint_state) and
    having rclpy serialise it. Decoded, it is the joint_state of the same arguments.
    """

    def __init__(self, names: Sequence[str]):
        head = bytearray(b'\x00\x01\x00\x00')  # CDR_LE
        head += bytes(8)  # the stamp: sec, nanosec
        _put_string(head, '')  # frame_id
        _put_align(head, 4)
        head += struct.pack('<I', len(names))
        for name in names:
            _put_string(head, name)
        self._head = bytes(head[CDR_ORIGIN + 8:])  # after the stamp
        self._layouts: dict[tuple[int, int, int], struct.Struct] = {}

    def _layout(self, counts: tuple[int, int, int]) -> struct.Struct:
        """Return the struct of a JointState with ``counts`` positions, velocities and efforts."""
        fmt, end = f'<4siI{len(self._head)}s', CDR_ORIGIN + 8 + len(self._head)  # [B]
        for n in counts:  # each sequence: its count (aligned to 4), its numbers (to 8)
            pad = -(end - CDR_ORIGIN) % 4
            fmt, end = fmt + f'{pad}xI', end + pad + 4
            if n:
                pad = -(end - CDR_ORIGIN) % 8
                fmt, end = fmt + f'{pad}x{n}d', end + pad + 8 * n
        return self._layouts.setdefault(counts, struct.Struct(fmt))

    def encode(self, stamp: int, position: Sequence[float] = (), velocity: Sequence[float] = (),
               effort: Sequence[float] = ()) -> bytes:
        """Return the bytes of the JointState stamped ``stamp`` [ns] with these numbers."""
        counts = (len(position), len(velocity), len(effort))
        layout = self._layouts.get(counts) or self._layout(counts)
        return layout.pack(CDR_LE, *divmod(stamp, NS), self._head, counts[0], *position,
                           counts[1], *velocity, counts[2], *effort)


def _put_align(out: bytearray, size: int) -> None:
    """Pad ``out`` with zeros to the next multiple of ``size`` from CDR_ORIGIN."""
    out += bytes(-(len(out) - CDR_ORIGIN) % size)


def _put_string(out: bytearray, text: str) -> None:
    """Append a CDR string (little-endian): its length with the NUL, then its bytes."""
    _put_align(out, 4)
    raw = text.encode() + b'\x00'
    out += struct.pack('<I', len(raw)) + raw


# --- encoding CDR: the bytes a publisher sends --------------------------------------------------
#
# A node publishes what it builds each period as these bytes: rclpy's conversion of a message
# object and its serialisation cost two to three times the bytes' publishing alone. Each
# encoder writes what rclpy's serialize_message writes (CDR, little-endian), its padding zeros.

CDR_LE = b'\x00\x01\x00\x00'  # the encapsulation header: CDR, little-endian
NS = 1_000_000_000  # [ns] a second
_STAMP = struct.Struct('<iI')  # builtin_interfaces/Time: sec, nanosec
_ZEROS = (0.0,) * 36  # a covariance not known
_ODOMETRY = struct.Struct('<85d')  # pose (7), its covariance (36), twist (6), its covariance


@lru_cache(maxsize=64)
def _header_tail(frame_id: str, align: int, child_frame_id: str | None = None) -> bytes:
    """
    Return what follows a header's stamp: its frame_id (and a child_frame_id), padded to ``align``.

    The bytes of the strings and the zeros that align the field after them, from the stamp's end.
    """
    out = bytearray(CDR_ORIGIN + 8)  # the encapsulation header and the stamp
    _put_string(out, frame_id)
    if child_frame_id is not None:
        _put_string(out, child_frame_id)
    _put_align(out, align)
    return bytes(out[CDR_ORIGIN + 8:])


def _header(stamp: int, frame_id: str, align: int) -> bytes:
    """Return a message's bytes up to its header's end, padded to ``align`` for the next field."""
    return CDR_LE + _STAMP.pack(*divmod(stamp, NS)) + _header_tail(frame_id, align)


def clock_bytes(stamp: int) -> bytes:
    """Return the rosgraph_msgs/Clock of ``stamp`` [ns]."""
    return CDR_LE + _STAMP.pack(*divmod(stamp, NS))


def stamped_doubles_bytes(stamp: int, frame_id: str, values: Sequence[float]) -> bytes:
    """Return a message that is a std_msgs/Header and float64 ``values`` (no sequence)."""
    return _header(stamp, frame_id, 8) + struct.pack(f'<{len(values)}d', *values)


def vector3_stamped_bytes(stamp: int, x: float, y: float, z: float, frame_id: str = '') -> bytes:
    """Return a Vector3Stamped stamped ``stamp`` [ns]: the camera's line, e_p, e_b, V1 and V2."""
    return _header(stamp, frame_id, 8) + struct.pack('<3d', x, y, z)


def magnetic_field_bytes(stamp: int, frame_id: str, field: Sequence[float]) -> bytes:
    """Return a sensor_msgs/MagneticField of ``field`` [T] x, y, z, its covariance unknown (0)."""
    return stamped_doubles_bytes(stamp, frame_id, (*field, *_ZEROS[:9]))


def imu_bytes(stamp: int, frame_id: str, yaw: float, orientation_variance: Sequence[float],
              turn_rate: float | None = None,
              acceleration: Sequence[float] | None = None) -> bytes:
    """
    Return a sensor_msgs/Imu with the orientation of a heading yaw [rad].

    ``orientation_variance``: roll, pitch and yaw [rad^2] on the covariance's diagonal;
    ``turn_rate`` [rad/s] about z, ``acceleration`` [m/s^2] x, y, z; a field not given has
    -1 in element 0 of its covariance (REP 145), one given an unknown (zero) covariance.
    """
    covariance = [0.0] * 9
    for i, variance in enumerate(orientation_variance):
        covariance[4 * i] = variance
    unknown = (-1.0, *_ZEROS[:8])
    rate = (0.0, 0.0, 0.0 if turn_rate is None else turn_rate)
    return stamped_doubles_bytes(stamp, frame_id, (
        *yaw_to_quaternion(yaw), *covariance,
        *rate, *(unknown if turn_rate is None else _ZEROS[:9]),
        *((0.0, 0.0, 0.0) if acceleration is None else acceleration),
        *(unknown if acceleration is None else _ZEROS[:9])))


def odometry_bytes(stamp: int, pose: Sequence[float], twist: Sequence[float]) -> bytes:
    """
    Return the nav_msgs/Odometry of a pose and a twist, in the odom frame.

    The pose is (x, y, theta) [m, m, rad], the twist (x', y', theta') [m/s, m/s, rad/s] in the
    global frame; the message's twist is in the body frame (REP 105).
    """
    x, y, theta = pose
    vx, vy = world_to_body(theta, twist[0], twist[1])
    return (CDR_LE + _STAMP.pack(*divmod(stamp, NS))
            + _header_tail(topics.ODOM_FRAME, 8, topics.BASE_FRAME)
            + _ODOMETRY.pack(x, y, 0.0, *yaw_to_quaternion(theta), *_ZEROS,
                             vx, vy, 0.0, 0.0, 0.0, twist[2], *_ZEROS))


def image_bytes(image: np.ndarray, stamp: int, frame_id: str, encoding: str = 'mono8') -> bytes:
    """
    Return the sensor_msgs/Image of an array in ``encoding``'s layout: (height, width[, channels]).

    mono16 little-endian; yuv422_yuy2 as (height, width, 2) bytes. The pixels are copied once,
    into the bytes.
    """
    from omp_perception.line_detector import pixel_bytes  # OpenCV: only here
    height, width = image.shape[:2]
    pixels = np.ascontiguousarray(image, dtype=image.dtype.newbyteorder('<'))
    out = bytearray(_header(stamp, frame_id, 4))
    out += struct.pack('<II', height, width)
    _put_string(out, encoding)
    out.append(0)  # is_bigendian
    _put_align(out, 4)
    out += struct.pack('<II', width * pixel_bytes(encoding), pixels.nbytes)  # step, data's size
    return b''.join((out, pixels.reshape(-1).view(np.uint8)))


class CameraInfoBytes:
    """
    The sensor_msgs/CameraInfo of a calibration as the bytes a publisher sends: made once, stamped.

    Its pinhole K and distortion D, no rectification. The ideal camera's is a pinhole looking
    straight down, IDEAL_HEIGHT up (only the ratio of height to focal length is known,
    metres_per_pixel), so fx = fy = IDEAL_HEIGHT / metres_per_pixel [px], the principal point
    the image centre, no distortion (plumb_bob).
    """

    def __init__(self, camera: CameraParams, frame_id: str):
        from omp_perception.camera import DISTORTION_MODELS  # OpenCV: only here
        fx, fy, cx, cy = camera.intrinsics  # [px]
        d = camera.distortion
        out = bytearray(CDR_ORIGIN + 8)  # the encapsulation header and the stamp
        _put_string(out, frame_id)
        _put_align(out, 4)
        out += struct.pack('<II', camera.height, camera.width)
        _put_string(out, DISTORTION_MODELS[len(d)])
        _put_align(out, 4)
        out += struct.pack('<I', len(d))
        _put_align(out, 8)
        out += struct.pack(f'<{len(d)}d', *d)
        out += struct.pack('<30d', fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0,  # k
                           1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,  # r
                           fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0)  # p
        out += struct.pack('<6I?', 0, 0, 0, 0, 0, 0, False)  # binning x, y; roi: none
        self._tail = bytes(out[CDR_ORIGIN + 8:])

    def encode(self, stamp: int) -> bytes:
        """Return the bytes of the CameraInfo stamped ``stamp`` [ns]."""
        return CDR_LE + _STAMP.pack(*divmod(stamp, NS)) + self._tail


def polygon_bytes(stamp: int, frame_id: str, points: Sequence[tuple[float, float]]) -> bytes:
    """Return the geometry_msgs/PolygonStamped of image points (x, y) [px] (z 0)."""
    flat = [v for x, y in points for v in (x, y, 0.0)]
    return _header(stamp, frame_id, 4) + struct.pack(f'<I{len(flat)}f', len(points), *flat)


MARKER_SCALE = 4.0  # [px] an image marker's points
MARKER_COLOR = (1.0, 0.2, 0.1, 1.0)  # r, g, b, a [1]


@lru_cache(maxsize=64)
def _image_marker_tail(frame_id: str) -> bytes:
    """Return what follows an ImageMarker's stamp up to its points: all the same but the frame."""
    out = bytearray(CDR_ORIGIN + 8)  # the encapsulation header and the stamp
    _put_string(out, frame_id)
    _put_string(out, 'line')  # ns
    _put_align(out, 4)
    out += struct.pack('<3i', 0, ImageMarker.POINTS, ImageMarker.ADD)  # id, type, action
    _put_align(out, 8)
    out += struct.pack('<3df4f?', 0.0, 0.0, 0.0, MARKER_SCALE, *MARKER_COLOR, False)  # filled
    _put_align(out, 4)
    out += struct.pack('<4fiI', 0.0, 0.0, 0.0, 0.0, 0, 0)  # fill_color, lifetime
    return bytes(out[CDR_ORIGIN + 8:])


def marker_array_bytes(markers: Sequence) -> bytes:
    """
    Return the visualization_msgs/MarkerArray of ``markers`` (visualization_msgs/Marker).

    Every field of each marker, read from it: a tenth of rclpy's conversion and serialisation
    of the array.
    """
    out = bytearray(CDR_LE)
    out += struct.pack('<I', len(markers))
    for m in markers:
        _put_align(out, 4)
        out += _STAMP.pack(m.header.stamp.sec, m.header.stamp.nanosec)
        _put_string(out, m.header.frame_id)
        _put_string(out, m.ns)
        _put_align(out, 4)
        out += struct.pack('<3i', m.id, m.type, m.action)
        _put_align(out, 8)
        p, q, scale, c = m.pose.position, m.pose.orientation, m.scale, m.color
        out += struct.pack('<10d4fiI?', p.x, p.y, p.z, q.x, q.y, q.z, q.w, scale.x, scale.y,
                           scale.z, c.r, c.g, c.b, c.a, m.lifetime.sec, m.lifetime.nanosec,
                           m.frame_locked)
        _put_align(out, 4)
        out += struct.pack('<I', len(m.points))
        if m.points:
            _put_align(out, 8)
            out += struct.pack(f'<{3 * len(m.points)}d',
                               *(v for pt in m.points for v in (pt.x, pt.y, pt.z)))
        _put_align(out, 4)
        out += struct.pack(f'<I{4 * len(m.colors)}f', len(m.colors),
                           *(v for c in m.colors for v in (c.r, c.g, c.b, c.a)))
        _put_string(out, m.texture_resource)
        texture = m.texture
        _put_align(out, 4)
        out += _STAMP.pack(texture.header.stamp.sec, texture.header.stamp.nanosec)
        _put_string(out, texture.header.frame_id)
        _put_string(out, texture.format)
        _put_align(out, 4)
        out += struct.pack('<I', len(texture.data)) + bytes(texture.data)
        _put_align(out, 4)
        out += struct.pack(f'<I{2 * len(m.uv_coordinates)}f', len(m.uv_coordinates),
                           *(v for uv in m.uv_coordinates for v in (uv.u, uv.v)))
        _put_string(out, m.text)
        _put_string(out, m.mesh_resource)
        _put_string(out, m.mesh_file.filename)
        _put_align(out, 4)
        out += struct.pack('<I', len(m.mesh_file.data)) + bytes(m.mesh_file.data)
        out += struct.pack('<?', m.mesh_use_embedded_materials)
    return bytes(out)


def image_marker_bytes(stamp: int, frame_id: str, points: Sequence[tuple[float, float]]) -> bytes:
    """Return the visualization_msgs/ImageMarker of image points (x, y) [px] (none: no line)."""
    out = bytearray(CDR_LE + _STAMP.pack(*divmod(stamp, NS)) + _image_marker_tail(frame_id))
    out += struct.pack('<I', len(points))
    if points:
        _put_align(out, 8)
        out += struct.pack(f'<{3 * len(points)}d', *(v for x, y in points for v in (x, y, 0.0)))
    out += struct.pack(f'<I{4 * len(points)}f', len(points), *MARKER_COLOR * len(points))
    return bytes(out)


def vector3_stamped(
    stamp: int, x: float, y: float, z: float, frame_id: str = ''
) -> Vector3Stamped:
    """Return the Vector3Stamped of vector3_stamped_bytes (the same arguments) as a message."""
    return deserialize_message(vector3_stamped_bytes(stamp, x, y, z, frame_id), Vector3Stamped)


def odometry(stamp: int, pose: Sequence[float], twist: Sequence[float]) -> Odometry:
    """Return the nav_msgs/Odometry of odometry_bytes (the same arguments) as a message."""
    return deserialize_message(odometry_bytes(stamp, pose, twist), Odometry)


def odometry_state(msg: Odometry) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """
    Return the pose (x, y, theta) and the global-frame twist of an Odometry.

    BadMessage unless finite with a unit quaternion.
    """
    p, q, tw = msg.pose.pose, msg.pose.pose.orientation, msg.twist.twist
    x, y, vx, vy, w = checked_finite(
        p.position.x, p.position.y, tw.linear.x, tw.linear.y, tw.angular.z)
    theta = checked_yaw(q.x, q.y, q.z, q.w)
    return (x, y, theta), (*body_to_world(theta, vx, vy), w)


# --- messages by type name --------------------------------------------------------------------


def message_class(type_name: str):
    """Return the Python class of a message type ``pkg/msg/Type``."""
    pkg, name = split(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {type_name} is not installed') from None


def decode(message: BagMessage):
    """Return the message object of a recorded message's CDR bytes."""
    return deserialize_message(message.data, message_class(message.type_name))


#: The types whose fields decode straight from the bytes (read-only), and their decoders.
FIELD_DECODERS = {'geometry_msgs/msg/Vector3Stamped': decode_vector3_stamped,
                  'sensor_msgs/msg/MagneticField': decode_magnetic_field,
                  'sensor_msgs/msg/Imu': decode_imu,
                  'sensor_msgs/msg/JointState': decode_joint_state,
                  'nav_msgs/msg/Odometry': decode_odometry}


def decode_fields(message: BagMessage):
    """
    Return a recorded message's fields, to be read: by FIELD_DECODERS where one has its type.

    Else decode's message object. A reader of many messages pays a tenth of rclpy's
    deserialisation for those; BadMessage if the bytes are not of their type.
    """
    field_decoder = FIELD_DECODERS.get(message.type_name)
    return field_decoder(message.data) if field_decoder else decode(message)
