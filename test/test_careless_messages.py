"""
Careless messages on every topic a node subscribes: counted and dropped, never a motor command.

The bytes of each input a node decodes itself (omp_ros.msgs' decoders), cut short, padded,
with a byte changed and with frame ids of odd lengths, no NUL, a NUL inside or bytes that are
not UTF-8: a decoder reads a message as rclpy does or refuses it, never reads one rclpy
refuses, and the node counts and drops each one it refuses. Then whole messages with careless
fields (lengths of name, position, velocity and effort, NaN and inf, stamps that are no time
or far off the clock, an Image of the wrong step, size, encoding or no data, a CameraInfo of
another size, an Imu without a rotation): each is counted and dropped, nothing comes out of
it, and the same message made right is answered. Last, the bytes published over DDS to the
node processes (rclpy's ``Publisher.publish(bytes)``): they live on and answer after.

The nodes are built in this process (helpers.in_process) and fed at their subscriptions'
callbacks, as the executor does; what they publish is captured at their publishers.
"""

from __future__ import annotations

from array import array
import math
import struct
import time

from geometry_msgs.msg import Vector3Stamped
from helpers import drain, EXPERIMENT, in_process, PAPER, wait_until
import numpy as np
from omp_control.config import load_config
from omp_control.errors import BadMessage
from omp_control.parameters import default_of
from omp_nodes.backstepping_master import MasterNode
from omp_nodes.compass import CompassNode
from omp_nodes.line_detector import LineDetectorNode
from omp_nodes.plant_sim import PlantSimNode
from omp_nodes.wheel_servo import WheelServoNode
from omp_perception.camera import CameraParams
from omp_ros import qos, topics
from omp_ros.msgs import (
    camera_info, decode_imu, decode_joint_state, decode_magnetic_field, decode_vector3_stamped,
    deserialized, image_to_msg, imu, joint_state, stamp_ns, to_stamp, vector3_stamped)
import pytest
from rclpy.serialization import serialize_message
from rclpy.time import Time as RosTime
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState, MagneticField

pytestmark = pytest.mark.nodes  # an rclpy context in this process, node processes over DDS

CFG = load_config([PAPER, EXPERIMENT])
CAMERA = CameraParams.from_params(CFG.params)
S = 1_000_000_000  # [ns]
PERIOD = round(CFG.period * S)  # [ns]
T0 = S + 10 * PERIOD  # [ns] the period the tests feed, on the nodes' clock
WHEELS = list(topics.WHEEL_NAMES)
FRAME_END = 16  # [B] a serialized header's frame_id begins here (its length before it)


def magnetic_field(stamp: int, frame_id: str = 'mag') -> MagneticField:
    msg = MagneticField()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), frame_id
    msg.magnetic_field.x, msg.magnetic_field.y = 2e-5, 1e-5  # [T]
    return msg


def heading(stamp: int, yaw: float = 0.3) -> Imu:
    return imu(stamp, 'imu', yaw, (1e6, 1e6, 1e-4), acceleration=(0.0, 0.0, 9.81))


#: each decoder, its message type and a valid message
DECODERS = {
    'joint_state': (decode_joint_state, JointState, joint_state(
        T0, WHEELS, position=[0.1, 0.2, 0.3], velocity=[1.0, 2.0, 3.0], effort=[4.0, 5.0, 6.0])),
    'joint_state_one': (decode_joint_state, JointState, joint_state(T0, ['wheel_1'], [0.5])),
    'vector3_stamped': (decode_vector3_stamped, Vector3Stamped,
                        vector3_stamped(T0, 0.001, 0.002, 0.01, 'camera')),
    'imu': (decode_imu, Imu, heading(T0)),
    'magnetic_field': (decode_magnetic_field, MagneticField, magnetic_field(T0)),
}


