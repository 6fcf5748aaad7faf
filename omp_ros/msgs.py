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
    """checked_stamp of a message's header stamp against the receiving node's clock."""
    return checked_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)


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
    """
    Return the Image of an array in ``encoding``'s layout: (height, width[, channels]).

    mono16 little-endian; yuv422_yuy2 as (height, width, 2) bytes.
    """
    from omp_perception.line_detector import pixel_bytes  # OpenCV: only here
    msg = Image()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width = image.shape[:2]
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = image.shape[1] * pixel_bytes(encoding)
    msg.data = image.astype(image.dtype.newbyteorder('<'), copy=False).tobytes()
    return msg


def compressed_to_msg(data: bytes, fmt: str, stamp: int, frame_id: str) -> CompressedImage:
    """Return the CompressedImage of encoded bytes in ``fmt`` ('mono8; jpeg compressed mono8')."""
    msg = CompressedImage()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.format = fmt
    msg.data = data
    return msg


def camera_info(camera: CameraParams, stamp: int, frame_id: str) -> CameraInfo:
    """
    Return the CameraInfo of a calibration: its pinhole K and distortion D, no rectification.

    The ideal camera's is a pinhole looking straight down, IDEAL_HEIGHT up (only the ratio
    of height to focal length is known, metres_per_pixel), so fx = fy = IDEAL_HEIGHT /
    metres_per_pixel [px], the principal point the image centre, no distortion (plumb_bob).
    """
    fx, fy, cx, cy = camera.intrinsics  # [px]
    msg = CameraInfo()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width = camera.height, camera.width
    from omp_perception.camera import DISTORTION_MODELS  # OpenCV: only here
    msg.distortion_model = DISTORTION_MODELS[len(camera.distortion)]
    msg.d = [float(v) for v in camera.distortion]
    msg.k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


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
    """
    Return a sensor_msgs/Imu with the orientation of a heading yaw [rad].

    ``orientation_variance``: roll, pitch and yaw [rad^2] on the covariance's diagonal;
    ``turn_rate`` [rad/s] about z, ``acceleration`` [m/s^2] x, y, z; a field not given has
    -1 in element 0 of its covariance (REP 145), one given an unknown (zero) covariance.
    """
    msg = Imu()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame_id
    msg.orientation = quaternion(yaw)
    for i, variance in enumerate(orientation_variance):
        msg.orientation_covariance[4 * i] = float(variance)
    if turn_rate is None:
        msg.angular_velocity_covariance[0] = -1.0
    else:
        msg.angular_velocity.z = float(turn_rate)
    if acceleration is None:
        msg.linear_acceleration_covariance[0] = -1.0
    else:
        a = msg.linear_acceleration
        a.x, a.y, a.z = (float(v) for v in acceleration)
    return msg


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


def decode_joint_state(data: bytes) -> JointStateData:
    """
    Return the fields of a serialized (CDR) sensor_msgs/JointState.

    For a subscription that reads a few numbers of each message: a quarter of rclpy's
    deserialisation to a message object. BadMessage if the bytes are no JointState.
    """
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
        position, pos = _cdr_doubles(data, pos, order)
        velocity, pos = _cdr_doubles(data, pos, order)
        effort, pos = _cdr_doubles(data, pos, order)
    except (struct.error, UnicodeDecodeError) as err:
        raise BadMessage(f'malformed JointState ({len(data)} bytes): {err}') from None
    return JointStateData(header, names, position, velocity, effort)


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
        self._head = bytes(head)

    def encode(self, stamp: int, position: Sequence[float] = (), velocity: Sequence[float] = (),
               effort: Sequence[float] = ()) -> bytes:
        """Return the bytes of the JointState stamped ``stamp`` [ns] with these numbers."""
        out = bytearray(self._head)
        struct.pack_into('<iI', out, CDR_ORIGIN, *divmod(stamp, 1_000_000_000))
        for values in (position, velocity, effort):
            _put_align(out, 4)
            out += struct.pack('<I', len(values))
            if len(values):
                _put_align(out, 8)
                out += struct.pack(f'<{len(values)}d', *values)
        return bytes(out)


def _put_align(out: bytearray, size: int) -> None:
    """Pad ``out`` with zeros to the next multiple of ``size`` from CDR_ORIGIN."""
    out += bytes(-(len(out) - CDR_ORIGIN) % size)


def _put_string(out: bytearray, text: str) -> None:
    """Append a CDR string (little-endian): its length with the NUL, then its bytes."""
    _put_align(out, 4)
    raw = text.encode() + b'\x00'
    out += struct.pack('<I', len(raw)) + raw


def vector3_stamped(
    stamp: int, x: float, y: float, z: float, frame_id: str = ''
) -> Vector3Stamped:
    """Return a Vector3Stamped stamped ``stamp`` [ns]: the camera's line, e_p, e_b, V1 and V2."""
    msg = Vector3Stamped()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = float(x), float(y), float(z)
    return msg


def odometry(stamp: int, pose: Sequence[float], twist: Sequence[float]) -> Odometry:
    """
    Return the nav_msgs/Odometry of a pose and a twist, in the odom frame.

    The pose is (x, y, theta) [m, m, rad], the twist (x', y', theta') [m/s, m/s, rad/s] in the
    global frame; the message's twist is in the body frame (REP 105).
    """
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = (
        to_stamp(stamp), topics.ODOM_FRAME, topics.BASE_FRAME)
    x, y, theta = pose
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    msg.pose.pose.orientation = quaternion(theta)
    vx, vy = world_to_body(theta, twist[0], twist[1])
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = (
        vx, vy, float(twist[2]))
    return msg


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
