"""Message conversion and the checks that drop malformed input before it reaches the core."""

import array
import math
import struct

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from numpy.testing import assert_allclose
from omp_bag.reader import BagMessage
from omp_control.errors import BadMessage
from omp_control.model import body_to_world, world_to_body
from omp_ros import msgs, topics
from omp_ros.msgs import (
    checked_finite, checked_stamp, checked_yaw, decode, decode_fields, decode_imu,
    decode_joint_state, decode_magnetic_field, decode_odometry, decode_vector3_stamped,
    FIELD_DECODERS,
    image_from_msg, image_to_msg, imu, joint_state,
    JointStateBytes, odometry, odometry_state, quaternion, quaternion_to_yaw, serialized_stamp_ns,
    stamp_ns, to_stamp, vector3_stamped, yaw_to_quaternion)
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, MagneticField

IMAGE = (np.arange(121 * 235) % 251).astype(np.uint8).reshape(121, 235)


def test_image_round_trip():
    msg = image_to_msg(IMAGE, 1_234_000_000, 'camera')
    assert np.array_equal(image_from_msg(msg, IMAGE.shape), IMAGE)
    assert stamp_ns(msg.header.stamp) == 1_234_000_000


def test_padded_rows_are_read_by_step():
    msg = image_to_msg(IMAGE, 0, 'camera')
    padded = np.zeros((121, 240), np.uint8)
    padded[:, :235] = IMAGE
    msg.step, msg.data = 240, padded.tobytes()
    assert np.array_equal(image_from_msg(msg, IMAGE.shape), IMAGE)


def change(**fields):
    msg = image_to_msg(IMAGE, 0, 'camera')
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


@pytest.mark.parametrize('msg, reason', [
    (change(encoding='8UC3'), 'encoding'), (change(height=122), r'height \* step'),
    (change(step=200), 'step 200 < width'), (change(height=0, data=b''), 'out of range'),
    (change(width=0), 'out of range'),
    (change(height=5000, width=5000, step=5000), 'out of range'),
    (change(width=200, step=200, data=bytes(200 * 121)), 'expected 235x121')])
def test_malformed_images_are_rejected_with_the_reason(msg, reason):
    with pytest.raises(BadMessage, match=reason):
        image_from_msg(msg, IMAGE.shape)


@pytest.mark.parametrize('ns', [0, 1, 999_999_999, 1_000_000_000, 123_456_789_012])
def test_stamps_round_trip(ns):
    assert stamp_ns(to_stamp(ns)) == ns


STAMPED = [  # a message of each kind the launcher reads serialized, stamped ns
    lambda ns: Clock(clock=to_stamp(ns)),
    lambda ns: joint_state(ns, ('wheel_1', 'wheel_2', 'wheel_3'), effort=(1.0, 2.0, 3.0)),
    lambda ns: joint_state(ns, ('wheel_2',), position=(0.5,), velocity=(-1.0,)),
    lambda ns: odometry(ns, (1.0, 2.0, 0.3), (0.1, 0.0, 0.2)),
    lambda ns: vector3_stamped(ns, math.inf, math.inf, math.inf, 'camera'),
    lambda ns: Imu(header=vector3_stamped(ns, 0.0, 0.0, 0.0, 'base_link').header),
]


@pytest.mark.parametrize('make', STAMPED)
@pytest.mark.parametrize('ns', [0, 1, 999_999_999, 1_000_000_000, 75_000_000 * 1979,
                                2**31 * 1_000_000_000 - 1])
def test_a_serialized_stamp_is_the_decoded_one(make, ns):
    msg = make(ns)
    assert serialized_stamp_ns(serialize_message(msg)) == ns


def test_a_big_endian_stamp_is_read_so():
    """The CDR encapsulation's second byte says the byte order: 0 big-endian, 1 little."""
    data = bytes([0, 0, 0, 0]) + (12).to_bytes(4, 'big') + (345).to_bytes(4, 'big')
    assert serialized_stamp_ns(data) == 12_000_000_345
    assert serialized_stamp_ns(serialize_message(Clock(clock=Time(sec=12, nanosec=345)))) == \
        12_000_000_345


@pytest.mark.parametrize('data', [b'', bytes([0, 1, 0]), bytes([0, 1, 0, 0, 7]),
                                  bytes([1, 1, 0, 0]) + bytes(8), bytes([0, 9, 0, 0]) + bytes(8)])
