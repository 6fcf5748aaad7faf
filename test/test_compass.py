"""
The heading theta from a magnetometer (tilt compensation, declination, hard iron) or an IMU.

The platform's pose is built here from rotation matrices (z-y-x: yaw theta, pitch, roll in
the ENU world, north = global +y): the field and the gravity it reads, and the orientation an
ENU IMU along base_link reports, against what the compass makes of them.
"""

import itertools
import math

from helpers import EXPERIMENT, in_process, PAPER
import numpy as np
from numpy.testing import assert_allclose
from omp_control.errors import BadMessage
from omp_control.model import wrap_angle
from omp_perception.compass import CompassParams, heading, roll_pitch, true_heading
from omp_perception.noise import COMPASS_STREAM, rng_for
from omp_ros import topics
from omp_ros.msgs import (checked_gravity, checked_orientation, checked_yaw, imu, stamp_ns,
                          to_stamp)
from omp_sim.floor import G
from omp_sim.sensors import magnetic_field
import pytest
from sensor_msgs.msg import Imu, MagneticField

H, V = 2e-5, -4e-5  # [T] horizontal (north) and vertical (up) Earth field, the defaults'
S = 1_000_000_000  # [ns] a second

THETAS = (0.0, 0.4, 1.5707963, -2.2, 3.0)  # [rad]
ROLLS = (0.0, 0.3, -0.7, 1.2)  # [rad]
PITCHES = (0.0, -0.5, 0.25, 1.1)  # [rad]
DECLINATIONS = (0.0, 0.2, -0.35)  # [rad] east of true north
OFFSETS = ((0.0, 0.0, 0.0), (3e-6, -5e-6, 8e-6))  # [T] the platform's own field


