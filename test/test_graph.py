"""The whole graph as separate processes: convergence, determinism, offline equivalence, bags."""

import json
import math
import os
from pathlib import Path
import signal

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_bag.reader import BagReader
from omp_cli import launch
from omp_cli.launch import main as launch_main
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


def run_graph(folder: Path, *files, **overrides):
    """
    One graph run recorded into folder/bag, in which no node fell silent.

    (config, exit codes, Trajectory from the bag, the bag).
    """
    overrides = {'simulation.duration': DURATION, **overrides}
    cfg = config_from_parameters({**read_parameters(list(files)), **overrides})
    (folder / 'logs').mkdir(exist_ok=True)
    run = GraphRun(cfg, list(files), overrides, bag_folder=folder / 'bag', log_dir=folder / 'logs')
    try:
        run.start()
        wall = (
            cfg.duration / cfg.params['run.rate']
            if cfg.params['run.mode'] == 'realtime'
            else cfg.duration
        )
        run.run_to_end(60.0 + 3 * wall)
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
    for cfg, result in ((camera_lockstep[0], camera_lockstep[2]), run_whole):
        assert len(result.t) == cfg.periods
        assert_allclose(result.t, np.arange(cfg.periods) * cfg.period, atol=1e-9)


@pytest.fixture(scope='module')
def run_whole(tmp_path_factory):
    """Run in lockstep for a whole number of periods (6 s = 80 of 75 ms)."""
    cfg, _, result, _ = run_graph(tmp_path_factory.mktemp('whole'), PAPER, EXPERIMENT,
                                  **{'simulation.duration': 6.0})
    assert cfg.periods == 81
    return cfg, result


@pytest.mark.slow
def test_a_silent_node_fails_the_run_and_is_named(tmp_path, monkeypatch, capsys):
    """
    Realtime: the line detector frozen (SIGSTOP) for 1.5 s of a 6 s run, then let go.

    The run goes on (the master stops the platform while the camera is stale), and
    omp-launch names the silent node and how long, fails the run and exits 1.
    """
    # [s] of sim time as this process saw it (its /clock and the detector's /line stamps)
    # when it sent SIGSTOP and SIGCONT, and once the detector had caught up
    seen = {}

    class FrozenDetector(launch.GraphRun):
        """The graph run, its line detector frozen from 1.5 s to 3 s of sim time."""

        def line_s(self) -> float:
            """Return the stamp of the newest /line this process has seen [s of the run]."""
            return ((self.last_output['line_detector'] or self.start_ns) - self.start_ns) * 1e-9

        def run_to_end(self, wall_timeout, progress=None):
            pid = self.processes['line_detector'].proc.pid
            self.spin_until(lambda: self.sim_time >= 1.5, 30.0, None)
            os.kill(pid, signal.SIGSTOP)
            seen['stop'], seen['line_at_stop'] = self.sim_time, self.line_s()
            try:
                self.spin_until(lambda: self.sim_time >= 3.0, 30.0, None)
            finally:
                os.kill(pid, signal.SIGCONT)
                seen['cont'], seen['line_at_cont'] = self.sim_time, self.line_s()
            self.spin_until(lambda: self.line_s() >= seen['cont'], 30.0, None)
            seen['fresh'] = self.line_s()  # its first line of a frame from after SIGCONT
            super().run_to_end(wall_timeout, progress)

    monkeypatch.setattr(launch, 'GraphRun', FrozenDetector)
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--mode', 'realtime',
                        '--duration', '6', '--record', str(out)])
    err = capsys.readouterr().err
    summary = json.loads((out / 'summary.json').read_text())
    assert code == 1 and 'omp-launch: error: line_detector published nothing from ' in err
    # The freeze in the run's own sim time: it began when this process had seen 1.5 s on
    # /clock (on a loaded machine some periods after the plant got there) and ended when it
    # had seen 3 s. The silence runs from the detector's last line before the freeze (the
    # newest this process had seen by SIGCONT: in flight at SIGSTOP, it still came) to its
    # first line after; its queue kept the last few best-effort frames from before the
    # SIGCONT, and catching up on them can leave a second gap, ended by its first line of a
    # frame from after the SIGCONT.
    assert seen['line_at_stop'] <= seen['line_at_cont'] < seen['cont'] <= seen['fresh'], seen
    assert seen['stop'] >= 1.5 and seen['cont'] >= 3.0, seen  # frozen as planned, in sim time
    silent = [s for s in summary['silences'] if s['node'] == 'line_detector']
    assert silent and seen['line_at_cont'] <= silent[0]['from_s'] < seen['cont'], (silent, seen)
    assert silent[0]['to_s'] - silent[0]['from_s'] >= 0.5, silent
    assert all(seen['line_at_stop'] <= s['from_s'] and s['to_s'] <= seen['fresh']
               for s in silent), (silent, seen)
    assert sum(s['periods'] for s in silent) > 5 and summary['failed']  # run.silent_periods
    # the master stopped meanwhile: its camera went stale after the freeze began, in the period
    # this process sent SIGSTOP in or later
    period = summary['run']['period_s']
    assert any(s['at_s'] > seen['stop'] - period for s in summary['stops']), (
        summary['stops'], seen)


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
    assert len(drawn) >= DURATION / cfg.period and annotated >= DURATION / cfg.period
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
def test_lockstep_runs_are_deterministic(camera_lockstep, tmp_path):
    cfg, _, first, bag1 = camera_lockstep
    _, codes, second, _ = run_graph(tmp_path, PAPER, EXPERIMENT)
    assert all(c == 0 for c in codes.values())
    # periods both runs completed (the last frame may race the shutdown)
    n = round(DURATION / cfg.period)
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

    assert len(commands(bag1)) == n and commands(bag1) == commands(tmp_path / 'bag')


