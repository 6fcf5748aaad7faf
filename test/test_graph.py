"""
The whole graph as separate processes, in lockstep: convergence, determinism, offline equivalence.

A camera lap's run and a short one shared by the tests that check what they hold: exit codes,
logs, the paper's bands, the bag as other tools read it, the markers, an animation.
"""

import json
import math
from pathlib import Path

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_bag.reader import BagReader
from omp_control.config import config_from_parameters, read_parameters, write_parameters
from omp_ros import topics
from omp_ros.msgs import decode, stamp_ns
from omp_ros.recorded import trajectory_from_bag
from omp_ros.supervisor import GraphRun
from omp_sim.components import simulate_components
from omp_sim.metrics import trajectory_summary
import pytest
import yaml

pytestmark = pytest.mark.nodes  # node processes over DDS

DURATION = 20.0  # [s] of sim time per graph run


def run_graph(folder: Path, *files, composed: bool = False, **overrides):
    """
    One graph run recorded into folder/bag, in which no node fell silent.

    (config, exit codes, Trajectory from the bag, the bag). ``composed``: the nodes in one
    process (GraphRun.composed), for what tests a node's behaviour, not the processes.
    """
    overrides = {'simulation.duration': DURATION, **overrides}
    cfg = config_from_parameters({**read_parameters(list(files)), **overrides})
    (folder / 'logs').mkdir(exist_ok=True)
    run = GraphRun(cfg, list(files), overrides, bag_folder=folder / 'bag', log_dir=folder / 'logs',
                   composed=composed)
    try:
        run.start()
        wall = (
            cfg.duration / cfg.params['run.rate']
            if cfg.params['run.mode'] == 'realtime'
            else cfg.duration
        )
        run.run_to_end(60.0 + 3 * wall)
        # lockstep: no node ever silent; realtime: a stalled machine silences every node at
        # once (as the run says), and the run is judged by what it reached
        if cfg.params['run.mode'] != 'realtime':
            assert not run.silences, [str(s) for s in run.silences]
    finally:
        codes = run.shutdown()
    return cfg, codes, trajectory_from_bag(folder / 'bag', cfg), folder / 'bag'


@pytest.fixture(scope='module')
def camera_lockstep(tmp_path_factory):
    return run_graph(tmp_path_factory.mktemp('camera_lockstep'), PAPER, EXPERIMENT)


@pytest.mark.slow
def test_a_lockstep_run_has_every_period_to_its_end(camera_lockstep, run_whole):
    """The last period's frame never races the shutdown: one row per period, t = 0 to the end."""
    for cfg, _, result, _ in (camera_lockstep, run_whole):
        assert len(result.t) == cfg.periods
        assert_allclose(result.t, np.arange(cfg.periods) * cfg.period, atol=1e-9)


def test_the_bag_holds_every_topic_of_the_plant_from_the_first_period(camera_lockstep):
    """Those only the recorder reads too: the plant waits until it records them."""
    cfg, _, _, bag = camera_lockstep
    start = round(cfg.params['run.clock_start'] * 1e9)  # [ns]
    held = [topics.ODOM, topics.WHEEL_ODOM, topics.APPLIED, topics.MARKERS]
    first = {}
    for m in BagReader(bag).messages(held):
        msg = decode(m)
        header = msg.markers[0].header if m.topic == topics.MARKERS else msg.header
        first.setdefault(m.topic, stamp_ns(header.stamp))
    assert first == dict.fromkeys(held, start)


@pytest.fixture(scope='module')
def run_whole(tmp_path_factory):
    """Run in lockstep for a whole number of periods (6 s = 80 of 75 ms)."""
    run = run_graph(tmp_path_factory.mktemp('whole'), PAPER, EXPERIMENT,
                    **{'simulation.duration': 6.0})
    assert run[0].periods == 81
    return run


@pytest.mark.slow
def test_every_node_exits_0_after_sigint(camera_lockstep):
    _, codes, _, _ = camera_lockstep
    assert set(codes) == {
        'plant_sim', 'backstepping_master', 'wheel_servo_1', 'wheel_servo_2', 'wheel_servo_3',
        'line_detector', 'compass', 'bag_recorder'}
    assert all(code == 0 for code in codes.values()), codes