def test_bytes_without_a_stamp_are_a_bad_message(data):
    """Too short for a stamp, or not CDR's encapsulation: BadMessage, never a struct error."""
    with pytest.raises(BadMessage):
        serialized_stamp_ns(data)


@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.5, math.pi - 1e-9])
def test_yaw_round_trip(yaw):
    assert quaternion_to_yaw(*yaw_to_quaternion(yaw)) == pytest.approx(yaw, abs=1e-12)


@pytest.mark.parametrize('values', [(1.0, float('nan')), (float('inf'),), (0.0, -float('inf'))])
def test_non_finite_values_are_bad_messages(values):
    with pytest.raises(BadMessage):
        checked_finite(*values)
    assert_allclose(checked_finite(1.0, 2.0), (1.0, 2.0))


@pytest.mark.parametrize('sec, nanosec, clock, reason', [
    (-1, 0, 0, 'no time'), (5, 10**9, 0, 'no time'), (2**31 - 1, 2**32 - 1, 0, 'no time'),
    (10, 0, 5 * 10**9, 'off the clock'), (3, 0, 5 * 10**9, 'off the clock')])
def test_stamps_that_are_no_time_or_off_the_clock_are_refused(sec, nanosec, clock, reason):
    with pytest.raises(BadMessage, match=reason):
        checked_stamp(Time(sec=sec, nanosec=nanosec), clock)


@pytest.mark.parametrize(
    'sec, nanosec, clock',
    [(5, 999_999_999, 0), (5, 0, 5 * 10**9 + 999_999_999), (2**31 - 1, 0, 0)])
def test_valid_stamps_pass(sec, nanosec, clock):
    assert checked_stamp(Time(sec=sec, nanosec=nanosec), clock) == sec * 10**9 + nanosec


@pytest.mark.parametrize(
    'q',
    [
        (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1e308, 1e308), (0.0, 0.0, 0.5, 0.5),
        (0.0, 0.0, float('nan'), 1.0), (float('inf'), 0.0, 0.0, 1.0)],
)
def test_orientations_that_are_no_unit_quaternion_are_refused(q):
    with pytest.raises(BadMessage):
        checked_yaw(*q)


@pytest.mark.parametrize('yaw', [0.0, 1.3, -3.0])
def test_unit_quaternions_give_their_yaw(yaw):
    assert checked_yaw(*yaw_to_quaternion(yaw)) == pytest.approx(yaw)


@pytest.mark.parametrize('theta', [0.0, 0.7, -2.5, math.pi])
def test_body_and_world_velocities_turn_by_the_heading(theta):
    vx, vy = body_to_world(theta, 0.3, -0.1)
    assert_allclose((vx, vy), (0.3 * math.cos(theta) + 0.1 * math.sin(theta),
                               0.3 * math.sin(theta) - 0.1 * math.cos(theta)), atol=1e-15)
    assert_allclose(world_to_body(theta, vx, vy), (0.3, -0.1), atol=1e-15)


@pytest.mark.parametrize(('pose', 'twist'), [((0.35, -0.03, 1.761), (0.001, 0.002, 0.01)),
                                             ((-1.0, 2.0, -3.0), (0.0, -0.5, -0.2))])
def test_odometry_round_trip_keeps_the_global_twist(pose, twist):
    msg = odometry(1_500_000_000, pose, twist)
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    assert stamp_ns(msg.header.stamp) == 1_500_000_000
    assert_allclose((msg.twist.twist.linear.x, msg.twist.twist.linear.y),
                    world_to_body(pose[2], twist[0], twist[1]))  # REP 105: body frame
    got_pose, got_twist = odometry_state(msg)
    assert_allclose(got_pose, pose, atol=1e-12)
    assert_allclose(got_twist, twist, atol=1e-15)