@pytest.mark.slow
def test_a_track_of_its_own_through_the_graph(tmp_path):
    """
    A way-point oval layered on the paper's experiment, the curvature fed forward fused.

    The nodes take the later path, the master the camera's curvature, and the lockstep graph
    equals the offline components and converges.
    """
    cfg, codes, graph, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, REPO / 'config' / 'track_waypoints.yaml',
        **{'master.curvature_source': 'fused'})
    assert all(code == 0 for code in codes.values()), codes
    assert cfg.params['path.type'] == 'waypoints'
    kappa = [decode(m).vector.x for m in BagReader(bag).messages([topics.LINE_CURVATURE])]
    assert len(kappa) >= cfg.periods and all(math.isfinite(k) for k in kappa)
    offline = simulate_components(cfg)
    n = len(offline.t)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9, err_msg=name)
    assert trajectory_summary(graph, cfg.params)['convergence_time_s'] <= 5.0


@pytest.mark.slow
def test_the_figure_eights_crossing_through_the_graph(tmp_path):
    """Started 1 cm before the crossing, both branches in view: straight through, as offline."""
    track = REPO / 'config' / 'track_figure_eight.yaml'
    base = config_from_parameters(read_parameters([PAPER, EXPERIMENT, track]))
    s0 = base.path.length - 0.01
    g = base.path.sample(s0)
    cfg, codes, graph, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, track, **{
            'simulation.duration': 8.0, 'reference.s0': s0,
            'initial.pose': [float(g.x), float(g.y), float(g.heading)]})
    assert all(code == 0 for code in codes.values()), codes
    lines = [decode(m).vector for m in BagReader(bag).messages([topics.LINE])]
    assert len(lines) >= cfg.periods and all(math.isfinite(v.x) for v in lines)  # never lost
    offline = simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 's_est'):
        assert_allclose(graph.columns[name], offline.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)
    assert np.hypot(graph.columns['x'][-1], graph.columns['y'][-1]) > 0.05  # past it


@pytest.mark.slow
@pytest.mark.parametrize('law', ['computed_torque', 'mpc', 'mppi'])
def test_another_law_through_the_graph(tmp_path, law):
    """
    controller.law: the master node runs the law the components run, to 1e-9.

    A feedback law and the two predictive ones, which carry their plans from period to
    period; sliding mode and kinematic P go through the same plumbing as computed torque.
    """
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, **{'simulation.duration': 6.0, 'controller.law': law})
    assert all(code == 0 for code in codes.values()), codes
    offline = simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(graph.columns[name], offline.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)


