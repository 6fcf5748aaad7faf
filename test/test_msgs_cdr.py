"""
The CDR encoders of omp_ros.msgs: each message's bytes are rclpy's serialize_message's.

(And the Image decoder: the fields rclpy's deserialisation gives.)

rclpy's serialisation leaves its padding bytes as its buffer had them; a plain reference
encoder here (cdr, over the message's own type description) writes zeros there and says where
they are: every encoder's bytes are the reference's, and the reference's are rclpy's at every
byte but the padding.
"""

from dataclasses import replace
import math
import struct

from geometry_msgs.msg import Point, Point32, PolygonStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from omp_control.config import load_config
from omp_control.errors import BadMessage
from omp_control.model import world_to_body
from omp_perception.camera import CameraParams, DISTORTION_MODELS
from omp_ros import topics
from omp_ros.markers import PlatformMarkers
from omp_ros.msgs import (
    CameraInfoBytes, clock_bytes, decode_image, image_bytes, image_from_msg, image_marker_bytes,
    imu_bytes, JointStateBytes, magnetic_field_bytes, marker_array_bytes, odometry_bytes,
    polygon_bytes, to_stamp, vector3_stamped_bytes, yaw_to_quaternion)
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from rosidl_parser.definition import AbstractSequence, AbstractString, Array, BasicType
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, JointState, MagneticField
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import ImageMarker, Marker, MarkerArray, MeshFile, UVCoordinate

#: rosidl basic types: struct format, size [B]
BASIC = {'boolean': '?', 'octet': 'B', 'uint8': 'B', 'int8': 'b', 'char': 'B', 'uint16': 'H',
         'int16': 'h', 'uint32': 'I', 'int32': 'i', 'uint64': 'Q', 'int64': 'q', 'float': 'f',
         'double': 'd'}
#: frame ids of every length mod 8 (the CDR alignment of what follows), and a long one
FRAMES = ['', 'a', 'ab', 'abc', 'abcd', 'odom5', 'camera', 'base_lk', 'ü', 'x' * 61]
STAMPS = [0, 1, 1_074_999_999, 2**31 * 1_000_000_000 - 1]


def cdr(msg) -> tuple[bytes, set[int]]:
    """Return a message's CDR bytes (little-endian, zero padding) and where its padding is."""
    out, padding = bytearray(b'\x00\x01\x00\x00'), set()

    def align(size):
        pad = -(len(out) - 4) % size
        padding.update(range(len(out), len(out) + pad))
        out.extend(bytes(pad))

    def value(kind, v):
        if isinstance(kind, BasicType):
            fmt = BASIC[kind.typename]
            align(struct.calcsize(fmt))
            out.extend(struct.pack('<' + fmt, v))
        elif isinstance(kind, AbstractString):
            align(4)
            raw = v.encode() + b'\x00'
            out.extend(struct.pack('<I', len(raw)) + raw)
        elif isinstance(kind, Array):
            for item in v:
                value(kind.value_type, item)
        elif isinstance(kind, AbstractSequence):
            align(4)
            out.extend(struct.pack('<I', len(v)))
            for item in v:
                value(kind.value_type, item)
        else:  # a message
            message(v)

    def message(m):
        for name, kind in zip(m.get_fields_and_field_types(), m.SLOT_TYPES):
            value(kind, getattr(m, name))

    message(msg)
    return bytes(out), padding


def assert_serialized_as_rclpy(encoded: bytes, msg) -> None:
    """Assert that ``encoded`` is ``msg``'s CDR, byte for byte, and so rclpy's but its padding."""
    reference, padding = cdr(msg)
    assert encoded == reference
    rclpy = serialize_message(msg)
    # rclpy's may end in spare bytes (its buffer's: a JointState's empty sequences leave 12)
    assert len(reference) <= len(rclpy) <= len(reference) + 16
    assert repr(deserialize_message(encoded, type(msg))) == repr(deserialize_message(
        rclpy, type(msg)))  # repr: NaN as NaN
    assert [(i, b) for i, b in enumerate(reference) if i not in padding] == [
        (i, b) for i, b in enumerate(rclpy[:len(reference)]) if i not in padding]


def header(msg, stamp: int, frame_id: str):
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame_id
    return msg