def rotation(theta: float, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Return the platform-to-world rotation R = Rz(theta) Ry(pitch) Rx(roll)."""
    cz, sz, cy, sy, cx, sx = (f(a) for a in (theta, pitch, roll) for f in (math.cos, math.sin))
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ ry @ rx


def readings(theta, roll=0.0, pitch=0.0, declination=0.0, offset=(0.0, 0.0, 0.0)):
    """
    Return what the platform reads: its field [T] and its gravity [m/s^2].

    Magnetic north lies ``declination`` east of true north (the world's +y); ``offset`` is a
    field fixed to the platform.
    """
    r = rotation(theta, roll, pitch)
    world = np.array([H * math.sin(declination), H * math.cos(declination), V])
    field = r.T @ world + np.array(offset)
    gravity = r.T @ np.array([0.0, 0.0, G])  # the specific force: +g up
    return tuple(field), tuple(gravity)


def exact(declination=0.0, offset=(0.0, 0.0, 0.0)) -> CompassParams:
    return CompassParams(noise_std=0.0, bias=0.0, resolution=0.1, declination=declination,
                         hard_iron=offset)


def off(a: float, b) -> np.ndarray:
    """Return the angle differences a - b [rad], wrapped."""
    return np.array([math.remainder(a - x, 2 * math.pi) for x in np.atleast_1d(b)])


GRID = list(itertools.product(THETAS, ROLLS, PITCHES, DECLINATIONS, OFFSETS))
POSES = list(itertools.product(THETAS, ROLLS, PITCHES))


def test_the_tilt_compensated_heading_is_the_true_heading_over_a_grid():
    """Every heading, roll, pitch, declination and hard-iron offset of the grid: theta."""
    got, want = [], []
    for theta, roll, pitch, declination, offset in GRID:
        field, gravity = readings(theta, roll, pitch, declination, offset)
        got.append(true_heading(field, exact(declination, offset), gravity))
        want.append(theta)
    assert_allclose(off(0.0, np.subtract(want, got)), 0.0, atol=1e-12)


def test_without_compensation_a_tilted_or_uncalibrated_compass_is_off():
    """Each correction matters: leave one out and the heading is off by degrees."""
    worst = {'tilt': 0.0, 'declination': 0.0, 'hard iron': 0.0}
    for theta, roll, pitch, declination, offset in GRID:
        field, gravity = readings(theta, roll, pitch, declination, offset)
        if roll or pitch:
            worst['tilt'] = max(worst['tilt'], abs(off(theta, true_heading(
                field, exact(declination, offset)))[0]))
        if declination:
            worst['declination'] = max(worst['declination'], abs(off(theta, true_heading(
                field, exact(0.0, offset), gravity))[0]))
        if any(offset):
            worst['hard iron'] = max(worst['hard iron'], abs(off(theta, true_heading(
                field, exact(declination), gravity))[0]))
    assert all(v > math.radians(10.0) for v in worst.values()), worst


@pytest.mark.parametrize(('roll', 'pitch'), list(itertools.product(ROLLS, PITCHES)))
def test_roll_and_pitch_from_the_gravity(roll, pitch):
    _, gravity = readings(0.7, roll, pitch)
    assert_allclose(roll_pitch(gravity), (roll, pitch), atol=1e-12)


def test_no_gravity_is_refused():
    with pytest.raises(BadMessage, match='no gravity'):
        true_heading(readings(0.3)[0], exact(), (0.0, 0.0, 0.0))


def test_a_field_without_a_horizontal_part_is_refused():
    with pytest.raises(BadMessage, match='no horizontal field'):
        true_heading((1e-6, -2e-6, V), exact(offset=(1e-6, -2e-6, 0.0)))


@pytest.mark.parametrize(('field', 'gravity'), [
    ((-1.8e308, 1.8e308, 1.8e308), (0.0, 1.0, 9.8)),  # the de-rotation overflows: NaN
    ((1.7e308, 1.7e308, 1.7e308), (3.0, 4.0, 8.0)),
    ((1.0e-5, 1.8e308, -1.8e308), (0.0, 9.8, 0.1))])
def test_a_field_whose_level_part_overflows_is_refused(field, gravity):
    with pytest.raises(BadMessage, match='not finite'):
        true_heading(field, exact(), gravity)
    with pytest.raises(BadMessage, match='not finite'):  # no rounding of a NaN
        heading(*field[:2], exact(), None, field[2], gravity)


@pytest.mark.parametrize('theta', THETAS)
def test_the_hard_iron_calibration_takes_out_the_simulated_platforms_field(theta):
    """compass.hard_iron (x, y, 0) against magnetometer.hard_iron (x, y): exact again."""
    field = magnetic_field(theta, H, V, hard_iron=(4e-6, -3e-6))
    assert abs(off(theta, true_heading(field, exact(offset=(4e-6, -3e-6, 0.0))))[0]) < 1e-12
    assert abs(off(theta, true_heading(field, exact()))[0]) > math.radians(5.0)


@pytest.mark.parametrize('k', range(5))
def test_the_defaults_keep_the_level_compass_digit_for_digit(k):
    """No gravity, no declination, no offset: the CMPS03 reading, bias, noise, resolution."""
    params = CompassParams(noise_std=0.3, bias=1.5, resolution=0.1)
    bx, by, bz = magnetic_field(THETAS[k], H, V)
    degrees = math.degrees(math.atan2(bx, by)) + 1.5 + rng_for(1, COMPASS_STREAM, k).normal(0, 0.3)
    reading = wrap_angle(math.radians(round(degrees / 0.1) * 0.1))
    assert heading(bx, by, params, rng_for(1, COMPASS_STREAM, k), bz) == reading


@pytest.mark.parametrize(('theta', 'roll', 'pitch'), POSES)
def test_the_measured_heading_of_a_tilted_compass_is_to_its_resolution(theta, roll, pitch):
    field, gravity = readings(theta, roll, pitch, 0.2)
    got = heading(field[0], field[1], exact(0.2), None, field[2], gravity)
    assert abs(off(theta, got)[0]) <= math.radians(0.05) + 1e-12


def product(p, q):
    """Return the Hamilton product of quaternions (x, y, z, w)."""
    (x1, y1, z1, w1), (x2, y2, z2, w2) = p, q
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


def orientation(theta, roll=0.0, pitch=0.0):
    """Return the quaternion (x, y, z, w) of rotation(theta, roll, pitch): qz qy qx."""
    qz = (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))
    qy = (0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2))
    qx = (math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2))
    return product(product(qz, qy), qx)


def rotated(q, v):
    """Return the vector v turned by the unit quaternion q."""
    x, y, z, _ = product(product(q, (*v, 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return x, y, z


@pytest.mark.parametrize(('theta', 'roll', 'pitch'), POSES)
def test_an_enu_imus_yaw_is_theta_and_agrees_with_the_compensated_compass(theta, roll, pitch):
    """
    REP 103/145: an ENU IMU's orientation is the platform-to-world rotation; its yaw is theta.

    The tilt-compensated magnetometer on the same pose reads the same theta.
    """
    q = orientation(theta, roll, pitch)
    assert_allclose(np.array([rotated(q, e) for e in np.eye(3)]).T, rotation(theta, roll, pitch),
                    atol=1e-12)  # the same pose as the field's and the gravity's
    yaw = checked_yaw(*q)
    field, gravity = readings(theta, roll, pitch)
    assert_allclose([off(theta, yaw)[0], off(yaw, true_heading(field, exact(), gravity))[0]],
                    0.0, atol=1e-12)


def test_facing_north_is_a_quarter_turn():
    """The platform's x axis along north (global +y): theta = yaw = pi/2, as the field says."""
    assert_allclose(rotated(orientation(math.pi / 2), (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0),
                    atol=1e-15)
    assert checked_yaw(*orientation(math.pi / 2)) == pytest.approx(math.pi / 2)
    assert true_heading(magnetic_field(math.pi / 2, H, V), exact()) == pytest.approx(math.pi / 2)


# --- the Imu messages ---------------------------------------------------------------------------


def imu_in(stamp=S, q=(0.0, 0.0, math.sin(0.2), math.cos(0.2)), yaw_variance=0.01,
           gravity=(0.0, 0.0, G)) -> Imu:
    """Return an IMU driver's message: orientation q (x, y, z, w), the gravity it reads."""
    msg = Imu()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), 'imu_link'
    o = msg.orientation
    o.x, o.y, o.z, o.w = q
    msg.orientation_covariance[0] = msg.orientation_covariance[4] = 1e-4
    msg.orientation_covariance[8] = yaw_variance
    a = msg.linear_acceleration
    a.x, a.y, a.z = gravity
    return msg


def broken(change) -> Imu:
    msg = imu_in()
    change(msg)
    return msg


BAD_ORIENTATIONS = [
    (lambda m: m.orientation_covariance.__setitem__(0, -1.0), 'no orientation'),
    (lambda m: setattr(m.orientation, 'w', math.nan), 'non-finite'),
    (lambda m: setattr(m.orientation, 'z', math.inf), 'non-finite'),
    (lambda m: setattr(m.orientation, 'w', math.cos(0.2) * 1.01), 'not a unit quaternion'),
    (lambda m: setattr(m.orientation, 'w', 0.0), 'not a unit quaternion'),
    (lambda m: m.orientation_covariance.__setitem__(8, -0.01), 'is no variance'),
    (lambda m: m.orientation_covariance.__setitem__(8, math.nan), 'is no variance'),
]
BAD_GRAVITIES = [
    (lambda m: m.linear_acceleration_covariance.__setitem__(0, -1.0), 'no linear acceleration'),
    (lambda m: setattr(m.linear_acceleration, 'z', math.nan), 'non-finite'),
    (lambda m: setattr(m.linear_acceleration, 'z', 0.0), 'no gravity'),
]


def test_checked_orientation_gives_the_yaw_and_its_variance():
    assert checked_orientation(imu_in()) == (pytest.approx(0.4), 0.01)
    assert checked_gravity(imu_in()) == (0.0, 0.0, G)


@pytest.mark.parametrize(('change', 'reason'), BAD_ORIENTATIONS)
def test_an_unusable_orientation_is_refused_with_its_reason(change, reason):
    with pytest.raises(BadMessage, match=reason):
        checked_orientation(broken(change))


@pytest.mark.parametrize(('change', 'reason'), BAD_GRAVITIES)
def test_an_unusable_gravity_is_refused_with_its_reason(change, reason):
    with pytest.raises(BadMessage, match=reason):
        checked_gravity(broken(change))


def test_the_imu_builder_marks_what_it_does_not_provide():
    """REP 145: -1 in element 0 of the covariance of a field not provided."""
    heading_only = imu(5, 'base_link', 1.0, (1e6, 1e6, 0.02))
    assert heading_only.angular_velocity_covariance[0] == -1.0
    assert heading_only.linear_acceleration_covariance[0] == -1.0
    assert_allclose(heading_only.orientation_covariance, np.diag((1e6, 1e6, 0.02)).ravel())
    full = imu(5, 'base_link', 1.0, (0.0, 0.0, 0.0), 0.25, (0.0, 0.0, G))
    assert full.angular_velocity.z == 0.25 and full.linear_acceleration.z == G
    assert full.angular_velocity_covariance[0] == full.linear_acceleration_covariance[0] == 0.0
    assert stamp_ns(full.header.stamp) == 5 and checked_orientation(full)[0] == 1.0


@pytest.mark.parametrize(('source', 'tilt', 'inputs'), [
    ('magnetometer', False, (topics.MAG,)), ('magnetometer', True, (topics.MAG, topics.IMU)),
    ('imu', False, (topics.IMU,)), ('imu', True, (topics.IMU,))])
def test_the_compass_takes_the_topics_of_its_source(source, tilt, inputs):
    assert topics.compass_inputs(source, tilt) == inputs


# --- the compass node and plant_sim's IMU -------------------------------------------------------


def field_in(stamp: int, field) -> MagneticField:
    msg = MagneticField()
    msg.header.stamp, msg.header.frame_id = to_stamp(stamp), topics.BASE_FRAME
    f = msg.magnetic_field
    f.x, f.y, f.z = field
    return msg


def yaw_of(msg: Imu) -> float:
    o = msg.orientation
    return checked_yaw(o.x, o.y, o.z, o.w)


def subscribed(node) -> set[str]:
    return {s.topic_name for s in node.subscriptions}


@pytest.mark.nodes
def test_the_imu_source_publishes_the_imus_yaw_and_drops_what_is_unusable(tmp_path, domain):
    from omp_nodes.compass import CompassNode, UNKNOWN_VARIANCE

    with in_process(CompassNode, tmp_path, domain, {'compass.source': 'imu'}) as (node, out):
        assert topics.IMU in subscribed(node) and topics.MAG not in subscribed(node)
        for k, (theta, roll, pitch) in enumerate(POSES, start=1):
            node.on_imu(imu_in(k * S, orientation(theta, roll, pitch), yaw_variance=1e-4 * k))
        for k, (change, _) in enumerate(BAD_ORIENTATIONS, start=100):
            msg = broken(change)
            msg.header.stamp = to_stamp(k * S)
            node.on_imu(msg)
        got = out[topics.HEADING]
        assert [stamp_ns(m.header.stamp) for m in got] == [k * S for k in range(1, len(POSES) + 1)]
        assert node.dropped == len(BAD_ORIENTATIONS)  # none of them reached a heading
        assert_allclose(off(0.0, [yaw_of(m) - theta for m, (theta, _, _) in zip(got, POSES)]),
                        0.0, atol=1e-12)
        assert_allclose([m.orientation_covariance[8] for m in got],
                        1e-4 * np.arange(1, len(POSES) + 1))  # passed on
        for m in got:
            assert m.orientation_covariance[0] == m.orientation_covariance[4] == UNKNOWN_VARIANCE
            assert m.angular_velocity_covariance[0] == m.linear_acceleration_covariance[0] == -1.0
            assert m.header.frame_id == 'imu_link'  # the input's


TILTED = [pose for pose in POSES if pose[1] or pose[2]]
CALIBRATION = {'compass.noise_std': 0.0, 'compass.declination': 0.2,
               'compass.hard_iron': [3e-6, -5e-6, 8e-6]}


@pytest.mark.nodes
def test_the_tilt_compensated_compass_reads_theta_from_a_tilted_magnetometer(tmp_path, domain):
    """With the latest gravity on /imu/data; none yet, a stale one, a bad one: no heading."""
    from omp_nodes.compass import CompassNode, GRAVITY_MAX_AGE

    over = {**CALIBRATION, 'compass.tilt_compensation': True}
    with in_process(CompassNode, tmp_path, domain, over) as (node, out):
        assert subscribed(node) >= {topics.IMU, topics.MAG}
        offset = tuple(over['compass.hard_iron'])
        node.on_field(field_in(S, readings(*TILTED[0], 0.2, offset)[0]))
        assert node.dropped == 1 and not out[topics.HEADING]  # no gravity yet
        for k, (theta, roll, pitch) in enumerate(TILTED, start=2):
            field, gravity = readings(theta, roll, pitch, 0.2, offset)
            node.on_gravity(imu_in(k * S, gravity=gravity))
            for change, _ in BAD_GRAVITIES:  # dropped: the good gravity stays
                node.on_gravity(broken(change))
            node.on_field(field_in(k * S, field))
        got = out[topics.HEADING]
        assert len(got) == len(TILTED) and node.dropped == 1 + len(TILTED) * len(BAD_GRAVITIES)
        errors = [yaw_of(m) - pose[0] for m, pose in zip(got, TILTED)]
        assert np.all(np.abs(off(0.0, errors)) <= math.radians(0.05) + 1e-12)
        late = (len(TILTED) + 1) * S + round(GRAVITY_MAX_AGE * S) + 1
        node.on_field(field_in(late, readings(*TILTED[-1], 0.2, offset)[0]))
        assert len(out[topics.HEADING]) == len(TILTED)  # a stale gravity: dropped


@pytest.mark.nodes
def test_without_tilt_compensation_the_compass_takes_no_gravity_and_a_tilt_is_an_error(
        tmp_path, domain):
    from omp_nodes.compass import CompassNode

    with in_process(CompassNode, tmp_path, domain, CALIBRATION) as (node, out):
        assert topics.MAG in subscribed(node) and topics.IMU not in subscribed(node)
        offset = tuple(CALIBRATION['compass.hard_iron'])
        for k, (theta, roll, pitch) in enumerate(TILTED, start=1):
            node.on_field(field_in(k * S, readings(theta, roll, pitch, 0.2, offset)[0]))
        errors = off(0.0, [yaw_of(m) - pose[0] for m, pose in zip(out[topics.HEADING], TILTED)])
        assert len(errors) == len(TILTED) and np.max(np.abs(errors)) > math.radians(10.0)


@pytest.mark.nodes
@pytest.mark.parametrize('on', [False, True])
def test_plant_sim_publishes_an_ideal_level_imu_only_when_asked(tmp_path, domain, on):
    from omp_nodes.plant_sim import PlantSimNode

    over = {'plant.imu': on, 'run.autostart': False}
    with in_process(PlantSimNode, tmp_path, domain, over) as (node, out):
        node.publish_frame()
        assert (topics.IMU in out) == on
        if on:
            (msg,) = out[topics.IMU]
            frame = node.sim.frame()
            assert stamp_ns(msg.header.stamp) == frame.stamp
            assert msg.header.frame_id == topics.BASE_FRAME
            assert yaw_of(msg) == pytest.approx(math.remainder(frame.pose[2], 2 * math.pi))
            a = msg.linear_acceleration
            assert (a.x, a.y, a.z, msg.angular_velocity.z) == (0.0, 0.0, G, frame.twist[2])


@pytest.mark.nodes
def test_the_compass_process_takes_an_imu_over_dds(start_node, probe, tmp_path):
    from omp_control.config import write_parameters
    from omp_ros import qos

    source = tmp_path / 'imu.yaml'
    write_parameters(source, {'compass.source': 'imu'})
    proc = start_node('compass', config=(PAPER, EXPERIMENT, source))
    out = probe.collect(Imu, topics.HEADING, qos.SENSOR)
    pub = probe.publisher(Imu, topics.IMU, qos.SENSOR)
    probe.wait_for_subscribers(pub)

    def answered(t):
        return lambda box: any(stamp_ns(m.header.stamp) == t for m in box)

    probe.exchange(pub, imu_in(S, orientation(1.2, 0.1, -0.2)), out, answered(S))
    blind = broken(BAD_ORIENTATIONS[0][0])  # no orientation: dropped ...
    blind.header.stamp = to_stamp(2 * S)
    pub.publish(blind)
    probe.exchange(pub, imu_in(3 * S, orientation(-2.0)), out, answered(3 * S))
    assert {stamp_ns(m.header.stamp) for m in out} == {S, 3 * S}  # ... and the node lives on
    yaws = {stamp_ns(m.header.stamp): yaw_of(m) for m in out}
    assert_allclose(off(0.0, [yaws[S] - 1.2, yaws[3 * S] + 2.0]), 0.0, atol=1e-12)
    assert proc.stop() == 0


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.long
def test_a_lockstep_graph_on_an_imus_heading_converges(tmp_path):
    """The paper's circle at 75 ms, the camera's line and plant_sim's IMU through the compass."""
    from omp_bag.reader import BagReader
    from omp_ros.msgs import decode
    from omp_sim.metrics import trajectory_summary
    from test_graph import run_graph

    cfg, codes, result, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, composed=True,
        **{'compass.source': 'imu', 'plant.imu': True})
    assert all(code == 0 for code in codes.values()), codes
    s = trajectory_summary(result, cfg.params)
    assert s['convergence_time_s'] is not None and s['convergence_time_s'] <= 5.0
    err = s['max_abs_error_after_convergence']
    assert (  # the paper's bands, as the camera and compass run has them
        err['x_m'] <= 2.96e-3 and err['y_m'] <= 2.17e-3 and err['theta_rad'] <= math.radians(2.89))
    reader = BagReader(bag)
    truth = {stamp_ns(m.header.stamp): m.pose.pose.orientation
             for m in map(decode, reader.messages([topics.ODOM]))}
    headings = {stamp_ns(m.header.stamp): yaw_of(m)
                for m in map(decode, reader.messages([topics.HEADING]))}
    assert len(headings) >= cfg.periods - 1 and headings.keys() <= truth.keys()
    assert_allclose(off(0.0, [y - checked_yaw(*(getattr(truth[t], c) for c in 'xyzw'))
                              for t, y in headings.items()]), 0.0, atol=1e-12)


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.long
def test_a_level_tilt_compensated_graph_reproduces_the_offline_components(tmp_path):
    """The compass waits for plant_sim's gravity; level, the de-rotation changes no digit."""
    from omp_sim.components import simulate_components
    from test_graph import run_graph

    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, composed=True,
        **{'compass.tilt_compensation': True, 'plant.imu': True})
    assert all(code == 0 for code in codes.values()), codes
    offline = simulate_components(cfg)
    n = len(offline.t)
    assert len(graph.t) == n
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize('over', [{'compass.source': 'imu'}, {'compass.tilt_compensation': True}])
def test_omp_launch_refuses_a_compass_on_an_imu_plant_sim_does_not_publish(tmp_path, over):
    from helpers import run
    from omp_cli.launch import main
    from omp_control.config import write_parameters

    config, folder = tmp_path / 'imu.yaml', tmp_path / 'run'
    write_parameters(config, over)
    code, _, err = run(main, ['--config', str(PAPER), '--config', str(EXPERIMENT), '--config',
                              str(config), '--record', str(folder)])
    assert code == 2 and not folder.exists()
    assert err.splitlines() == [
        'omp-launch: error: plant.imu: must be true: the compass takes /imu/data '
        '(compass.source imu or compass.tilt_compensation), which plant_sim publishes only then']


