"""
Every subscriber callback of every node, fed 400 generated messages (hypothesis).

NaN, inf, extremes, empty and over-long arrays, wrong names, odd stamps and malformed images:
no exception escapes a callback, nothing non-finite or out of its limit comes out (no motor
command above the supply, no speed setpoint above servo.max_speed), and each node still does
its job on good input afterwards.

The nodes are built in this process (helpers.in_process) and their callbacks called directly;
what they publish is captured at their publishers, so that a thousand messages take seconds
instead of a DDS round trip each. The examples are derandomized: every run feeds the same messages.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from helpers import drain, EXPERIMENT, in_process, PAPER
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
import numpy as np
from omp_bag.reader import BagReader
from omp_control.config import load_config
from omp_nodes.backstepping_master import MasterNode
from omp_nodes.bag_recorder import BagRecorderNode
from omp_nodes.compass import CompassNode
from omp_nodes.line_detector import LineDetectorNode
from omp_nodes.plant_sim import PlantSimNode
from omp_nodes.wheel_servo import WheelServoNode
from omp_perception.camera import CameraParams
from omp_perception.line_detector import ENCODINGS
from omp_ros import topics
from omp_ros.msgs import camera_info, image_to_msg, stamp_ns, to_stamp, yaw_to_quaternion
from omp_sim.sensors import CameraModel, compressed, encoded, Scene
import pytest
from rclpy.time import Time as RosTime
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, JointState, MagneticField

pytestmark = pytest.mark.nodes  # node processes over DDS

CFG = load_config([PAPER, EXPERIMENT])
U_MAX = CFG.u_max  # [V]
SPEED_MAX = CFG.params['servo.max_speed']  # [rad/s]
S = 1_000_000_000
PERIOD = round(CFG.period * S)  # [ns]
CLOCK0 = S  # [ns] run.clock_start

FUZZ = settings(max_examples=400, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

EXTREMES = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300, 1e9, -1e9]
# and plausible sizes
numbers = st.one_of(st.floats(), st.sampled_from(EXTREMES), st.floats(-2.0, 2.0))
over_long = st.tuples(st.lists(numbers, min_size=1, max_size=3), st.integers(4, 5000)).map(
    lambda t: (t[0] * t[1])[:t[1]])  # a few values repeated (drawing thousands is slow)
arrays = st.one_of(
    st.lists(numbers, min_size=3, max_size=3), st.lists(numbers, max_size=5), over_long)
yaws = st.floats(-10.0, 10.0)  # [rad]
names = st.one_of(
    st.just(list(topics.WHEEL_NAMES)), st.just([]),
    st.lists(st.sampled_from(['wheel_1', 'wheel_2', 'wheel_3', '', 'x' * 300]), max_size=4))
# stamps: mostly the periods of a short run (so that inputs of one period meet), some anywhere
periods = st.integers(0, 40).map(lambda k: to_stamp(CLOCK0 + k * PERIOD))
stamps = st.one_of(
    periods,
    periods,
    periods,
    st.builds(
        Time,
        sec=st.one_of(
            st.sampled_from([-(2**31), -1, 0, 2**31 - 1]), st.integers(-(2**31), 2**31 - 1)),
        nanosec=st.one_of(
            st.sampled_from([0, 10**9 - 1, 10**9, 2**32 - 1]), st.integers(0, 2**32 - 1)),
    ),
)


def joint_state(stamp: Time, name, **arrays_) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = name
    for field, values in arrays_.items():
        setattr(msg, field, values)
    return msg


@st.composite
def joint_states(draw, one_value=False):
    """
    Generate JointStates with any of position, velocity, effort.

    With ``one_value`` their arrays are mostly of one value.
    """
    value = st.one_of(st.lists(numbers, min_size=1, max_size=1), arrays) if one_value else arrays
    fields = {f: draw(value) for f in ('position', 'velocity', 'effort') if draw(st.booleans())}
    return joint_state(draw(stamps), draw(names), **fields)


@st.composite
def stamped_triples(draw, msg_type, field: str):
    """Return a ``msg_type`` with a generated stamp and generated x, y, z in ``field``."""
    msg = msg_type()
    msg.header.stamp = draw(stamps)
    v = getattr(msg, field)
    v.x, v.y, v.z = draw(numbers), draw(numbers), draw(numbers)
    return msg


@st.composite
def imus(draw):
    msg = Imu()
    msg.header.stamp = draw(stamps)
    o = msg.orientation
    if draw(st.booleans()):
        o.x, o.y, o.z, o.w = (
            yaw_to_quaternion(draw(yaws)) if draw(st.booleans()) else (0.0, 0.0, 0.0, 1.0))
    else:
        o.x, o.y, o.z, o.w = (draw(numbers) for _ in range(4))
    return msg


@st.composite
def odometries(draw):
    msg = Odometry()
    msg.header.stamp = draw(stamps)
    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    p.x, p.y = draw(numbers), draw(numbers)
    q.x, q.y, q.z, q.w = (
        yaw_to_quaternion(draw(yaws)) if draw(st.booleans()) else (draw(numbers) for _ in range(4))
    )
    tw.linear.x, tw.linear.y, tw.angular.z = draw(numbers), draw(numbers), draw(numbers)
    return msg


CAMERA = CameraParams.from_params(CFG.params)
SCENE = Scene.from_params(CFG.params)


@st.composite
def images(draw):
    """Malformed images of every kind, and well-formed ones of noise or of the floor and line."""
    kind = draw(st.sampled_from(['malformed', 'noise', 'scene']))
    stamp = stamp_ns(draw(periods))
    if kind == 'scene':
        pose = (
            draw(st.floats(0.25, 0.35)), draw(st.floats(-0.05, 0.05)),
            draw(st.floats(-math.pi, math.pi)))
        image = CameraModel(CAMERA, CFG.path, SCENE).render(pose, draw(st.integers(0, 2**31 - 1)))
        encoding = draw(st.sampled_from(sorted(ENCODINGS)))  # yuv422_yuy2 of 235 px: refused
        return image_to_msg(encoded(image, encoding), stamp, 'camera', encoding)
    if kind == 'noise':
        rng = np.random.default_rng(draw(st.integers(0, 2**32)))
        image = rng.integers(0, 256, (CAMERA.height, CAMERA.width), dtype=np.uint8)
        return image_to_msg(image, stamp, 'camera')
    msg = Image()
    msg.header.stamp = draw(stamps)
    msg.encoding = draw(st.sampled_from([*ENCODINGS, '', '8UC1']))
    msg.is_bigendian = draw(st.sampled_from([0, 1, 255]))
    msg.height = draw(st.sampled_from([0, 1, CAMERA.height, CAMERA.height + 1, 2**32 - 1]))
    msg.width = draw(st.sampled_from([0, 1, CAMERA.width, CAMERA.width - 1, 2**32 - 1]))
    msg.step = draw(st.sampled_from([0, msg.width, msg.width + 3, 3 * msg.width, 2**32 - 1]))
    msg.data = draw(st.binary(max_size=3 * CAMERA.height * CAMERA.width + 8))
    return msg


@st.composite
def compressed_images(draw):
    """JPEG and PNG frames of the floor and line, the same cut or with bytes changed, and junk."""
    msg = CompressedImage()
    msg.header.stamp = draw(stamps)
    pose = (draw(st.floats(0.25, 0.35)), draw(st.floats(-0.05, 0.05)),
            draw(st.floats(-math.pi, math.pi)))
    image = CameraModel(CAMERA, CFG.path, SCENE).render(pose, draw(st.integers(0, 2**31 - 1)))
    data, msg.format = compressed(
        image, draw(st.sampled_from(['mono8', 'bgr8'])), draw(st.sampled_from(['jpeg', 'png'])),
        draw(st.integers(1, 100)))
    kind = draw(st.sampled_from(['whole', 'cut', 'changed', 'junk']))
    if kind == 'cut':
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif kind == 'changed':
        changed = bytearray(data)
        for _ in range(draw(st.integers(1, 20))):
            changed[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        data = bytes(changed)
    elif kind == 'junk':
        data = draw(st.binary(max_size=4096))
        msg.format = draw(st.sampled_from([msg.format, 'jpeg', 'png', 'tiff', '']))
    msg.data = data
    return msg


@st.composite
def camera_infos(draw):
    """Camera infos of the calibration (two in three), or of other sizes, any focal lengths."""
    msg = camera_info(CAMERA, stamp_ns(draw(periods)), 'camera')
    if draw(st.integers(0, 2)):
        return msg
    msg.width = draw(st.sampled_from([CAMERA.width, CAMERA.width + 1, 0, 640, 2**32 - 1]))
    msg.height = draw(st.sampled_from([CAMERA.height, 0, 480]))
    k = list(msg.k)
    k[0], k[4] = draw(st.one_of(st.just(k[0]), numbers)), draw(st.one_of(st.just(k[4]), numbers))
    msg.k = k
    return msg


# --- nodes in this process, their publishers captured ------------------------------------------

def assert_commands_safe(msgs, field: str, limit: float) -> None:
    for m in msgs:
        values = list(getattr(m, field))
        assert len(values) >= 1
        assert all(math.isfinite(v) and abs(v) <= limit for v in values), values


def assert_finite_vectors(msgs) -> None:
    for m in msgs:
        assert all(math.isfinite(c) for c in (m.vector.x, m.vector.y, m.vector.z)), m.vector


# --- wheel servo --------------------------------------------------------------------------------

@pytest.mark.parametrize('mode', ['voltage', 'velocity'])
def test_wheel_servo_survives_generated_messages(tmp_path, domain, mode):
    overrides = {'wheel': 2, 'servo.mode': mode}
    with in_process(WheelServoNode, tmp_path, domain, overrides) as (node, out):
        voltage_topic, speed_topic = topics.wheel_voltage(2), topics.wheel_speed(2)

        @FUZZ
        @given(st.sampled_from(['encoders', 'command']), joint_states())
        def feed(which, msg):
            (node.on_encoders if which == 'encoders' else node.on_command)(msg)
            assert_commands_safe(drain(out, voltage_topic), 'effort', U_MAX)
            for m in drain(out, speed_topic):
                assert math.isfinite(m.position[0]) and math.isfinite(m.velocity[0])

        feed()
        assert node.dropped > 0
        # still a servo: a valid command after a fresh encoder reading is applied
        t = node.servo.now + PERIOD  # the next period on the servo's clock
        node.on_encoders(
            joint_state(to_stamp(t), list(topics.WHEEL_NAMES), position=[0.0, 0.0, 0.0]))
        node.on_command(joint_state(to_stamp(t), list(topics.WHEEL_NAMES), effort=[1.0, 2.0, 3.0],
                                    velocity=[0.1, 0.2, 0.3]))
        applied = drain(out, voltage_topic)
        assert applied and applied[-1].effort[0] != 0.0 and stamp_ns(applied[-1].header.stamp) == t


# --- master --------------------------------------------------------------------------------------

def line_msg(t: Time, e) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp, (msg.vector.x, msg.vector.y, msg.vector.z) = t, e
    return msg


def heading_msg(t: Time, yaw: float) -> Imu:
    msg = Imu()
    msg.header.stamp = t
    o = msg.orientation
    o.x, o.y, o.z, o.w = yaw_to_quaternion(yaw)
    return msg


@pytest.mark.parametrize('mode', ['voltage', 'velocity'])
def test_master_camera_callbacks_survive_generated_messages(tmp_path, domain, mode):
    with in_process(MasterNode, tmp_path, domain, {'servo.mode': mode}) as (node, out):
        field, limit = ('effort', U_MAX) if mode == 'voltage' else ('velocity', SPEED_MAX)
        period = [0]
        answered = []
        clock = node.get_clock()

        @FUZZ
        @given(st.data())
        def feed(data):
            """
            Feed one period's five inputs in any order.

            Each is plausible (any size the checks let through) or generated.
            """
            period[0] += 1
            t = to_stamp(CLOCK0 + period[0] * PERIOD)
            clock.set_ros_time_override(RosTime(nanoseconds=stamp_ns(t)))  # as /clock does
            plausible = st.floats(-0.9, 0.9)  # [m] and [rad]
            # mostly plausible, so that many periods complete
            good = lambda: data.draw(st.integers(0, 9)) < 8  # noqa: E731
            inputs = [
                lambda: node.on_line(
                    line_msg(t, data.draw(st.tuples(plausible, plausible, plausible)))
                    if good()
                    else data.draw(stamped_triples(Vector3Stamped, 'vector'))
                ),
                lambda: node.on_heading(
                    heading_msg(t, data.draw(yaws)) if good() else data.draw(imus())),
            ] + [
                lambda i=i: node.on_speed(
                    i,
                    joint_state(t, [], velocity=[data.draw(st.floats(-SPEED_MAX, SPEED_MAX))])
                    if good()
                    else data.draw(joint_states(one_value=True)),
                )
                for i in (1, 2, 3)
            ]
            for feed_one in data.draw(st.permutations(inputs)):
                feed_one()
            commands = drain(out, topics.COMMANDS)
            assert_commands_safe(commands, field, limit)
            answered.extend(any(getattr(c, field)) for c in commands)
            for topic in (topics.E_P, topics.E_B, topics.LYAPUNOV):
                assert_finite_vectors(drain(out, topic))

        feed()
        assert node.dropped > 0 and sum(answered) > 100  # it drove on many of the periods
        # still a master: after line_resume_frames good periods it drives again
        last = node.last[0]
        for k in range(1, CFG.params['master.line_resume_frames'] + 2):
            t = to_stamp(last + k * PERIOD)
            clock.set_ros_time_override(RosTime(nanoseconds=stamp_ns(t)))
            node.on_line(line_msg(t, (0.002, 0.0, 0.01)))
            node.on_heading(heading_msg(t, math.pi / 2))
            for i in (1, 2, 3):
                node.on_speed(i, joint_state(t, [topics.WHEEL_NAMES[i - 1]], velocity=[0.1 * i]))
        commands = drain(out, topics.COMMANDS)
        assert_commands_safe(commands, field, limit)
        assert stamp_ns(commands[-1].header.stamp) == stamp_ns(t) and any(
            getattr(commands[-1], field))


@pytest.mark.parametrize('kappa, dropped', [
    (3.3, False), (math.inf, True), (math.nan, True), (1e6, True), (-2e3, True)])
def test_master_drops_a_line_curvature_no_camera_sees(tmp_path, domain, kappa, dropped):
    """Fused curvature: non-finite or beyond a 1 mm radius is counted and dropped."""
    overrides = {'master.curvature_source': 'fused'}
    with in_process(MasterNode, tmp_path, domain, overrides) as (node, _):
        t = to_stamp(CLOCK0 + PERIOD)
        node.get_clock().set_ros_time_override(RosTime(nanoseconds=stamp_ns(t)))
        before = node.dropped
        node.on_curvature(line_msg(t, (kappa, 7.0, 0.0)))
        assert node.dropped == before + dropped
        node.on_curvature(line_msg(t, (math.inf, math.inf, math.inf)))
        assert node.dropped == before + dropped  # "none measured" is no bad message


def test_master_ground_truth_callback_survives_generated_messages(tmp_path, domain):
    with in_process(MasterNode, tmp_path, domain, config=(PAPER,)) as (node, out):
        @FUZZ
        @given(odometries())
        def feed(msg):
            node.on_odom(msg)
            assert_commands_safe(drain(out, topics.COMMANDS), 'effort', U_MAX)
            for topic in (topics.E_P, topics.E_B, topics.LYAPUNOV):
                assert_finite_vectors(drain(out, topic))

        feed()
        assert node.dropped > 0


# --- sensors -------------------------------------------------------------------------------------

def test_line_detector_survives_generated_images(tmp_path, domain):
    with in_process(LineDetectorNode, tmp_path, domain) as (node, out):
        found = []

        @FUZZ
        @given(images())
        def feed(msg):
            node.on_image(msg)
            for m in drain(out, topics.LINE):
                v = (m.vector.x, m.vector.y, m.vector.z)
                assert all(math.isfinite(c) for c in v) or all(c == math.inf for c in v), v
                found.append(math.isfinite(v[0]))
            for m in drain(out, topics.LINE_POINTS):
                assert all(math.isfinite(p.x) and math.isfinite(p.y) for p in m.polygon.points)

        feed()
        assert node.dropped > 0 and any(found) and not all(found)


def test_line_detector_survives_generated_compressed_images_and_camera_infos(tmp_path, domain):
    overrides = {'line_detector.transport': 'compressed'}
    with in_process(LineDetectorNode, tmp_path, domain, overrides) as (node, out):
        found = []

        @FUZZ
        @given(st.one_of(compressed_images(), compressed_images(), camera_infos()))
        def feed(msg):
            if isinstance(msg, CameraInfo):
                node.on_camera_info(msg)
            else:
                node.on_compressed(msg)
            for m in drain(out, topics.LINE):
                v = (m.vector.x, m.vector.y, m.vector.z)
                assert all(math.isfinite(c) for c in v) or all(c == math.inf for c in v), v
                assert node.info_refused is None  # a refused camera_info: no line at all
                found.append(math.isfinite(v[0]))

        feed()
        assert node.dropped > 0
        # and after all of it, the calibration's camera_info and a whole frame of the line: a line
        node.on_camera_info(camera_info(CAMERA, CLOCK0, 'camera'))
        g = CFG.path.sample(0.0)
        msg = CompressedImage()
        msg.header.stamp = to_stamp(CLOCK0)
        msg.data, msg.format = compressed(CameraModel(CAMERA, CFG.path, SCENE).render(
            (float(g.x), float(g.y), float(g.heading)), 1), 'mono8', 'png', 1)
        node.on_compressed(msg)
        [line] = drain(out, topics.LINE)
        assert math.isfinite(line.vector.x), (found[-20:], node.camera, node.info_refused)


def test_compass_survives_generated_fields(tmp_path, domain):
    with in_process(CompassNode, tmp_path, domain) as (node, out):
        @FUZZ
        @given(stamped_triples(MagneticField, 'magnetic_field'))
        def feed(msg):
            node.on_field(msg)
            for m in drain(out, topics.HEADING):
                o = m.orientation
                q = (o.x, o.y, o.z, o.w)
                assert all(math.isfinite(c) for c in q) and abs(math.hypot(*q) - 1.0) < 1e-9, q

        feed()
        assert node.dropped > 0


# --- plant and recorder --------------------------------------------------------------------------

def test_plant_survives_generated_voltages(tmp_path, domain):
    with in_process(PlantSimNode, tmp_path, domain) as (node, out):
        @FUZZ
        @given(st.integers(1, 3), st.data())
        def feed(i, data):
            msg = data.draw(joint_states(one_value=True))
            if data.draw(st.booleans()):
                # the frame it waits for: it may advance
                msg.header.stamp = to_stamp(node.sim.stamp)
            node.on_voltage(i, msg)
            assert all(math.isfinite(v) for v in node.sim.plant.x)
            for m in drain(out, topics.ENCODERS):
                assert all(math.isfinite(a) for a in m.position)
            for m in drain(out, topics.ODOM):
                tw = m.twist.twist
                assert all(math.isfinite(v) for v in (tw.linear.x, tw.linear.y, tw.angular.z))

        feed()
        assert node.dropped > 0
        k = node.sim.k  # still a plant: the three voltages of its frame advance it one period
        for i in (1, 2, 3):
            node.on_voltage(
                i, joint_state(to_stamp(node.sim.stamp), [topics.WHEEL_NAMES[i - 1]], effort=[1.0])
            )
        assert node.sim.k == k + 1


def test_recorder_survives_generated_messages(tmp_path, domain):
    folder = tmp_path / 'bag'
    with in_process(
        BagRecorderNode, tmp_path, domain, {'bag.folder': str(folder)}, config=(PAPER,)
    ) as (node, _):
        node.bag.add_topic('/fuzz', 'sensor_msgs/msg/JointState', [])
        written = []

        @FUZZ
        @given(st.binary(max_size=4096))
        def feed(data):
            node.on_message('/fuzz', data)
            written.append(data)

        feed()
    assert [m.data for m in BagReader(folder).messages()] == written
