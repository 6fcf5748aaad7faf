"""
The images real cameras publish: every encoding, JPEG and PNG, and the CameraInfo beside them.

Each encoding the simulated camera renders reads back to the grey it was rendered from, so the
detector finds the mono8 line in it; JPEG at quality 90 within 0.5 mm and 0.5 deg of it. Each
bad input is dropped with its reason, never a line. plant_sim publishes a tilted camera model's
frames and its camera_info.
"""

from dataclasses import replace
import math
import re
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from helpers import drain, EXPERIMENT, in_process, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
from omp_control.config import load_config, read_parameters, write_parameters
from omp_control.errors import BadMessage, ConfigError
from omp_nodes.line_detector import LineDetectorNode
from omp_nodes.plant_sim import PlantSimNode
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, ENCODINGS, LineDetector
from omp_ros import qos, topics
from omp_ros.msgs import (
    camera_info, checked_camera_info, compressed_from_msg, compressed_to_msg, image_from_msg,
    image_to_msg, stamp_ns, to_stamp)
from omp_sim.components import simulate_components
from omp_sim.metrics import trajectory_summary
from omp_sim.sensors import (
    CameraModel, check_encoding, compressed, encoded, ProjectedCamera, Scene)
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from test_graph import run_graph

CFG = load_config([PAPER, EXPERIMENT])
TILTED = REPO / 'config' / 'camera_usb_tilted.yaml'
S = 1_000_000_000
EVEN = 236  # [px] a camera width yuv422_yuy2 can carry (its pixels come in pairs)
CAMERA = replace(CameraParams.from_params(CFG.params), width=EVEN)
SHAPE = (CAMERA.height, CAMERA.width)
#: platform poses with the line in view: centred, off to one side and askew, near the edge
POSES = [(0.3, 0.0, math.pi / 2), (0.3 + 0.01, 0.0, math.pi / 2 + 0.05),
         (0.3 - 0.02, 0.005, math.pi / 2 - 0.15)]


def frame(pose, seed=7) -> np.ndarray:
    """Return the camera's noisy mono8 frame at a pose."""
    return CameraModel(CAMERA, CFG.path, Scene.from_params(CFG.params)).render(pose, seed)


def detect(image):
    return LineDetector(DetectorParams.from_params(CFG.params), CAMERA).detect(image)


def line_of(d) -> list[float]:
    return [d.e1, d.e2, d.e3]


@pytest.mark.parametrize('encoding', sorted(ENCODINGS))
@pytest.mark.parametrize('pose', POSES)
def test_every_encoding_reads_back_the_mono8_frame_and_its_line(encoding, pose):
    grey = frame(pose)
    msg = image_to_msg(encoded(grey, encoding), 5 * S, 'camera', encoding)
    read = image_from_msg(msg, SHAPE)
    assert_array_equal(read, grey)  # exact: every channel carries the grey
    mono8 = detect(grey)
    assert mono8.found
    assert_allclose(line_of(detect(read)), line_of(mono8), rtol=0, atol=0)


@pytest.mark.parametrize('encoding', ['mono8', 'mono16', 'bgr8', 'bgra8', 'yuv422_yuy2'])
def test_rows_are_read_by_step_past_their_padding(encoding):
    grey = frame(POSES[1])
    msg = image_to_msg(encoded(grey, encoding), 0, 'camera', encoding)
    pad = 6  # [B] a driver's row alignment
    rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
    padded = np.full((msg.height, msg.step + pad), 255, np.uint8)
    padded[:, :msg.step] = rows
    msg.step, msg.data = msg.step + pad, padded.tobytes()
    assert_array_equal(image_from_msg(msg, SHAPE), grey)


def test_mono16_big_endian_keeps_its_high_byte():
    grey = frame(POSES[0])
    words = grey.astype(np.uint16) * 256 + 255  # the low byte is not the grey
    msg = image_to_msg(grey, 0, 'camera', 'mono16')
    msg.is_bigendian, msg.data = 1, words.astype('>u2').tobytes()
    assert_array_equal(image_from_msg(msg, SHAPE), grey)
    msg.is_bigendian = 0  # the same bytes read little-endian: the low byte, 255 everywhere
    assert (image_from_msg(msg, SHAPE) != grey).any()