@pytest.mark.parametrize('stamp', STAMPS)
def test_clock(stamp):
    assert_serialized_as_rclpy(clock_bytes(stamp), Clock(clock=to_stamp(stamp)))


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('stamp, v', [
    (STAMPS[0], (0.0, 0.0, 0.0)), (STAMPS[1], (math.inf, -math.inf, math.nan)),
    (STAMPS[2], (1.5, -2.0, 1e-300)), (STAMPS[3], (-0.0, 1e300, 7))])
def test_vector3_stamped(frame, stamp, v):
    msg = header(Vector3Stamped(), stamp, frame)
    msg.vector.x, msg.vector.y, msg.vector.z = (float(c) for c in v)
    assert_serialized_as_rclpy(vector3_stamped_bytes(stamp, *v, frame), msg)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('field', [(2e-5, -1e-5, 4e-5), (math.nan, math.inf, 0.0)])
def test_magnetic_field(frame, field):
    msg = header(MagneticField(), 75_000_000, frame)
    msg.magnetic_field.x, msg.magnetic_field.y, msg.magnetic_field.z = field
    assert_serialized_as_rclpy(magnetic_field_bytes(75_000_000, frame, field), msg)


def reference_imu(stamp, frame, yaw, variance, turn_rate, acceleration) -> Imu:
    msg = header(Imu(), stamp, frame)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (
        yaw_to_quaternion(yaw))
    for i, v in enumerate(variance):
        msg.orientation_covariance[4 * i] = float(v)
    if turn_rate is None:
        msg.angular_velocity_covariance[0] = -1.0
    else:
        msg.angular_velocity.z = float(turn_rate)
    if acceleration is None:
        msg.linear_acceleration_covariance[0] = -1.0
    else:
        a = msg.linear_acceleration
        a.x, a.y, a.z = (float(c) for c in acceleration)
    return msg


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('yaw, variance, turn_rate, acceleration', [
    (0.3, (0.1, 0.2, 0.3), None, None), (-2.0, (0.0, 0.0, 1e-4), 0.5, (0.0, 0.1, 9.8)),
    (3.1, (1.0, 2.0, 3.0), -1.0, None), (math.nan, (math.inf,), None, (1.0, 2.0, math.nan)),
    (0.0, (), 0.0, (0.0, 0.0, 0.0))])
def test_imu(frame, yaw, variance, turn_rate, acceleration):
    args = (1_000_000_001, frame, yaw, variance, turn_rate, acceleration)
    assert_serialized_as_rclpy(imu_bytes(*args), reference_imu(*args))


@pytest.mark.parametrize('stamp', STAMPS)
@pytest.mark.parametrize('pose, twist', [
    ((0.35, -0.03, 1.761), (0.001, 0.002, 0.01)), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((1e3, -1e3, -math.pi), (-0.5, 0.25, -3.0)), ((math.nan, 1.0, 2.0), (math.inf, 0.0, 1.0))])
def test_odometry(stamp, pose, twist):
    msg = header(Odometry(), stamp, topics.ODOM_FRAME)
    msg.child_frame_id = topics.BASE_FRAME
    p = msg.pose.pose
    p.position.x, p.position.y = pose[:2]
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (
        yaw_to_quaternion(pose[2]))
    vx, vy = world_to_body(pose[2], twist[0], twist[1])
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.angular.z = float(vx), float(vy), twist[2]
    assert_serialized_as_rclpy(odometry_bytes(stamp, pose, twist), msg)


def reference_image(image, stamp, frame, encoding, size) -> Image:
    msg = header(Image(), stamp, frame)
    msg.height, msg.width = image.shape[:2]
    msg.encoding, msg.is_bigendian, msg.step = encoding, 0, image.shape[1] * size
    msg.data = image.astype(image.dtype.newbyteorder('<')).tobytes()
    return msg


RNG = np.random.default_rng(5)