def with_frame_id(data: bytes, raw: bytes, length: int | None = None) -> bytes:
    """Return a serialized message whose frame_id is ``raw`` (its length field ``length``)."""
    (n,) = struct.unpack_from('<I', data, FRAME_END - 4)
    rest = data[FRAME_END + n + (-n % 4):]  # what follows frame_id, from an aligned offset
    n = len(raw) if length is None else length
    return data[:FRAME_END - 4] + struct.pack('<I', n) + raw + bytes(-len(raw) % 4) + rest


def careless_bytes(data: bytes, family: str) -> list[bytes]:
    """Return the careless variants of a valid message's bytes of ``family``."""
    if family == 'truncated':
        return [data[:n] for n in range(len(data))]
    if family == 'padded':
        return [data + pad for pad in (b'\x00', b'\xff' * 3, b'\xff' * 64, bytes(4096))]
    if family == 'byte_changed':
        return [data[:i] + bytes([v]) + data[i + 1:]
                for i in range(1, len(data)) for v in (0, 1, 0x7f, 0x80, 0xff)]
    assert family == 'frame_id'
    odd = [with_frame_id(data, b'x' * n + b'\x00') for n in range(8)]
    return odd + [
        with_frame_id(data, b''),  # length 0: not even its NUL
        with_frame_id(data, b'ab'),  # no NUL
        with_frame_id(data, b'a\x00b\x00'),  # a NUL inside
        with_frame_id(data, b'\x00\x00'),
        with_frame_id(data, b'\xff\xfe\x00'),  # not UTF-8
        with_frame_id(data, b'\xc3\x00'),  # a UTF-8 sequence cut
        with_frame_id(data, b'ab\x00', length=2**32 - 1),  # longer than the message
        with_frame_id(data, b'ab\x00', length=len(data)),
    ]


FAMILIES = ('truncated', 'padded', 'byte_changed', 'frame_id')


def fields(msg) -> tuple:
    """Return every field of a message or of a decoder's tuple, floats as their bits."""
    if isinstance(msg, (int, str)):
        return (msg,)
    if isinstance(msg, float):
        return (struct.pack('<d', msg),)
    if isinstance(msg, (list, tuple, array, np.ndarray)) and not hasattr(msg, '_fields'):
        return (len(msg), *(f for v in msg for f in fields(v)))
    names = msg._fields if hasattr(msg, '_fields') else msg.get_fields_and_field_types()
    return tuple(f for name in names for f in fields(getattr(msg, name)))


def decoded(decode, data: bytes):
    try:
        return decode(data)
    except BadMessage:
        return None


@pytest.mark.parametrize('family', FAMILIES)
@pytest.mark.parametrize('decoder', sorted(DECODERS))
def test_a_decoder_reads_what_rclpy_reads_or_refuses(decoder, family):
    decode, msg_type, msg = DECODERS[decoder]
    refused = 0
    for data in careless_bytes(serialize_message(msg), family):
        ours = decoded(decode, data)
        theirs = decoded(lambda d: deserialized(d, msg_type), data)
        if ours is None:
            refused += 1
            continue
        assert theirs is not None, f'{data.hex()} read, rclpy refuses it'
        assert fields(ours) == fields(theirs), data.hex()
        if family == 'padded':  # what follows a message is no part of it (rclpy's slack)
            assert fields(ours) == fields(msg)
    if family in ('truncated', 'frame_id'):
        assert refused >= {'truncated': len(serialize_message(msg)) - 12, 'frame_id': 8}[family]


@pytest.mark.parametrize('raw', [b'', b'ab', b'a\x00b\x00', b'\x00\x00', b'\xff\xfe\x00',
                                 b'\xc3\x00'])
@pytest.mark.parametrize('decoder', sorted(DECODERS))
def test_a_decoder_refuses_a_frame_id_not_ended_by_its_one_nul_or_not_utf8(decoder, raw):
    decode, _, msg = DECODERS[decoder]
    with pytest.raises(BadMessage, match='string|utf-8'):
        decode(with_frame_id(serialize_message(msg), raw))