@pytest.mark.parametrize('pose', POSES)
@pytest.mark.parametrize('encoding', ['mono8', 'bgr8'])
def test_jpeg_at_quality_90_finds_the_mono8_line_within_half_a_mm_and_degree(pose, encoding):
    grey = frame(pose)
    data, fmt = compressed(grey, encoding, 'jpeg', 90)
    assert fmt == f"{encoding}; jpeg compressed {'mono8' if encoding == 'mono8' else 'bgr8'}"
    d = detect(compressed_from_msg(compressed_to_msg(data, fmt, 0, 'camera'), SHAPE))
    mono8 = detect(grey)
    assert d.found
    assert_allclose([d.e1, d.e2], [mono8.e1, mono8.e2], rtol=0, atol=0.5e-3)
    assert abs(d.e3 - mono8.e3) <= math.radians(0.5)


@pytest.mark.parametrize('encoding', ['mono16', 'rgba8'])
def test_png_is_lossless(encoding):
    grey = frame(POSES[2])
    data, fmt = compressed(grey, encoding, 'png', 90)
    assert_array_equal(compressed_from_msg(compressed_to_msg(data, fmt, 0, 'c'), SHAPE), grey)


def image_with(**fields) -> Image:
    msg = image_to_msg(frame(POSES[0]), 0, 'camera')
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


def jpeg(quality=90) -> bytes:
    return compressed(frame(POSES[0]), 'mono8', 'jpeg', quality)[0]


def corrupt_jpeg() -> bytes:
    """Return a JPEG whose scan data is overwritten, its markers kept: it does not decode."""
    data = bytearray(jpeg())
    data[2:-2] = bytes(len(data) - 4)
    return bytes(data)