@pytest.mark.nodes
@pytest.mark.parametrize('over', [{'compass.source': 'imu'}, {'compass.tilt_compensation': True}])
def test_the_compass_survives_generated_imus(tmp_path, domain, over):
    """Whatever comes on /imu/data (and /imu/mag): a heading is a unit quaternion, a variance."""
    from helpers import drain
    from hypothesis import given
    from hypothesis import strategies as st
    from omp_nodes.compass import CompassNode
    from test_fuzz import EXTREMES, FUZZ, imus, stamped_triples

    variances = st.one_of(st.floats(), st.sampled_from(EXTREMES + [-1.0]))
    published = []
    with in_process(CompassNode, tmp_path, domain, over) as (node, out):
        @FUZZ
        @given(imus(), variances, variances, stamped_triples(Imu, 'linear_acceleration'),
               stamped_triples(MagneticField, 'magnetic_field'))
        def feed(orient, first, yaw_variance, gravity, field):
            orient.orientation_covariance[0] = first
            orient.orientation_covariance[8] = yaw_variance
            gravity.linear_acceleration_covariance[0] = first
            if node.tilt_compensation:
                node.on_gravity(gravity)
                node.on_field(field)
            else:
                node.on_imu(orient)
            for m in drain(out, topics.HEADING):
                o = m.orientation
                q = (o.x, o.y, o.z, o.w)
                assert all(math.isfinite(c) for c in q) and abs(math.hypot(*q) - 1.0) < 1e-9, q
                variance = m.orientation_covariance[8]
                assert math.isfinite(variance) and variance >= 0.0, variance
                published.append(m)

        feed()
        assert node.dropped > 0 and published