# --- the nodes, fed at their subscriptions ---------------------------------------------------

class Fed:
    """A node built in this process, its clock at T0, fed at its subscriptions."""

    def __init__(self, node, out):
        self.node, self.out = node, out
        self.subs = {s.topic_name: s for s in node.subscriptions}
        self.set_clock(T0)

    def set_clock(self, t: int) -> None:
        self.node.get_clock().set_ros_time_override(RosTime(nanoseconds=t))

    def feed(self, topic: str, msg) -> None:
        """Hand ``msg`` (a message, or bytes) to the node's subscription of ``topic``."""
        sub = self.subs[topic]
        if sub.raw and not isinstance(msg, bytes):
            msg = serialize_message(msg)
        elif not sub.raw and isinstance(msg, bytes):
            msg = deserialized(msg, sub.msg_type)
        sub.callback(msg)

    def published(self, topic: str) -> list:
        return drain(self.out, topic)


def servo_ready(fed: Fed, missing: str, t: int) -> None:
    """Give the servo its clock (an encoder reading at t [ns])."""
    fed.feed(topics.ENCODERS, joint_state(t, WHEELS, position=[0.0, 0.0, 0.0]))
    fed.published(topics.wheel_voltage(2))


def master_ready(fed: Fed, missing: str, t: int) -> None:
    """Give the master every input of the period t [ns] but ``missing`` (its topic)."""
    inputs = {topics.LINE: vector3_stamped(t, 0.001, 0.002, 0.01),
              topics.LINE_CURVATURE: vector3_stamped(t, 3.3, 1.0, 0.0),
              topics.HEADING: heading(t, 1.6)}
    inputs.update({topics.wheel_speed(i): joint_state(t, [WHEELS[i - 1]], velocity=[0.2])
                   for i in (1, 2, 3)})
    for topic, msg in inputs.items():
        if topic != missing and topic in fed.subs:
            fed.feed(topic, msg)
    assert not fed.published(topics.COMMANDS)


def plant_ready(fed: Fed, missing: str, t: int) -> None:
    """Give the plant its frame's (stamped t [ns]) voltages but ``missing``'s."""
    for i in (1, 2, 3):
        if topics.wheel_voltage(i) != missing:
            fed.feed(topics.wheel_voltage(i), joint_state(t, [WHEELS[i - 1]], effort=[1.0]))
    fed.published(topics.ENCODERS)


def blank_image(stamp: int) -> Image:
    return image_to_msg(np.zeros((CAMERA.height, CAMERA.width), np.uint8), stamp, 'camera')


#: node, its parameters, the topic fed, a valid message for it (of T0, or of the plant's
#: frame), the topic a motor command (or the node's answer) comes out on, and its set-up
CASES = {
    'servo_command': (WheelServoNode, {'wheel': 2}, topics.COMMANDS,
                      lambda t: joint_state(t, WHEELS, effort=[1.0, 2.0, 3.0]),
                      topics.wheel_voltage(2), servo_ready),
    'servo_encoders': (WheelServoNode, {'wheel': 2}, topics.ENCODERS,
                       lambda t: joint_state(t, WHEELS, position=[0.1, 0.2, 0.3]),
                       topics.wheel_speed(2), None),
    'master_line': (MasterNode, {}, topics.LINE,
                    lambda t: vector3_stamped(t, 0.001, 0.002, 0.01), topics.COMMANDS,
                    master_ready),
    'master_heading': (MasterNode, {}, topics.HEADING, lambda t: heading(t, 1.6),
                       topics.COMMANDS, master_ready),
    'master_speed': (MasterNode, {}, topics.wheel_speed(3),
                     lambda t: joint_state(t, ['wheel_3'], velocity=[0.2]), topics.COMMANDS,
                     master_ready),
    'master_curvature': (MasterNode, {'master.curvature_source': 'fused'},
                         topics.LINE_CURVATURE, lambda t: vector3_stamped(t, 3.3, 1.0, 0.0),
                         topics.COMMANDS, master_ready),
    'compass_field': (CompassNode, {}, topics.MAG, magnetic_field, topics.HEADING, None),
    'compass_imu': (CompassNode, {'compass.source': 'imu'}, topics.IMU, heading,
                    topics.HEADING, None),
    'plant_voltage': (PlantSimNode, {}, topics.wheel_voltage(3),
                      lambda t: joint_state(t, ['wheel_3'], effort=[1.0]), topics.ENCODERS,
                      plant_ready),
    'detector_image': (LineDetectorNode, {}, topics.IMAGE, blank_image, topics.LINE, None),
}