@pytest.mark.slow
def test_every_camera_feature_through_the_graph(tmp_path):
    """config/camera_features.yaml and a spur: the nodes render and see what offline does."""
    features = REPO / 'config' / 'camera_features.yaml'
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, features, **{
            'simulation.duration': 6.0, 'track.branch_at': 0.0, 'track.branch_length': 0.15})
    assert all(code == 0 for code in codes.values()), codes
    assert cfg.params['line_detector.contrast'] > 0 and cfg.params['camera.exposure'] > 0
    offline = simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 's_est'):
        assert_allclose(graph.columns[name], offline.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)


def assert_like_the_components(cfg, graph) -> None:
    """Assert that every period of a graph run equals the offline components' to 1e-9."""
    offline = simulate_components(cfg)
    n = len(offline.t)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_ground_truth_lockstep_equals_the_offline_simulation(tmp_path):
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, **{'master.error_source': 'ground_truth'})
    assert all(c == 0 for c in codes.values())
    assert_like_the_components(cfg, graph)
    assert 2.0 <= trajectory_summary(graph, cfg.params)['convergence_time_s'] <= 5.0


@pytest.mark.slow
def test_wheel_odometry_and_cmd_vel_through_the_graph(tmp_path):
    """plant_sim's /odom feeds the master, which also sends /cmd_vel: as the components do."""
    cfg, codes, graph, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, **{'master.error_source': 'odometry',
                                        'master.cmd_vel': 'reached', 'simulation.duration': 8.0})
    assert all(c == 0 for c in codes.values())
    assert_like_the_components(cfg, graph)
    n = round(cfg.duration / cfg.period)
    odom, twists = {}, {}
    for m in BagReader(bag).messages([topics.WHEEL_ODOM, topics.CMD_VEL]):
        msg = decode(m)
        (odom if m.topic == topics.WHEEL_ODOM else twists)[stamp_ns(msg.header.stamp)] = msg
    assert len(odom) >= n and len(twists) >= n
    first = odom[min(odom)]
    assert (first.header.frame_id, first.child_frame_id) == (topics.ODOM_FRAME, topics.BASE_FRAME)
    assert {m.header.frame_id for m in twists.values()} == {topics.BASE_FRAME}
    assert any(m.twist.linear.x != 0.0 for m in twists.values())


@pytest.mark.slow
@pytest.mark.parametrize('source', ['camera', 'ground_truth'])
def test_realtime_graph_converges(tmp_path, source):
    """
    Paced to the wall clock, latencies and all: within the paper's bands from 5 s.

    At rate 1: the 2-core machine keeps up to about rate 2 with nothing else running, so a
    faster rate would test the machine's spare capacity rather than the graph.
    """
    cfg, codes, graph, _ = run_graph(
        tmp_path,
        PAPER,
        EXPERIMENT,
        **{
            'run.mode': 'realtime', 'run.rate': 1.0, 'master.error_source': source,
            'simulation.duration': 9.0},
    )
    assert all(c == 0 for c in codes.values()), codes
    after = graph.t >= 5.0
    err = np.abs(graph.array('e_x', 'e_y', 'e_theta')[after]).max(axis=0)
    assert err[0] <= 2.96e-3 and err[1] <= 2.17e-3 and err[2] <= math.radians(2.89), err
    assert graph.t[-1] >= 9.0 - cfg.period


@pytest.mark.slow
def test_omp_launch_end_to_end(tmp_path, capsys):
    out = tmp_path / 'run'
    code = launch_main(
        [
            '--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '8', '--record',
            str(out)]
    )
    printed = capsys.readouterr().out
    assert code == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert {'convergence_time_s', 'steady_wheel_speeds_rad_s', 'max_abs_error_after_convergence',
            'rms_error_after_convergence', 'after_convergence_from'} <= summary.keys()
    assert summary['run']['error_source'] == 'camera'
    assert (out / 'bag' / 'metadata.yaml').is_file() and (
        out / 'posture_error.png'
    ).stat().st_size > 5000
    assert 'paper' in printed and 'real-time factor' in printed