@pytest.mark.slow
def test_a_clean_shutdown_logs_nothing_alarming(camera_lockstep):
    _, _, _, bag = camera_lockstep
    logs = sorted((bag.parent / 'logs').glob('*.log'))
    assert len(logs) == 8
    for log in logs:
        text = log.read_text()
        assert 'Traceback' not in text and '[FATAL]' not in text and '[ERROR]' not in text, (
            log.name, text[-2000:])


@pytest.mark.slow
def test_camera_lockstep_converges_within_the_papers_bands(camera_lockstep):
    cfg, _, result, _ = camera_lockstep
    s = trajectory_summary(result, cfg.params)
    assert s['convergence_time_s'] is not None and s['convergence_time_s'] <= 5.0
    err = s['max_abs_error_after_convergence']
    assert (
        err['x_m'] <= 2.96e-3 and err['y_m'] <= 2.17e-3 and err['theta_rad'] <= math.radians(2.89))
    lo, hi = s['linear_velocity_range_after_convergence_m_s']
    assert 0.0115 <= lo and hi <= 0.0159
    lo, hi = s['angular_velocity_range_after_convergence_rad_s']
    assert 0.0407 <= lo and hi <= 0.0482


@pytest.mark.slow
def test_camera_e_p_matches_the_true_e_p(camera_lockstep):
    cfg, _, r, _ = camera_lockstep
    after = (r.t >= 5.0) & (r.t <= DURATION - cfg.period)  # the last frame may race the shutdown
    diff = np.abs(
        r.array('e_x_meas', 'e_y_meas', 'e_theta_meas') - r.array('e_x', 'e_y', 'e_theta'))[after]
    assert np.all(np.isfinite(diff))
    assert diff[:, :2].max() <= 1e-3 and diff[:, 2].max() <= math.radians(1.0)