def next_period(fed: Fed, case: str, k: int) -> int:
    """Return the stamp [ns] of the k-th period fed (the plant's: its frame's), set up."""
    node_class, overrides, topic, good, answer, ready = CASES[case]
    t = fed.node.sim.stamp if case.startswith('plant') else T0 + k * PERIOD
    fed.set_clock(t)
    if ready is not None:
        ready(fed, topic, t)
    return t


@pytest.mark.parametrize('case', [c for c in CASES if not c.startswith('detector')])
def test_a_node_drops_careless_bytes(tmp_path, domain, case):
    """Each message its decoder refuses is counted and dropped, and nothing comes of it."""
    node_class, overrides, topic, good, answer, ready = CASES[case]
    with in_process(node_class, tmp_path, domain, overrides) as (node, out):
        fed = Fed(node, out)
        decode = {JointState: decode_joint_state, Vector3Stamped: decode_vector3_stamped,
                  Imu: decode_imu, MagneticField: decode_magnetic_field}[fed.subs[topic].msg_type]
        for k, family in enumerate(FAMILIES):
            data = serialize_message(good(next_period(fed, case, k)))
            refused = [b for b in careless_bytes(data, family) if decoded(decode, b) is None]
            assert refused or family == 'padded'
            before = node.dropped
            for b in refused:
                fed.feed(topic, b)
                assert not fed.published(answer), (family, b.hex())
            assert node.dropped == before + len(refused), family
            fed.feed(topic, data)  # the message itself: answered
            assert fed.published(answer), family


def test_the_detector_drops_bytes_that_are_no_camera_info(tmp_path, domain):
    """Bytes that are no CameraInfo are counted and dropped: the last valid one stands."""
    with in_process(LineDetectorNode, tmp_path, domain) as (node, out):
        fed = Fed(node, out)
        data = serialize_message(camera_info(CAMERA, T0, 'camera'))
        fed.feed(topics.CAMERA_INFO, data)
        assert node.intrinsics is not None and node.info_refused is None
        junk = [b for family in FAMILIES for b in careless_bytes(data, family)
                if decoded(lambda d: deserialized(d, CameraInfo), b) is None]
        assert len(junk) > len(data)
        before = node.dropped
        for b in junk:
            fed.feed(topics.CAMERA_INFO, b)
        assert node.dropped == before + len(junk) and node.info_refused is None
        fed.feed(topics.IMAGE, blank_image(T0))
        assert fed.published(topics.LINE)


def nan_in(field: str):
    def change(msg):
        setattr(msg, field, [math.nan] * len(getattr(msg, field)))
    return change


def set_stamp(sec: int, nanosec: int = 0):
    def change(msg):
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return change


def set_attr(**values):
    def change(msg):
        for name, value in values.items():
            setattr(msg, name, value)
    return change


def set_vector(field: str, *values: float):
    def change(msg):
        v = getattr(msg, field)
        for name, value in zip('xyzw', values):
            setattr(v, name, value)
    return change


def set_covariance(field: str, index: int, value: float):
    def change(msg):
        c = list(getattr(msg, field))
        c[index] = value
        setattr(msg, field, c)
    return change


def odd_frame_id(raw: bytes):
    return lambda data: with_frame_id(data, raw)