@pytest.mark.parametrize('frame', FRAMES[:5])
@pytest.mark.parametrize('image, encoding, size', [
    (RNG.integers(0, 256, (121, 235), dtype=np.uint8), 'mono8', 1),
    (RNG.integers(0, 256, (1, 1), dtype=np.uint8), 'mono8', 1),
    (RNG.integers(0, 256, (7, 3), dtype=np.uint8), 'mono8', 1),  # an odd width
    (RNG.integers(0, 256, (480, 641), dtype=np.uint8), 'mono8', 1),  # a big one
    (RNG.integers(0, 256, (5, 9, 3), dtype=np.uint8), 'rgb8', 3),
    (RNG.integers(0, 256, (4, 6, 3), dtype=np.uint8), 'bgr8', 3),
    (RNG.integers(0, 65536, (3, 5), dtype=np.uint16), 'mono16', 2),
    (RNG.integers(0, 65536, (3, 5), dtype=np.uint16).astype('>u2'), 'mono16', 2),  # big-endian
    (RNG.integers(0, 256, (6, 8, 2), dtype=np.uint8), 'yuv422_yuy2', 2),
    (RNG.integers(0, 256, (20, 30), dtype=np.uint8)[::2, 1::3], 'mono8', 1)])  # not contiguous
def test_image(frame, image, encoding, size):
    assert_serialized_as_rclpy(image_bytes(image, 1_075_000_000, frame, encoding),
                               reference_image(image, 1_075_000_000, frame, encoding, size))


def reference_camera_info(camera: CameraParams, stamp: int, frame: str) -> CameraInfo:
    fx, fy, cx, cy = camera.intrinsics
    msg = header(CameraInfo(), stamp, frame)
    msg.height, msg.width = camera.height, camera.width
    msg.distortion_model = DISTORTION_MODELS[len(camera.distortion)]
    msg.d = [float(v) for v in camera.distortion]
    msg.k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


IDEAL = CameraParams(width=235, height=121, metres_per_pixel=0.0005, mount_offset=(0.1, 0.0),
                     line_width=0.02)
MOUNT = (0.05, 0.0, 0.3, 0.0, 1.2, 0.0)  # [m, m, m, rad, rad, rad]
CAMERAS = [IDEAL, replace(IDEAL, model='pinhole', K=(500.0, 510.0, 117.0, 60.5),
                          D=(0.1, -0.05, 0.001, 0.002, 0.01), mount_pose=MOUNT),
           replace(IDEAL, width=64, height=49, model='pinhole', K=(50.0, 50.0, 31.5, 24.0),
                   D=(0.1, -0.05, 0.001, 0.002, 0.01, 0.3, -0.2, 0.05), mount_pose=MOUNT)]


@pytest.mark.parametrize('camera', CAMERAS)
@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('stamp', STAMPS[1:3])
def test_camera_info(camera, frame, stamp):
    assert_serialized_as_rclpy(CameraInfoBytes(camera, frame).encode(stamp),
                               reference_camera_info(camera, stamp, frame))


POINTS = [[], [(117.5, 60.25)], [(0.0, 0.0), (234.1, 120.9), (117.123456789, 3.3)]]


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('points', POINTS)
def test_polygon(frame, points):
    msg = header(PolygonStamped(), 7, frame)
    msg.polygon.points = [Point32(x=x, y=y) for x, y in points]
    assert_serialized_as_rclpy(polygon_bytes(7, frame, points), msg)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('points', POINTS)
def test_image_marker(frame, points):
    msg = header(ImageMarker(), 75_000_000 * 1979, frame)
    msg.ns, msg.id, msg.type, msg.action = 'line', 0, ImageMarker.POINTS, ImageMarker.ADD
    msg.scale = 4.0
    msg.outline_color = ColorRGBA(r=1.0, g=0.2, b=0.1, a=1.0)
    msg.points = [Point(x=x, y=y) for x, y in points]
    msg.outline_colors = [msg.outline_color] * len(points)
    assert_serialized_as_rclpy(image_marker_bytes(75_000_000 * 1979, frame, points), msg)


@pytest.mark.parametrize('frame', FRAMES[:5])
@pytest.mark.parametrize('shape, encoding, size', [
    ((121, 235), 'mono8', 1), ((7, 3), 'mono8', 1), ((5, 9, 3), 'rgb8', 3),
    ((3, 5), 'mono16', 2), ((6, 8, 2), 'yuv422_yuy2', 2)])