@pytest.mark.slow
def test_omp_launch_says_when_the_line_was_never_in_view(tmp_path, capsys):
    off = tmp_path / 'off.yaml'
    off.write_text('/**:\n  ros__parameters:\n    initial: {pose: [0.5, 0.0, 1.6]}\n')
    code = launch_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--config', str(off),
                        '--duration', '2', '--record', str(tmp_path / 'run')])
    printed = capsys.readouterr().out
    assert code == 1
    assert 'RUN FAILED: the line was never in view: the platform stayed stopped' in printed
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['failed'].startswith('the line was never in view')


def test_omp_launch_rejects_a_bad_configuration(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    master:\n      error_source: lidar\n')
    assert launch_main(['--config', str(PAPER), '--config', str(bad), '--no-record']) == 2
    assert capsys.readouterr().err.startswith('omp-launch: error: master.error_source: ')


def kill_mid_run(folder: Path, victim: str):
    """
    Kill ``victim`` (SIGKILL) at 3 s of a realtime run, the launcher watching.

    Once it has noticed, the plant, if alive, runs on for 4 periods past the watchdogs' and the
    driver's timeout (servo.stale_periods) before the shutdown, so that the bag shows the wheels
    stopped by them and not by the shutdown. (cfg, the NodeFailed, the periods of sim time the
    launcher took to notice, the exit codes, the bag's folder.)
    """
    import signal
    import time as wall

    from omp_ros.supervisor import NodeFailed

    overrides = {'simulation.duration': 30.0, 'run.mode': 'realtime', 'run.rate': 1.0}
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]), **overrides})
    (folder / 'logs').mkdir()
    run = GraphRun(
        cfg, [PAPER, EXPERIMENT], overrides, bag_folder=folder / 'bag', log_dir=folder / 'logs')
    T = round(cfg.period * 1e9)
    try:
        run.start()
        deadline = wall.monotonic() + 30
        while run.sim_time < 3.0 and wall.monotonic() < deadline:
            run.executor.spin_once(timeout_sec=0.05)
        run.processes[victim].proc.send_signal(signal.SIGKILL)
        signalled = run.clock_ns  # [ns] of sim time: this process's /clock at the kill
        with pytest.raises(NodeFailed) as failed:
            run.run_to_end(60.0)
        noticed = run.clock_ns  # [ns] of sim time: this process's /clock when it noticed
        # the sim time at the kill: later than this process's /clock showed if the victim's
        # last output, which it sent before it died, shows that this process lagged
        killed = max(signalled, run.last_output[victim] or 0)
        if victim != 'plant_sim':
            hold = killed + (cfg.params['servo.stale_periods'] + 4) * T
            while run.clock_ns < hold and wall.monotonic() < deadline + 30:
                run.executor.spin_once(timeout_sec=0.05)
    finally:
        codes = run.shutdown()
    return cfg, failed.value, (noticed - killed) / T, codes, folder / 'bag'


def voltages(reader: BagReader, i: int) -> list[tuple[int, float]]:
    """Return (stamp [ns], voltage [V]) of every /wheel_<i>/voltage the bag holds."""
    return [(stamp_ns(msg.header.stamp), msg.effort[0])
            for msg in (decode(m) for m in reader.messages([topics.wheel_voltage(i)]))]


def applied_after_the_timeout(cfg, reader: BagReader, servo: int) -> list[list[float]]:
    """
    Return what the plant applied [V] once the servo's last voltage was past the driver's timeout.

    Each period's three voltages, from servo.stale_periods periods after that last voltage to
    the end of the bag.
    """
    T = round(cfg.period * 1e9)
    dead_last = max(s for s, _ in voltages(reader, servo))
    return [list(msg.effort) for msg in (decode(m) for m in reader.messages([topics.APPLIED]))
            if stamp_ns(msg.header.stamp) > dead_last + cfg.params['servo.stale_periods'] * T]


@pytest.fixture(scope='module')
def dead_servo(tmp_path_factory):
    """wheel_servo_2 killed mid-run."""
    return kill_mid_run(tmp_path_factory.mktemp('dead_servo'), 'wheel_servo_2')


@pytest.mark.slow
@pytest.mark.parametrize(
    'victim', ['backstepping_master', 'line_detector', 'compass', 'wheel_servo_2', 'plant_sim'])