STAMPS = {  # stamps that are no time, or far off the clock
    'sec_negative': set_stamp(-1), 'sec_min': set_stamp(-2**31),
    'nanosec_1e9': set_stamp(1, 10**9), 'nanosec_max': set_stamp(1, 2**32 - 1),
    'huge': set_stamp(2**31 - 1, 999_999_999), 'zero': set_stamp(0),
    'ahead': lambda msg: setattr(msg.header.stamp, 'sec', msg.header.stamp.sec + 5),
    'behind': lambda msg: setattr(msg.header.stamp, 'sec', msg.header.stamp.sec - 2),
}
FRAME_IDS = {'frame_id_no_nul': odd_frame_id(b'camera'),
             'frame_id_nul_inside': odd_frame_id(b'cam\x00era\x00'),
             'frame_id_not_utf8': odd_frame_id(b'cam\xe9ra\x00')}

#: case -> careless variant -> how it is made from the valid message (a message changed in
#: place, or, for a function of bytes, its serialized bytes changed)
CARELESS = {
    'servo_command': {
        'two_efforts': set_attr(effort=[1.0, 2.0]), 'four_efforts': set_attr(effort=[1.0] * 4),
        'no_effort': set_attr(effort=[]), 'names_reordered': set_attr(name=WHEELS[::-1]),
        'two_names': set_attr(name=WHEELS[:2]), 'names_wrong': set_attr(name=['a', 'b', 'c']),
        'nan': nan_in('effort'), 'inf': set_attr(effort=[math.inf, -math.inf, 1.0]),
        'velocities_only': set_attr(effort=[], velocity=[1.0, 2.0, 3.0]),
        **STAMPS, **FRAME_IDS},
    'servo_encoders': {
        'two_positions': set_attr(position=[0.1, 0.2]), 'no_position': set_attr(position=[]),
        'nan': nan_in('position'), 'inf': set_attr(position=[0.0, math.inf, 0.0]),
        'names_wrong': set_attr(name=['wheel_1', 'wheel_1', 'wheel_1']),
        **STAMPS, **FRAME_IDS},
    'master_line': {
        'nan': set_vector('vector', math.nan, 0.0, 0.0),
        'minus_inf': set_vector('vector', -math.inf, -math.inf, -math.inf),
        'far': set_vector('vector', 5.0, 0.0, 0.0), **STAMPS, **FRAME_IDS},
    'master_heading': {
        'zero_quaternion': set_vector('orientation', 0.0, 0.0, 0.0, 0.0),
        'nan_quaternion': set_vector('orientation', math.nan, 0.0, 0.0, 1.0),
        'long_quaternion': set_vector('orientation', 0.0, 0.0, 0.0, 2.0), **STAMPS, **FRAME_IDS},
    'master_speed': {
        'no_velocity': set_attr(velocity=[]), 'two_velocities': set_attr(velocity=[0.2, 0.2]),
        'nan': nan_in('velocity'), 'inf': set_attr(velocity=[math.inf]),
        **STAMPS, **FRAME_IDS},
    'master_curvature': {
        'nan': set_vector('vector', math.nan, 1.0, 0.0), 'huge': set_vector('vector', 1e9, 1, 0),
        **STAMPS, **FRAME_IDS},
    'compass_field': {
        'nan': set_vector('magnetic_field', math.nan, 1e-5, 0.0),
        'inf': set_vector('magnetic_field', math.inf, 1e-5, 0.0),
        'vertical': set_vector('magnetic_field', 0.0, 0.0, 4e-5), **STAMPS, **FRAME_IDS},
    'compass_imu': {
        'zero_quaternion': set_vector('orientation', 0.0, 0.0, 0.0, 0.0),
        'inf_quaternion': set_vector('orientation', 0.0, 0.0, math.inf, 1.0),
        'no_orientation': set_covariance('orientation_covariance', 0, -1.0),
        'variance_negative': set_covariance('orientation_covariance', 8, -1.0),
        'variance_nan': set_covariance('orientation_covariance', 8, math.nan),
        **STAMPS, **FRAME_IDS},
    'plant_voltage': {
        'no_effort': set_attr(effort=[]), 'two_efforts': set_attr(effort=[1.0, 1.0]),
        'nan': nan_in('effort'), 'inf': set_attr(effort=[-math.inf]),
        'sec_negative': set_stamp(-1), 'nanosec_1e9': set_stamp(1, 10**9), **FRAME_IDS},
    'detector_image': {
        'step_short': set_attr(step=CAMERA.width - 1),
        'step_long': set_attr(step=CAMERA.width + 1),
        'width_other': set_attr(width=CAMERA.width - 2, step=CAMERA.width - 2,
                                data=bytes((CAMERA.width - 2) * CAMERA.height)),
        'height_other': set_attr(height=CAMERA.height - 1,
                                 data=bytes(CAMERA.width * (CAMERA.height - 1))),
        'size_zero': set_attr(height=0, width=0, step=0, data=b''),
        'size_huge': set_attr(height=2**32 - 1, width=2**32 - 1),
        'no_data': set_attr(data=b''), 'data_short': set_attr(data=bytes(CAMERA.width)),
        'encoding_unknown': set_attr(encoding='8UC1'), 'encoding_empty': set_attr(encoding=''),
        'encoding_wider': set_attr(encoding='bgr8'),
        'encoding_mono16': set_attr(encoding='mono16'),
        **STAMPS},
}