BAD_IMAGES = [
    (image_with(encoding='bayer_rggb8'), "encoding 'bayer_rggb8' unsupported"),
    (image_with(encoding=''), "encoding '' unsupported"),
    (image_with(encoding='bgr8'), r'step 236 < width 236 times 3 bytes'),
    (image_with(step=EVEN + 1), r'height \* step'),
    (image_with(height=CAMERA.height + 1), r'height \* step'),
    (image_with(width=EVEN - 2, step=EVEN - 2, data=bytes((EVEN - 2) * CAMERA.height)),
     'image size 234x121, expected 236x121'),
]
BAD_COMPRESSED = [
    (compressed_to_msg(jpeg(), 'mono8; tiff compressed mono8', 0, 'c'), 'unsupported'),
    (compressed_to_msg(jpeg(), 'png', 0, 'c'), 'data is no png image'),
    (compressed_to_msg(b'', 'jpeg', 0, 'c'), 'without data'),
    (compressed_to_msg(jpeg()[:len(jpeg()) // 2], 'jpeg', 0, 'c'), 'jpeg cut short'),
    (compressed_to_msg(corrupt_jpeg(), 'mono8; jpeg compressed mono8', 0, 'c'),
     'corrupt jpeg image'),
    (compressed_to_msg(
        compressed(np.full((CAMERA.height, 100), 200, np.uint8), 'mono8', 'jpeg', 90)[0],
        'jpeg', 0, 'c'), 'image size 100x121, expected 236x121'),
]


@pytest.mark.parametrize('msg, reason', BAD_IMAGES)
def test_bad_images_are_refused_with_the_reason(msg, reason):
    with pytest.raises(BadMessage, match=reason):
        image_from_msg(msg, SHAPE)


@pytest.mark.parametrize('msg, reason', BAD_COMPRESSED)
def test_bad_compressed_images_are_refused_with_the_reason(msg, reason):
    with pytest.raises(BadMessage, match=reason):
        compressed_from_msg(msg, SHAPE)


def test_a_yuyv_image_of_an_odd_width_is_refused():
    msg = image_to_msg(encoded(frame(POSES[0])[:, :-1], 'yuv422_yuy2'), 0, 'c', 'yuv422_yuy2')
    with pytest.raises(BadMessage, match='yuv422_yuy2 needs an even width, got 235'):
        image_from_msg(msg)


def info_with(**fields) -> CameraInfo:
    msg = camera_info(CAMERA, 0, 'camera')
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


def k_with(fx, fy) -> list[float]:
    k = list(camera_info(CAMERA, 0, 'camera').k)
    k[0], k[4] = fx, fy
    return k


BAD_INFOS = [
    (info_with(width=640, height=480), 'camera_info size 640x480, expected 236x121'),
    (info_with(k=k_with(0.0, 2000.0)), 'fx = 0.0'),
    (info_with(k=k_with(2000.0, math.nan)), 'fy = nan'),
    (info_with(k=k_with(-2000.0, 2000.0)), 'fx = -2000.0'),
    (info_with(distortion_model='equidistant', d=[0.0] * 4),
     "distortion model 'equidistant' unsupported"),
    (info_with(d=[0.1, 0.0, 0.0, 0.0]), 'D of plumb_bob must be 5 finite numbers'),
    (info_with(distortion_model='rational_polynomial'),
     'D of rational_polynomial must be 8 finite numbers'),
    (info_with(d=[0.1, math.nan, 0.0, 0.0, 0.0]), 'D of plumb_bob must be 5 finite'),
]


@pytest.mark.parametrize('msg, reason', BAD_INFOS)
def test_bad_camera_infos_are_refused_with_the_reason(msg, reason):
    with pytest.raises(BadMessage, match=reason):
        checked_camera_info(msg, SHAPE)


def test_the_camera_info_of_the_calibration_is_an_ideal_pinhole_one_metre_up():
    info = checked_camera_info(camera_info(CAMERA, 0, 'camera'), SHAPE)
    f = 1.0 / CAMERA.metres_per_pixel  # [px]: 1 m over metres_per_pixel
    assert_allclose(info.k, [f, 0, (EVEN - 1) / 2, 0, f, (CAMERA.height - 1) / 2, 0, 0, 1])
    assert info.distortion_model == 'plumb_bob' and info.d == (0.0,) * 5


@pytest.mark.parametrize('d, model', [
    ((-0.3, 0.1, 0.001, -0.002, -0.02), 'plumb_bob'),
    ((0.2, -0.1, 0.001, 0.002, 0.01, 0.3, -0.1, 0.02), 'rational_polynomial')])
def test_the_camera_info_of_a_pinhole_camera_gives_that_camera_back(d, model):
    """Its K and D, the distortion model by their count: read back, the same camera."""
    cam = replace(CAMERA, model='pinhole', K=(1500.0, 1510.0, 120.5, 58.0), D=d,
                  mount_pose=(0.05, 0.0, 0.3, 0.0, 1.2, 0.0), mirrored=False)
    info = checked_camera_info(camera_info(cam, 0, 'camera'), SHAPE)
    assert info.distortion_model == model and info.d == d
    assert_allclose(info.k, [1500.0, 0, 120.5, 0, 1510.0, 58.0, 0, 0, 1])
    assert cam.with_intrinsics(info.k, info.d) is cam


def test_a_yuyv_camera_of_an_odd_width_is_refused_naming_the_encoding():
    with pytest.raises(ConfigError, match='camera.encoding'):
        check_encoding('yuv422_yuy2', 235)
    check_encoding('bgr8', 235)


# --- the nodes, in this process ----------------------------------------------------------------

WIDE = {'camera.width': EVEN}


def spy_drops(node) -> list[str]:
    """Return the list the node's dropped messages' reasons are appended to (still counted)."""
    reasons, drop = [], node.drop

    def spied(what, err):
        reasons.append(str(err))
        drop(what, err)
    node.drop = spied
    return reasons


def stamped_now(node, msg):
    """Set a message's stamp to the node's clock (the detector drops stamps far off it)."""
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


@pytest.mark.parametrize('transport', ['raw', 'compressed'])
def test_the_detector_drops_each_bad_input_with_its_reason(tmp_path, domain, transport):
    overrides = {**WIDE, 'line_detector.transport': transport}
    with in_process(LineDetectorNode, tmp_path, domain, overrides) as (node, out):
        reasons = spy_drops(node)
        feed = node.on_image if transport == 'raw' else node.on_compressed
        bad = BAD_IMAGES if transport == 'raw' else BAD_COMPRESSED
        for msg, reason in bad:
            feed(stamped_now(node, msg))
        assert len(reasons) == len(bad) == node.dropped
        for (_, reason), got in zip(bad, reasons):
            assert re.search(reason, got), (reason, got)
        assert not drain(out, topics.LINE)
        grey = frame(POSES[1])
        good = (image_to_msg(encoded(grey, 'bgr8'), 0, 'camera', 'bgr8') if transport == 'raw'
                else compressed_to_msg(*compressed(grey, 'bgr8', 'jpeg', 90), 0, 'camera'))
        feed(stamped_now(node, good))
        (line,) = drain(out, topics.LINE)
        assert math.isfinite(line.vector.x)


def test_a_bad_camera_info_is_reported_once_and_its_frames_dropped(tmp_path, domain):
    with in_process(LineDetectorNode, tmp_path, domain, WIDE) as (node, out):
        reasons = spy_drops(node)
        image = image_to_msg(frame(POSES[1]), 0, 'camera')
        for info, reason in BAD_INFOS:
            for _ in range(3):  # a driver publishes it with every frame
                node.on_camera_info(info)
                node.on_image(stamped_now(node, image))
            (diag,) = drain(out, topics.DIAGNOSTICS)  # once for each reason
            assert diag.status[0].level == diag.status[0].WARN
            assert re.search(reason, diag.status[0].message)
            assert len(reasons) == 3 and all('camera_info was refused' in r for r in reasons)
            reasons.clear()
            assert node.intrinsics is None
        assert not drain(out, topics.LINE)
        node.on_camera_info(camera_info(CAMERA, 0, 'camera'))
        (diag,) = drain(out, topics.DIAGNOSTICS)
        assert diag.status[0].level == diag.status[0].OK
        assert node.intrinsics == checked_camera_info(camera_info(CAMERA, 0, 'camera'), SHAPE)
        node.on_image(stamped_now(node, image))
        (line,) = drain(out, topics.LINE)
        assert math.isfinite(line.vector.x) and not reasons


def stamped(msg: CameraInfo, ns: int, frame_id: str = 'camera') -> bytes:
    """Return a copy of a CameraInfo serialized with another stamp [ns] and frame_id."""
    copy = deserialize_message(serialize_message(msg), CameraInfo)
    copy.header.stamp, copy.header.frame_id = to_stamp(ns), frame_id
    return serialize_message(copy)


def test_a_camera_info_differing_only_in_its_stamp_is_not_read_again(tmp_path, domain):
    """A driver's CameraInfo with every frame: read when it changes, its answer kept between."""
    bad, reason = BAD_INFOS[0]
    good = camera_info(CAMERA, 0, 'camera')
    with in_process(LineDetectorNode, tmp_path, domain, WIDE) as (node, out):
        read = []
        on_camera_info = node.on_camera_info
        node.on_camera_info = lambda msg: (read.append(stamp_ns(msg.header.stamp)),
                                           on_camera_info(msg))
        for ns in (1, 2, 3):
            node.on_camera_info_data(stamped(bad, ns))
        assert read == [1] and node.info_refused is not None and reason in node.info_refused
        for ns in (4, 5):
            node.on_camera_info_data(stamped(good, ns))
        assert read == [1, 4] and node.info_refused is None
        assert node.intrinsics == checked_camera_info(good, SHAPE)
        node.on_camera_info_data(stamped(good, 6, 'camera_optical'))  # past the stamp: read
        node.on_camera_info_data(stamped(bad, 7))
        node.on_camera_info_data(stamped(bad, 8))
        assert read == [1, 4, 6, 7] and reason in node.info_refused
        states = [d.status[0].level for d in drain(out, topics.DIAGNOSTICS)]
        assert states == [DiagnosticStatus.WARN, DiagnosticStatus.OK, DiagnosticStatus.WARN]


def test_the_detector_measures_with_the_camera_infos_intrinsics(tmp_path, domain):
    """
    K and D of a valid CameraInfo win; one the model cannot use is refused, naming why.

    The ideal camera's image read with focal lengths 0.8 of its: the floor 1.25 times as far.
    """
    def line():
        node.on_image(stamped_now(node, image))
        (msg,) = drain(out, topics.LINE)
        return np.array([msg.vector.x, msg.vector.y, msg.vector.z])

    fx, fy, cx, cy = CAMERA.intrinsics
    with in_process(LineDetectorNode, tmp_path, domain, WIDE) as (node, out):
        image = image_to_msg(frame(POSES[1], seed=None), 0, 'camera')
        ideal = line()
        node.on_camera_info(info_with(k=k_with(0.8 * fx, 0.8 * fy)))
        assert node.camera.K == (0.8 * fx, 0.8 * fy, cx, cy) and not node.camera.ideal
        assert_allclose(line(), (1.25 * ideal[0], 1.25 * ideal[1], ideal[2]), atol=2e-4)
        off = k_with(fx, fy)
        off[2] = 500.0
        node.on_camera_info(info_with(k=off))
        (diag,) = drain(out, topics.DIAGNOSTICS)
        assert diag.status[0].level == diag.status[0].WARN
        assert 'camera.K: principal point (500.0, 60.0) px is off the 236x121 image' in (
            diag.status[0].message)
        assert node.camera.K[0] == 0.8 * fx  # kept, its frames dropped
        node.on_image(stamped_now(node, image))
        assert not drain(out, topics.LINE)
        node.on_camera_info(camera_info(CAMERA, 0, 'camera'))  # the calibration's: the ideal
        assert node.camera is node.configured
        assert_array_equal(line(), ideal)


@pytest.mark.parametrize('encoding, transport', [('bgr8', 'jpeg'), ('mono16', 'raw')])
def test_plant_sim_publishes_its_encoding_compressed_and_the_camera_info(
        tmp_path, domain, encoding, transport):
    overrides = {'camera.encoding': encoding, 'camera.transport': transport,
                 'run.autostart': False}
    with in_process(PlantSimNode, tmp_path, domain, overrides) as (node, out):
        node.publish_frame()
        (image,) = drain(out, topics.IMAGE)
        (info,) = drain(out, topics.CAMERA_INFO)
        assert image.encoding == encoding and image.header.stamp == info.header.stamp
        grey = image_from_msg(image)
        assert_array_equal(grey, node.sim.frame().image)
        checked_camera_info(info, grey.shape)
        packed = drain(out, topics.COMPRESSED)
        if transport == 'raw':
            assert not packed
        else:
            (msg,) = packed
            assert msg.format == f'{encoding}; jpeg compressed bgr8'
            quality = node.cfg.params['camera.jpeg_quality']
            assert bytes(msg.data) == compressed(grey, encoding, 'jpeg', quality)[0]


# --- over DDS, as node processes ---------------------------------------------------------------


def test_plant_sim_publishes_the_tilted_cameras_frames_and_its_camera_info(tmp_path, domain):
    with in_process(PlantSimNode, tmp_path, domain, {'run.autostart': False},
                    config=(PAPER, EXPERIMENT, TILTED)) as (node, out):
        node.publish_frame()
        (image,) = out[topics.IMAGE]
        (info,) = out[topics.CAMERA_INFO]
        (packed,) = out[topics.COMPRESSED]
        assert isinstance(node.sim.camera, ProjectedCamera)  # through the model
        frame = node.sim.frame().image
        quality = node.cfg.params['camera.jpeg_quality']
    tilted = read_parameters([TILTED])
    assert (info.width, info.height) == (640, 480) and image.encoding == 'bgr8'
    fx, fy, cx, cy = tilted['camera.K']
    assert_allclose(info.k, [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], rtol=0, atol=0)
    assert info.distortion_model == 'plumb_bob' and list(info.d) == tilted['camera.D']
    grey = image_from_msg(image)
    checked_camera_info(info, grey.shape)
    assert_array_equal(grey, frame)
    assert packed.format == 'bgr8; jpeg compressed bgr8'
    assert bytes(packed.data) == compressed(grey, 'bgr8', 'jpeg', quality)[0]


@pytest.mark.nodes
def test_bad_inputs_over_dds_never_reach_the_line(start_node, probe, tmp_path):
    """Bad images, then a bad camera_info, are dropped with the reason in the log."""
    write_parameters(tmp_path / 'wide.yaml', WIDE)
    proc = start_node('line_detector', config=(PAPER, tmp_path / 'wide.yaml'))
    lines = probe.collect(Vector3Stamped, topics.LINE, qos.SENSOR)
    diags = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
    pub = probe.publisher(Image, topics.IMAGE, qos.SENSOR)
    pub_info = probe.publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR)
    probe.wait_for_subscribers(pub)
    probe.wait_for_subscribers(pub_info)
    grey = frame(POSES[1])

    def image(k, encoding='bgr8'):
        return image_to_msg(encoded(grey, encoding), k * S, 'camera', encoding)

    def at(k):
        return lambda box: any(stamp_ns(m.header.stamp) == k * S for m in box)

    probe.exchange(pub, image(1), lines, at(1))  # linked up
    bad_stamps = []
    for k, (msg, _) in enumerate(BAD_IMAGES, start=2):
        msg.header.stamp = image(k).header.stamp
        pub.publish(msg)
        bad_stamps.append(k * S)
        time.sleep(0.05)  # [s] wall: a burst would overflow the sensor QoS's queue
    probe.exchange(pub, image(20, 'yuv422_yuy2'), lines, at(20))
    pub_info.publish(info_with(width=640, height=480))
    for k in range(21, 24):  # the frames after it: dropped
        pub.publish(image(k))
        bad_stamps.append(k * S)
    probe.exchange(pub_info, camera_info(CAMERA, 0, 'camera'), diags,
                   lambda box: any(d.status[0].message == 'valid' for d in box))
    probe.exchange(pub, image(30, 'rgba8'), lines, at(30))
    assert not any(stamp_ns(m.header.stamp) in bad_stamps for m in lines)
    assert any('640x480' in d.status[0].message for d in diags)
    for k in (1, 20, 30):
        line = next(m for m in lines if stamp_ns(m.header.stamp) == k * S)
        assert_allclose([line.vector.x, line.vector.y, line.vector.z], line_of(detect(grey)),
                        rtol=1e-12)
    assert proc.stop() == 0
    log = proc.output()
    # the first drop's reason (best effort: a burst may lose some; throttled: one a few s)
    first = re.search(r'dropped image \(1 so far\): (.*)', log)
    assert first and any(re.search(reason, first.group(1)) for _, reason in BAD_IMAGES), log
    assert 'camera_info refused' in log and '640x480' in log


@pytest.mark.nodes
def test_a_corrupt_jpeg_over_dds_never_reaches_the_line(start_node, probe):
    proc = start_node('line_detector', '-p', 'line_detector.transport:=compressed', '-p',
                      f'camera.width:={EVEN}')
    lines = probe.collect(Vector3Stamped, topics.LINE, qos.SENSOR)
    pub = probe.publisher(CompressedImage, topics.COMPRESSED, qos.SENSOR)
    probe.wait_for_subscribers(pub)
    data, fmt = compressed(frame(POSES[1]), 'bgr8', 'jpeg', 90)

    def at(k):
        return lambda box: any(stamp_ns(m.header.stamp) == k * S for m in box)

    probe.exchange(pub, compressed_to_msg(data, fmt, 1 * S, 'camera'), lines, at(1))
    pub.publish(compressed_to_msg(corrupt_jpeg(), fmt, 2 * S, 'camera'))
    probe.exchange(pub, compressed_to_msg(data, fmt, 3 * S, 'camera'), lines, at(3))
    assert not any(stamp_ns(m.header.stamp) == 2 * S for m in lines)
    assert proc.stop() == 0
    assert 'corrupt jpeg image' in proc.output()


# --- the graph --------------------------------------------------------------------------------

GRAPH_DURATION = 10.0  # [s] of sim time


@pytest.mark.nodes
@pytest.mark.parametrize('camera', [
    {'camera.encoding': 'bgr8'},
    {'camera.encoding': 'bgr8', 'camera.transport': 'jpeg', 'line_detector.transport':
     'compressed'}], ids=['bgr8', 'jpeg'])
def test_the_lockstep_graph_converges_with_a_real_cameras_images(tmp_path, camera):
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, composed=True,
        **{'simulation.duration': GRAPH_DURATION, **camera})
    assert all(code == 0 for code in codes.values()), {n: c for n, c in codes.items() if c}
    assert trajectory_summary(graph, cfg.params)['convergence_time_s'] <= 5.0
    if 'line_detector.transport' not in camera:  # lossless: the offline components' run
        offline = simulate_components(cfg)
        n = len(offline.t)
        for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
            assert_allclose(graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9,
                            err_msg=name)