@pytest.mark.slow
def test_lockstep_graph_reproduces_the_offline_components(camera_lockstep):
    cfg, _, graph, _ = camera_lockstep
    offline = simulate_components(cfg)
    n = len(offline.t)
    assert len(graph.t) == n  # the periods from 0 to the duration, as offline
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 'e_b1', 'e_b3', 'V2'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_bag_is_read_by_rosbags_and_mcap_ros2(camera_lockstep, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_typestore, Stores

    cfg, _, _, folder = camera_lockstep
    meta = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    typestore = get_typestore(Stores.ROS2_JAZZY)
    counts = {}
    with Reader(folder) as reader:
        assert reader.message_count == meta['message_count']
        for conn, _, raw in reader.messages():
            typestore.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    expected = {
        t['topic_metadata']['name']: t['message_count']
        for t in meta['topics_with_message_count']
        # a topic with no message (/diagnostics of a smooth run) has none to read
        if t['message_count']
    }
    assert counts == expected
    for topic in (
            topics.CLOCK, topics.IMAGE, topics.COMMANDS, topics.LINE, topics.HEADING, topics.ODOM,
            topics.E_P):
        assert counts.get(topic, 0) >= DURATION / cfg.period, topic
    decoded = 0
    with open(next(folder.glob('*.mcap')), 'rb') as fh:
        for schema, channel, message, ros_msg in make_reader(
                fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert 'offered_qos_profiles' in channel.metadata and channel.metadata[
                'topic_type_hash'].startswith('RIHS01_')
            decoded += 1
    assert decoded == meta['message_count']


@pytest.mark.slow
def test_the_markers_follow_the_ground_truth_and_the_layout_names_what_the_bag_holds(
        camera_lockstep):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_typestore, Stores

    cfg, _, _, folder = camera_lockstep
    store = get_typestore(Stores.ROS2_JAZZY)
    first = {}  # topic -> its first message, decoded by rosbags
    truth, drawn, annotated = {}, {}, 0
    with Reader(folder) as reader:
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            first.setdefault(conn.topic, msg)
            if conn.topic == topics.ODOM:
                truth[stamp_ns(msg.header.stamp)] = (msg.pose.pose.position.x,
                                                     msg.pose.pose.position.y)
            elif conn.topic == topics.MARKERS:
                body = next(m for m in msg.markers if m.ns == 'platform' and m.id == 0)
                drawn[stamp_ns(body.header.stamp)] = (body.pose.position.x, body.pose.position.y)
            elif conn.topic == topics.LINE_MARKER:
                annotated += len(msg.points) == 3
    periods = DURATION / cfg.period
    assert len(drawn) >= periods / cfg.params['run.markers_every'] and annotated >= periods
    for stamp, xy in drawn.items():
        assert_allclose(xy, truth[stamp], atol=1e-12)
    layout = json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())
    named = set()
    for config in layout['configById'].values():
        image = config.get('imageMode')
        named |= set(config.get('topics', {})) | (
            {image['imageTopic'], *image['annotations']} if image else set())
        for path in config.get('paths', []):
            topic, _, field = path['value'].partition('.')
            named.add(topic)
            value = first[topic]
            for part in field.replace(']', '').split('.'):
                name, _, index = part.partition('[')
                value = getattr(value, name)
                value = value[int(index)] if index else value
            # a number the plot can draw (not an array, an integer stamp or NaN)
            assert isinstance(value, float) and math.isfinite(value), (path['value'], value)
    assert named <= set(first), named - set(first)


@pytest.mark.slow
def test_lockstep_runs_are_deterministic(camera_lockstep, run_whole):
    """The short run's periods are the lap's first ones, command for command."""
    cfg, _, first, bag1 = camera_lockstep
    short, codes, second, bag2 = run_whole
    assert all(c == 0 for c in codes.values())
    # periods both runs completed (the last frame may race the shutdown)
    n = round(short.duration / cfg.period)
    for name in ('u1', 'u2', 'u3', 'x', 'theta'):
        assert np.array_equal(first.columns[name][:n], second.columns[name][:n]), name

    def commands(folder):
        """Return the command of each period (a frame sent again is answered identically)."""
        by_stamp = {}
        for m in BagReader(folder).messages([topics.COMMANDS]):
            msg = decode(m)
            by_stamp.setdefault(stamp_ns(msg.header.stamp), m.data)
            assert by_stamp[stamp_ns(msg.header.stamp)] == m.data  # a repeat is the same answer
        return [by_stamp[s] for s in sorted(by_stamp)][:n]

    assert len(commands(bag1)) == n and commands(bag1) == commands(bag2)


def assert_like_the_components(cfg, graph) -> None:
    """Assert that every period of a graph run equals the offline components' to 1e-9."""
    offline = simulate_components(cfg)
    n = len(offline.t)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_omp_animate_draws_the_recorded_run(camera_lockstep, tmp_path, capsys):
    """A short bag as a GIF: a frame per speedup / fps of the run, the platform where it was."""
    from omp_cli.animate import (
        Animator, BODY, camera_frames, frame_times, main as animate_main)
    from PIL import Image

    cfg, _, result, folder = camera_lockstep
    out = tmp_path / 'run.gif'
    write_parameters(tmp_path / 'params.yaml', cfg.params)
    config = ['--config', str(tmp_path / 'params.yaml')]
    assert animate_main([str(folder), *config, '--out', str(out), '--speedup', '8',
                         '--fps', '2']) == 0
    times = frame_times(result, 8.0, 2.0)
    assert len(times) == math.floor((result.t[-1] - result.t[0]) / 4.0) + 1 >= 5
    assert f'{len(times)} frames' in capsys.readouterr().out
    gif = Image.open(out)
    assert gif.n_frames == len(times)
    # find the platform's disc in each frame of the GIF and take it back to metres
    animator = Animator(result, cfg, times, camera_frames(BagReader(folder), cfg, times))
    animator.draw(0)
    animator.fig.canvas.draw()
    to_data = animator.ax.transData.inverted()
    height = animator.fig.canvas.get_width_height()[1]
    box = animator.ax.get_window_extent()
    disc = np.round(np.array(BODY) * 255)  # its face, over the track and the trail
    for i, t in enumerate(times):
        gif.seek(i)
        rgb = np.asarray(gif.convert('RGB'), dtype=int)
        rows, cols = np.nonzero(np.abs(rgb - disc).max(axis=2) <= 10)
        inside = (cols >= box.x0) & (cols <= box.x1)  # the left panel only
        x, y = to_data.transform((cols[inside].mean(), height - rows[inside].mean()))
        true = np.interp(t, result.t, result.columns['x']), np.interp(
            t, result.t, result.columns['y'])
        assert math.hypot(x - true[0], y - true[1]) < 0.005, (t, (x, y), true)
    assert animator.camera.images and animator.camera.points  # the frames and the points read