def careless_message(case: str, variant: str, stamp: int):
    """Return the careless variant of a case's valid message (bytes for a frame id's)."""
    msg = CASES[case][3](stamp)
    change = CARELESS[case][variant]
    if variant.startswith('frame_id'):
        return change(serialize_message(msg))
    change(msg)
    return msg


@pytest.mark.parametrize('case', CARELESS)
def test_a_node_drops_careless_messages(tmp_path, domain, case):
    """Each counted and dropped, nothing comes of it; the same message made right answered."""
    node_class, overrides, topic, good, answer, ready = CASES[case]
    with in_process(node_class, tmp_path, domain, overrides) as (node, out):
        fed = Fed(node, out)
        for k, variant in enumerate(CARELESS[case]):
            stamp = next_period(fed, case, k)
            before = node.dropped
            fed.feed(topic, careless_message(case, variant, stamp))
            assert node.dropped == before + 1, variant
            assert not fed.published(answer), variant
            fed.feed(topic, good(stamp))
            assert node.dropped == before + 1 and fed.published(answer), variant


@pytest.mark.parametrize('change', [
    set_attr(width=CAMERA.width + 1), set_attr(height=CAMERA.height - 1),
    set_attr(width=0, height=0), set_attr(k=[0.0] * 9), set_attr(k=[math.nan] * 9),
    set_attr(d=[0.0] * 4), set_attr(distortion_model='equidistant'),
    set_attr(d=[math.inf] * 5)])
def test_a_camera_info_that_does_not_fit_the_image_drops_the_frames(tmp_path, domain, change):
    """Its frames are counted and dropped until a valid CameraInfo comes."""
    with in_process(LineDetectorNode, tmp_path, domain) as (node, out):
        fed = Fed(node, out)
        info = camera_info(CAMERA, T0, 'camera')
        change(info)
        fed.feed(topics.CAMERA_INFO, info)
        assert node.info_refused is not None
        before = node.dropped
        fed.feed(topics.IMAGE, blank_image(T0))
        assert node.dropped == before + 1 and not fed.published(topics.LINE)
        fed.feed(topics.CAMERA_INFO, camera_info(CAMERA, T0, 'camera'))
        fed.feed(topics.IMAGE, blank_image(T0))
        assert node.info_refused is None and fed.published(topics.LINE)