def test_odometry_state_refuses_what_is_no_state():
    msg = odometry(1, (0.0, 0.0, 0.0), (float('nan'), 0.0, 0.0))
    with pytest.raises(BadMessage, match='non-finite'):
        odometry_state(msg)
    msg = odometry(1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    msg.pose.pose.orientation.w = 2.0
    with pytest.raises(BadMessage, match='unit quaternion'):
        odometry_state(msg)


def test_builders_stamp_and_fill_what_they_are_given():
    js = joint_state(3_000_000_001, ('wheel_1', 'wheel_2'), effort=(1, 2.5))
    assert stamp_ns(js.header.stamp) == 3_000_000_001 and list(js.name) == ['wheel_1', 'wheel_2']
    assert list(js.effort) == [1.0, 2.5] and not js.position and not js.velocity
    v = vector3_stamped(7, 0.1, 0.2, math.inf, 'camera')
    assert (stamp_ns(v.header.stamp), v.header.frame_id) == (7, 'camera')
    assert (v.vector.x, v.vector.y, v.vector.z) == (0.1, 0.2, math.inf)
    q = quaternion(1.2)
    assert (q.x, q.y, q.z, q.w) == yaw_to_quaternion(1.2)


def cdr_joint_state(msg, order: str = '<') -> bytes:
    """Return a JointState's CDR bytes in byte order ``order``: a plain reference encoder."""
    out = bytearray(b'\x00\x01\x00\x00' if order == '<' else b'\x00\x00\x00\x00')

    def align(size):
        out.extend(b'\x00' * (-(len(out) - 4) % size))

    def string(text):
        align(4)
        raw = text.encode() + b'\x00'
        out.extend(struct.pack(order + 'I', len(raw)) + raw)

    out.extend(struct.pack(order + 'iI', msg.header.stamp.sec, msg.header.stamp.nanosec))
    string(msg.header.frame_id)
    align(4)
    out.extend(struct.pack(order + 'I', len(msg.name)))
    for name in msg.name:
        string(name)
    for values in (msg.position, msg.velocity, msg.effort):
        align(4)
        out.extend(struct.pack(order + 'I', len(values)))
        if len(values):
            align(8)
            out.extend(struct.pack(f'{order}{len(values)}d', *values))
    return bytes(out)


def joint_state_fields(msg) -> tuple:
    return ((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.header.frame_id,
            list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort))


JOINT_STATES = [
    (frame, names, fields)
    for frame in ('', 'a', 'odom', 'base_link')  # each padding of the strings after it
    for names in ([], ['wheel_2'], list(topics.WHEEL_NAMES), ['j', 'joint_name_12', 'ü'])
    for fields in ({}, {'position': [0.5]}, {'velocity': [-1.0, 2.0]},
                   {'effort': [1.5, -2.5, 3.5]}, {'position': [1e300], 'effort': [-0.0, 7.0]},
                   {'position': [1.0, 2.0], 'velocity': [3.0], 'effort': [math.inf]})]


@pytest.mark.parametrize('frame, names, fields', JOINT_STATES)
def test_joint_states_decode_as_rclpy_deserialises_them(frame, names, fields):
    msg = joint_state(123_456_789_012, names, **fields)
    msg.header.frame_id = frame
    reference = deserialize_message(serialize_message(msg), JointState)
    decoded = decode_joint_state(serialize_message(msg))
    assert joint_state_fields(decoded) == joint_state_fields(reference)
    assert isinstance(decoded.effort, tuple)


@pytest.mark.parametrize('order', ['<', '>'])
@pytest.mark.parametrize('frame, names, fields', JOINT_STATES[::7])
def test_joint_states_decode_in_either_byte_order(order, frame, names, fields):
    msg = joint_state(5_000_000_001, names, **fields)
    msg.header.frame_id = frame
    data = cdr_joint_state(msg, order)
    assert joint_state_fields(deserialize_message(data, JointState)) == joint_state_fields(msg)
    assert joint_state_fields(decode_joint_state(data)) == joint_state_fields(msg)


@pytest.mark.parametrize('order', ['<', '>'])
@pytest.mark.parametrize('frame, names, fields', JOINT_STATES[::5])
def test_joint_states_of_a_layout_read_before_decode_as_read_field_by_field(
        monkeypatch, order, frame, names, fields):
    monkeypatch.setattr(msgs, '_JOINT_STATE_LAYOUTS', {})
    samples = []
    for k, stamp in enumerate((0, 1, 1_074_999_999, 2**31 * 1_000_000_000 - 1)):
        numbers = {key: [v * (k + 1) - k for v in values] for key, values in fields.items()}
        msg = joint_state(stamp, names, **numbers)
        msg.header.frame_id = frame
        samples.append(cdr_joint_state(msg, order))
    for data in samples:
        decoded = decode_joint_state(data)
        assert repr(decoded) == repr(msgs._read_joint_state(data)[0])  # repr: -0.0, inf
    assert [len(v) for v in msgs._JOINT_STATE_LAYOUTS.values()] == [1]  # one layout, kept
    # the same size, encapsulation, frame_id and names, other counts: read field by field
    counts = [len(fields.get(key, ())) for key in ('position', 'velocity', 'effort')]
    if sum(counts) >= 2 and counts[0]:
        moved = {'position': [2.5] * (counts[0] - 1), 'velocity': [-1.5] * (counts[1] + 1),
                 'effort': [4.0] * counts[2]}
        msg = joint_state(7, names, **moved)
        msg.header.frame_id = frame
        data = cdr_joint_state(msg, order)
        if len(data) == len(samples[0]):
            assert repr(decode_joint_state(data)) == repr(msgs._read_joint_state(data)[0])
            assert joint_state_fields(decode_joint_state(data)) == joint_state_fields(msg)


def test_the_kept_joint_state_layouts_are_few(monkeypatch):
    monkeypatch.setattr(msgs, '_JOINT_STATE_LAYOUTS', {})
    for n in range(3 * msgs.JOINT_STATE_LAYOUTS):  # a name of every length: a size each
        decode_joint_state(cdr_joint_state(joint_state(n, ['j' * n], effort=[1.0])))
    assert sum(map(len, msgs._JOINT_STATE_LAYOUTS.values())) == msgs.JOINT_STATE_LAYOUTS
    data = cdr_joint_state(joint_state(5, ['j' * 999], effort=[2.0]))  # none kept for it
    assert joint_state_fields(decode_joint_state(data)) == (
        (0, 5), '', ['j' * 999], [], [], [2.0])


def test_bytes_that_are_no_joint_state_are_bad_messages():
    data = serialize_message(joint_state(1, topics.WHEEL_NAMES, effort=(1.0, 2.0, 3.0)))
    for end in range(len(data) - 8):  # every cut short of the last number's bytes
        with pytest.raises(BadMessage):
            decode_joint_state(data[:end])
    for bad in (b'\x00\x07' + data[2:], b'\x01\x01' + data[2:],
                data[:20] + b'\xff\xff\xff\x7f' + data[24:],  # four billion names
                data[:28] + b'\xff\xfe' + data[30:]):  # a name that is no UTF-8
        with pytest.raises(BadMessage):
            decode_joint_state(bad)


@pytest.mark.parametrize('names', [[], ['wheel_2'], list(topics.WHEEL_NAMES), ['j', 'ü_name_1']])
@pytest.mark.parametrize('stamp', [0, 1, 1_074_999_999, 2**31 * 1_000_000_000 - 1])
@pytest.mark.parametrize('fields', [
    {}, {'effort': (1.5, -2.5, 3.5)}, {'position': (0.25,), 'velocity': (-4.0,)},
    {'position': np.array([1.0, 2.0, 3.0])}, {'velocity': [math.nan], 'effort': (1e-300, 2.0)}])
def test_joint_state_bytes_are_the_joint_state_rclpy_serialises(names, stamp, fields):
    encoded = JointStateBytes(names).encode(stamp, **fields)
    reference = serialize_message(joint_state(stamp, names, **fields))
    assert len(encoded) <= len(reference)  # rclpy's buffer may end in a few spare bytes
    assert (repr(deserialize_message(encoded, JointState))
            == repr(deserialize_message(reference, JointState)))
    assert repr(joint_state_fields(decode_joint_state(encoded))) == repr(joint_state_fields(
        decode_joint_state(reference)))  # repr: NaN as NaN


def fields_of(msg) -> dict:
    """Return a message's fields (or a decoded one's) as plain numbers, strings and lists."""
    if isinstance(msg, str):
        return msg
    if isinstance(msg, (int, float)):
        return float(msg)
    if isinstance(msg, (list, tuple, np.ndarray, array.array)) and not hasattr(msg, '_fields'):
        return [fields_of(v) for v in msg]
    names = msg._fields if hasattr(msg, '_fields') else msg.get_fields_and_field_types()
    return {name: fields_of(getattr(msg, name)) for name in names}


def magnetic_field(stamp: int, frame_id: str, field, variance: float) -> MagneticField:
    msg = MagneticField()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame_id
    msg.magnetic_field.x, msg.magnetic_field.y, msg.magnetic_field.z = field
    msg.magnetic_field_covariance[::4] = variance
    return msg


def odometry_message(stamp: int, frames: tuple[str, str] | None, pose, twist) -> Odometry:
    """Return odometry()'s message with covariances, its frames (parent, child) if given."""
    msg = odometry(stamp, pose, twist)
    if frames is not None:
        msg.header.frame_id, msg.child_frame_id = frames
    msg.pose.covariance = [0.5 + i for i in range(36)]
    msg.twist.covariance = [-1.0 - i for i in range(36)]
    return msg


STAMPED = [
    (decode_vector3_stamped, Vector3Stamped, vector3_stamped(stamp, *v, frame))
    for stamp, frame, v in [(0, '', (0.0, 0.0, 0.0)), (1_075_000_001, 'camera', (1.5, -2.0, 3.0)),
                            (7, 'a', (math.inf, -math.inf, 1e-300)), (9, 'abcd', (1.0, 2.0, 3.0)),
                            (2**31 * 1_000_000_000 - 1, 'base_link_long', (-0.0, 5.0, 6.0))]
] + [
    (decode_imu, Imu, imu(stamp, frame, yaw, variance, rate, gravity))
    for stamp, frame, yaw, variance, rate, gravity in [
        (1, 'base_link', 0.3, (0.1, 0.2, 0.3), None, None),
        (1_000_000_000, '', -2.0, (0.0, 0.0, 1e-4), 0.5, (0.0, 0.1, 9.8)),
        (3, 'abc', 3.1, (1.0, 2.0, 3.0), -1.0, None)]
] + [
    (decode_magnetic_field, MagneticField, magnetic_field(stamp, frame, f, var))
    for stamp, frame, f, var in [(5, 'base_link', (2e-5, -1e-5, 4e-5), 1e-12),
                                 (0, '', (0.0, 0.0, 0.0), 0.0), (11, 'ab', (1.0, 2.0, 3.0), -1.0)]
] + [
    (decode_odometry, Odometry, odometry_message(stamp, frames, pose, twist))
    for stamp, frames, pose, twist in [
        (1_075_000_000, None, (0.35, -0.03, 1.761), (0.001, 0.002, 0.01)),
        (0, ('', ''), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        (3, ('a', 'ab'), (-1e300, math.inf, -3.1), (1.5, -2.5, 1e-300)),
        (2**31 * 1_000_000_000 - 1, ('odometry_frame', 'x'), (1.0, 2.0, 0.5), (3.0, 4.0, 5.0))]]


@pytest.mark.parametrize('decode, msg_type, msg', STAMPED)
def test_stamped_messages_decode_as_rclpy_deserialises_them(decode, msg_type, msg):
    data = serialize_message(msg)
    reference = fields_of(deserialize_message(data, msg_type))
    assert fields_of(decode(data)) == reference
    for end in range(len(data) - 8):  # every cut short of the last number's bytes
        with pytest.raises(BadMessage):
            decode(data[:end])
    with pytest.raises(BadMessage):
        decode(b'\x00\x09' + data[2:])


RECORDED = [(msg_type, msg) for _, msg_type, msg in STAMPED] + [
    (JointState, joint_state(stamp, names, **fields)) for stamp, (_, names, fields) in
    zip(range(0, 10**12, 10**10), JOINT_STATES[::5])] + [
    (Odometry, odometry(1_075_000_000, (0.35, -0.03, 1.761), (0.001, 0.002, 0.01)))]


@pytest.mark.parametrize('msg_type, msg', RECORDED)
def test_a_recorded_message_has_the_fields_of_its_message_object(msg_type, msg):
    type_name = msg_type.__module__.split('.')[0] + '/msg/' + msg_type.__name__
    recorded = BagMessage('/x', type_name, serialize_message(msg), 0, 0)
    fields = decode_fields(recorded)
    assert repr(fields_of(fields)) == repr(fields_of(decode(recorded)))
    assert (type_name in FIELD_DECODERS) == hasattr(fields, '_fields')  # read straight off