def test_a_node_killed_mid_run_stops_the_wheels_and_the_run(request, tmp_path, victim):
    """
    Kill a node in realtime: 0 V on every wheel within 4 periods, and the run stops in order.

    Who stops the wheels: the master dead, the servos' watchdogs; its camera or compass dead, the
    master's stale-input stop; a servo dead, the plant's driver timeout on its wheel (the
    master's stale wheel speeds on the others: the next test); the plant dead, each servo's last
    word is 0 V. The launcher notices within 1 s of sim time, stops the rest in order and
    finalises the bag.
    """
    from omp_ros.supervisor import STOP_ORDER

    cfg, failed, notice, codes, bag = (
        request.getfixturevalue('dead_servo') if victim == 'wheel_servo_2'
        else kill_mid_run(tmp_path, victim))
    T = round(cfg.period * 1e9)
    # noticed as dead (not the run's wall-time limit), within 1 s of sim time (13.3 periods)
    assert failed.node == victim and 'exited with status -9 during the run' in str(failed)
    assert notice <= 1.0 / cfg.period, notice
    others = {name: code for name, code in codes.items() if name != victim}
    assert others == dict.fromkeys(set(STOP_ORDER) - {victim}, 0), codes
    assert (bag / 'metadata.yaml').is_file()
    reader = BagReader(bag)
    if victim == 'plant_sim':  # nothing left to drive; the servos stop safe on shutdown
        assert all(voltages(reader, i)[-1][1] == 0.0 for i in (1, 2, 3))
        return
    if victim.startswith('wheel_servo'):
        servo = int(victim[-1])
        # what the plant applied, period by period: the dead servo's motor cut by the driver's
        # timeout (test_nodes: the timeout), after it had been driven
        after = applied_after_the_timeout(cfg, reader, servo)
        assert after and all(u[servo - 1] == 0.0 for u in after), after
        dead_last = max(s for s, _ in voltages(reader, servo))
        assert any(
            msg.effort[servo - 1] != 0.0
            for msg in (decode(m) for m in reader.messages([topics.APPLIED]))
            if stamp_ns(msg.header.stamp) <= dead_last)
        return
    driving = [
        stamp_ns(msg.header.stamp)
        for msg in (decode(m) for m in reader.messages([topics.COMMANDS]))
        if any(e != 0.0 for e in msg.effort)
    ]
    last_command = max(driving)
    for i in (1, 2, 3):
        cut = [s for s, v in voltages(reader, i) if v == 0.0 and s > last_command]
        assert cut, f'wheel {i} never got 0 V'
        assert cut[0] - last_command <= 5 * T  # within 4 periods of going stale


@pytest.mark.slow
def test_a_dead_servo_stops_the_other_wheels_within_4_periods(dead_servo):
    """The master's stale wheel speeds: 0 V on every wheel 4 periods after the servo's last."""
    cfg, _, _, _, bag = dead_servo
    after = applied_after_the_timeout(cfg, BagReader(bag), 2)
    assert after and all(v == 0.0 for u in after for v in u), after


@pytest.mark.slow
def test_graph_runs_a_wrong_model_and_late_sensors_as_the_components_do(tmp_path):
    """
    Robustness cases reach the nodes.

    Plant mass +30 %, wheel radius -5 % and one period of sensor latency; the lockstep graph still
    equals the offline components, in the band.
    """
    from omp_studies.robustness import BOUND, case_metrics

    overrides = {
        'plant.scale_m': 1.3, 'plant.scale_r': 0.95, 'sensors.delay_periods': 1,
        'simulation.duration': 15.0}
    cfg, codes, graph, _ = run_graph(tmp_path, PAPER, EXPERIMENT, **overrides)
    assert all(code == 0 for code in codes.values()), codes
    offline = simulate_components(cfg)
    n = min(len(graph.t), len(offline.t))
    assert n >= len(offline.t) - 1  # the last frame may race the shutdown
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 'cmd1', 'cmd3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name][:n], rtol=0, atol=1e-9, err_msg=name)
    f = case_metrics(graph)
    assert f.within(BOUND) and f.max_command <= cfg.u_max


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