def test_an_image_decodes_as_rclpy_deserialises_it(frame, shape, encoding, size):
    mono16 = encoding == 'mono16'
    image = RNG.integers(0, 65536 if mono16 else 256, shape).astype(
        np.uint16 if mono16 else np.uint8)
    msg = reference_image(image, 1_075_000_000, frame, encoding, size)
    msg.is_bigendian = int(mono16)  # a flag passed on as it came
    data = serialize_message(msg)
    decoded = decode_image(data)
    reference = deserialize_message(data, Image)
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec, decoded.header.frame_id) == (
        reference.header.stamp.sec, reference.header.stamp.nanosec, reference.header.frame_id)
    assert (decoded.height, decoded.width, decoded.encoding, decoded.is_bigendian,
            decoded.step) == (reference.height, reference.width, reference.encoding,
                              reference.is_bigendian, reference.step)
    assert bytes(decoded.data) == bytes(reference.data)
    np.testing.assert_array_equal(image_from_msg(decoded), image_from_msg(reference))


def test_bytes_that_are_no_image_are_bad_messages():
    data = image_bytes(RNG.integers(0, 256, (4, 6), dtype=np.uint8), 5, 'camera')
    for end in range(len(data) - 1):  # every cut short of the last pixel
        with pytest.raises(BadMessage):
            decode_image(data[:end])
    with pytest.raises(BadMessage):
        decode_image(b'\x00\x09' + data[2:])


def full_marker() -> Marker:
    """Return a marker with every field set: colours, a texture, UV coordinates, a mesh."""
    m = header(Marker(), 123, 'odom')
    m.ns, m.id, m.type, m.action = 'every_field', -7, Marker.TRIANGLE_LIST, Marker.MODIFY
    m.pose.position.x, m.pose.orientation.w, m.scale.y = 1.5, 1.0, math.nan
    m.color = ColorRGBA(r=0.1, g=0.2, b=0.3, a=0.4)
    m.lifetime.sec, m.lifetime.nanosec, m.frame_locked = 3, 5, True
    m.points = [Point(x=1.0, y=2.0, z=3.0), Point(x=-1.0, y=math.inf, z=0.0)]
    m.colors = [ColorRGBA(r=1.0), ColorRGBA(g=0.5, a=1.0)]
    m.texture_resource = 'embedded://a'
    m.texture = header(CompressedImage(), 9, 'cam')
    m.texture.format, m.texture.data = 'png', b'\x89PNG\x01'
    m.uv_coordinates = [UVCoordinate(u=0.25, v=0.75)]
    m.text, m.mesh_resource = 'ü text', 'package://mesh.dae'
    m.mesh_file = MeshFile(filename='mesh.stl', data=b'abc')
    m.mesh_use_embedded_materials = True
    return m


@pytest.mark.parametrize('k, pose', [(0, (0.3, 0.0, 1.0)), (1, (-0.2, 0.5, -2.5)),
                                     (40, (0.0, 0.0, 0.0))])
def test_marker_array(k, pose):
    cfg = load_config([])
    msg = PlatformMarkers(cfg.plant_platform, IDEAL, cfg.path).array(
        75_000_000 * k, k, pose)
    assert_serialized_as_rclpy(marker_array_bytes(msg.markers), msg)
    msg.markers.insert(1, full_marker())  # what follows it is aligned anew
    assert_serialized_as_rclpy(marker_array_bytes(msg.markers), msg)
    assert_serialized_as_rclpy(marker_array_bytes([]), MarkerArray())


@pytest.mark.parametrize('names', [[], ['wheel_2'], list(topics.WHEEL_NAMES), ['j', 'ü_name_1']])
@pytest.mark.parametrize('stamp', STAMPS)
@pytest.mark.parametrize('fields', [
    {}, {'effort': (1.5, -2.5, 3.5)}, {'position': (0.25,), 'velocity': (-4.0,)},
    {'position': np.array([1.0, 2.0, 3.0])}, {'velocity': [math.nan], 'effort': (1e-300, 2.0)},
    {'position': (1.0,), 'velocity': (2.0, 3.0), 'effort': (4.0, 5.0, 6.0)}])
def test_joint_state(names, stamp, fields):
    msg = header(JointState(), stamp, '')
    msg.name = list(names)
    for name, values in fields.items():
        setattr(msg, name, [float(v) for v in values])
    encoder = JointStateBytes(names)
    assert_serialized_as_rclpy(encoder.encode(stamp, **fields), msg)
    assert_serialized_as_rclpy(encoder.encode(stamp, **fields), msg)  # its layout kept