@pytest.mark.parametrize('mode', ['voltage', 'velocity'])
def test_a_command_stamped_again_or_before_the_last_is_no_new_command(tmp_path, domain, mode):
    """The servo answers it with the voltage it holds (lockstep sends a period again)."""
    field = 'effort' if mode == 'voltage' else 'velocity'
    with in_process(WheelServoNode, tmp_path, domain, {'wheel': 2, 'servo.mode': mode}) as (
            node, out):
        fed = Fed(node, out)
        servo_ready(fed, topics.COMMANDS, T0)
        fed.feed(topics.COMMANDS, joint_state(T0, WHEELS, **{field: [1.0, 2.0, 3.0]}))
        (held,) = fed.published(topics.wheel_voltage(2))
        assert held.effort[0] != 0.0
        for stamp, value in ((T0, -9.0), (T0 - PERIOD // 2, -5.0), (T0 - 1, 7.0)):
            fed.feed(topics.COMMANDS, joint_state(stamp, WHEELS, **{field: [value] * 3}))
            assert [m.effort[0] for m in fed.published(topics.wheel_voltage(2))] == [
                held.effort[0]]


def test_the_master_answers_a_period_again_with_its_command(tmp_path, domain):
    """Inputs stamped for a period answered get the same command; those before it none."""
    with in_process(MasterNode, tmp_path, domain) as (node, out):
        fed = Fed(node, out)
        master_ready(fed, topics.LINE, T0)
        fed.feed(topics.LINE, vector3_stamped(T0, 0.001, 0.002, 0.01))
        (first,) = fed.published(topics.COMMANDS)
        fed.feed(topics.LINE, vector3_stamped(T0, 0.3, -0.2, 0.5))
        again = fed.published(topics.COMMANDS)
        assert [list(m.effort) for m in again] == [list(first.effort)]
        fed.feed(topics.LINE, vector3_stamped(T0 - PERIOD, 0.3, -0.2, 0.5))
        fed.feed(topics.HEADING, heading(T0 - PERIOD, 0.0))
        assert not fed.published(topics.COMMANDS)


# --- over DDS: the bytes published to the node processes --------------------------------------

JUNK = [b'', b'\x00', b'\x00\x01\x00\x00', b'\x01\x00\x00\x00' + bytes(60), b'\xff' * 64,
        b'\x00\x01\x00\x00' + b'\xff' * 200]


def test_node_processes_live_on_after_careless_bytes(start_node, probe):
    """Bytes published to each input of a servo, the compass and the detector."""
    servo = start_node('wheel_servo', '-p', 'wheel:=2', config=(PAPER, EXPERIMENT))
    compass = start_node('compass', config=(PAPER, EXPERIMENT))
    detector = start_node('line_detector', config=(PAPER, EXPERIMENT))
    voltages = probe.collect(JointState, topics.wheel_voltage(2), qos.RELIABLE)
    headings = probe.collect(Imu, topics.HEADING, qos.SENSOR)
    lines = probe.collect(Vector3Stamped, topics.LINE, qos.SENSOR)
    pubs = {
        topics.ENCODERS: (probe.publisher(JointState, topics.ENCODERS, qos.RELIABLE),
                          joint_state(T0, WHEELS, position=[0.0, 0.0, 0.0])),
        topics.COMMANDS: (probe.publisher(JointState, topics.COMMANDS, qos.RELIABLE),
                          joint_state(T0, WHEELS, effort=[1.0, 2.0, 3.0])),
        topics.MAG: (probe.publisher(MagneticField, topics.MAG, qos.SENSOR), magnetic_field(T0)),
        topics.CAMERA_INFO: (probe.publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR),
                             camera_info(CAMERA, T0, 'camera')),
        topics.IMAGE: (probe.publisher(Image, topics.IMAGE, qos.SENSOR), blank_image(T0)),
    }
    for pub, _ in pubs.values():
        probe.wait_for_subscribers(pub)
    probe.wait_matched_by('wheel_servo', (topics.ENCODERS, topics.COMMANDS))
    probe.wait_matched_by('compass', (topics.MAG,))
    probe.wait_matched_by('line_detector', (topics.CAMERA_INFO, topics.IMAGE))
    probe.wait_matched_by('wheel_servo', (topics.wheel_voltage(2),), kind='pub')
    for topic, (pub, msg) in pubs.items():
        good = serialize_message(msg)
        for data in JUNK + careless_bytes(good, 'truncated')[::7] + careless_bytes(
                good, 'frame_id'):
            # DDS pads a payload to 4 bytes: one cut inside its last number may arrive whole
            padded = data + bytes(-len(data) % 4)
            if all(decoded(lambda d: deserialized(d, pub.msg_type), d) is None
                   for d in (data, padded)):
                pub.publish(data)
    time.sleep(1.0)
    assert [m for m in voltages if m.effort[0] != 0.0] == []  # no motor command of them
    assert not headings and not lines
    for proc in (servo, compass, detector):
        assert proc.returncode is None, proc.output()
    # still nodes: each answers its input
    pubs[topics.ENCODERS][0].publish(pubs[topics.ENCODERS][1])
    probe.exchange(pubs[topics.COMMANDS][0], pubs[topics.COMMANDS][1], voltages,
                   lambda box: any(m.effort[0] != 0.0 for m in box))
    probe.exchange(pubs[topics.MAG][0], pubs[topics.MAG][1], headings, bool)
    probe.exchange(pubs[topics.IMAGE][0], pubs[topics.IMAGE][1], lines, bool)
    for proc in (servo, compass, detector):  # the log's word (one line in DROP_LOG_PERIOD)
        wait_until(lambda: ' so far): ' in proc.output(), 10.0, f'{proc.name} dropping')
    assert stamp_ns(lines[-1].header.stamp) == T0
    assert all(math.isfinite(q) for m in headings for q in (
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w))


# --- the inputs rclpy used to deserialize: bytes that are none dropped by rmw, uncounted -------

ROBOT_LINK = {'servo.interface': 'ros2_control', 'servo.mode': 'velocity',
              'servo.joints': ['left_wheel_joint', 'back_wheel_joint', 'right_wheel_joint']}
ODOMETRY = {'master.error_source': 'odometry'}


@pytest.mark.parametrize('node_class, overrides, topic, msg', [
    (MasterNode, ODOMETRY, topics.pose_input('odometry'), None),
    (MasterNode, ODOMETRY, topics.PLAN, None),
    (WheelServoNode, ROBOT_LINK, topics.JOINT_STATES,
     joint_state(T0, ['left_wheel_joint', 'back_wheel_joint', 'right_wheel_joint'],
                 velocity=[0.1, 0.2, 0.3])),
    (WheelServoNode, ROBOT_LINK, topics.COMMANDS, joint_state(T0, WHEELS, velocity=[1, 2, 3])),
], ids=['master_odometry', 'master_plan', 'link_joint_states', 'link_command'])
def test_bytes_that_are_no_message_are_counted_and_dropped(
        tmp_path, domain, node_class, overrides, topic, msg):
    with in_process(node_class, tmp_path, domain, overrides, config=(PAPER,)) as (node, out):
        fed = Fed(node, out)
        sub = fed.subs[topic]
        assert sub.raw  # the node sees the bytes: it can count those that are no message
        good = serialize_message(msg if msg is not None else sub.msg_type())
        junk = [b for b in JUNK + careless_bytes(good, 'truncated')
                if decoded(lambda d: deserialized(d, sub.msg_type), b) is None]
        assert junk
        before = node.dropped
        for b in junk:
            sub.callback(b)
        assert node.dropped == before + len(junk)
        assert not any(drain(out, t) for t in (topics.COMMANDS, topics.CMD_VEL, default_of(
            'servo.command_topic')))
