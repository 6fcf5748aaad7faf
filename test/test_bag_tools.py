"""Bag tools on a recorded run: info, replay, a bag cut short, plots and the report."""

import csv
import json
from pathlib import Path
import shutil
import subprocess
import sys
import time

from helpers import EXPERIMENT, PAPER, wait_until
from mcap.reader import make_reader
import numpy as np
from omp_bag.info import bag_info
from omp_bag.reader import BagReader
from omp_cli.api.figures import FIGURES
from omp_cli.bag_info import format_info
from omp_cli.bag_info import main as info_main
from omp_cli.launch import main as launch_main
from omp_cli.plot import main as plot_main
from omp_cli.report import main as report_main
from omp_ros import topics
from omp_ros.msgs import message_class
from omp_ros.private import PrivateNode
from omp_ros.processes import executable, node_env
from omp_ros.replay import qos_of
import pytest
from rclpy.exceptions import InvalidHandle
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.nodes  # node processes over DDS


@pytest.fixture(scope='module')
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('recorded') / 'run'
    assert launch_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '6',
                        '--record', str(out)]) == 0
    return out


@pytest.fixture(scope='module')
def truncated(run_dir, tmp_path_factory):
    """Return the run's bag cut at half its length, without metadata.yaml: a killed recorder."""
    folder = tmp_path_factory.mktemp('cut') / 'bag'
    folder.mkdir()
    src = next((run_dir / 'bag').glob('*.mcap'))
    data = src.read_bytes()
    (folder / src.name).write_bytes(data[: len(data) // 2])
    return folder


def test_bag_info_counts_every_topic(run_dir, capsys):
    assert info_main([str(run_dir / 'bag')]) == 0
    printed = capsys.readouterr().out
    meta = (run_dir / 'bag' / 'metadata.yaml').read_text()
    info = bag_info(run_dir / 'bag')
    assert info.count == int(meta.split('message_count: ')[1].split()[0])
    assert 'Topic: /wheel_commands' in printed and 'Type: sensor_msgs/msg/JointState' in printed
    # from log times over a 6 s run: a frame logged a period late at either end is 2.5 %
    assert info.topics['/camera/image_raw'].rate() == pytest.approx(1 / 0.075, rel=0.05)
    assert 'Damaged' not in printed


@pytest.mark.parametrize(
    'make',
    [lambda d: d / 'nothing', lambda d: (d / 'x.mcap').write_text('not a bag') and d / 'x.mcap'])
def test_bag_info_bad_input(make, tmp_path, capsys):
    assert info_main([str(make(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert err.startswith('omp-bag-info: error: ') and err.count('\n') == 1


def test_a_bag_cut_short_reads_up_to_the_cut(run_dir, truncated):
    intact = BagReader(run_dir / 'bag')
    full = list(intact.messages())
    reader = BagReader(truncated)
    cut = list(reader.messages())
    assert reader.damaged and not intact.damaged
    assert 0.3 * len(full) < len(cut) < len(full)
    full_by_key = {(m.topic, m.log_time, m.data) for m in full}
    assert all((m.topic, m.log_time, m.data) in full_by_key for m in cut)
    assert 'Damaged' in format_info(bag_info(truncated))


def replay(bag, *args, domain):
    return subprocess.run(
        [executable('omp-replay'), str(bag), *args], env=node_env(domain), capture_output=True,
        text=True, timeout=120)


def collect_raw(probe, channels: dict, topic: str) -> list:
    """
    Return the list the probe appends each message of a replayed topic to (CDR bytes).

    With the topic's recorded QoS, but a deep queue: what DDS delivers is kept until this busy
    process gets to it (a queue of 10 drops the oldest when it falls behind).
    """
    box: list = []
    deep = qos_of(channels[topic][1])
    deep.depth = 1000
    probe.node.create_subscription(message_class(channels[topic][0]), topic, box.append, deep,
                                   raw=True)
    return box


def test_replay_into_another_process_every_message_once_in_order(run_dir, probe, domain):
    reader = BagReader(run_dir / 'bag')
    channels = reader.channels()
    wanted = [topics.COMMANDS, topics.E_P]
    got = {t: collect_raw(probe, channels, t) for t in wanted}
    t0 = time.monotonic()
    proc = replay(  # from the probe's match on: its discovery may take long on a busy machine
        run_dir / 'bag', '--topics', *wanted, '--rate', '2', '--subscribers', '1', '--delay',
        '0', domain=domain)
    wall = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr
    recorded = {t: [m.data for m in reader.messages([t])] for t in wanted}
    wait_until(lambda: all(len(got[t]) >= len(recorded[t]) for t in wanted), 10, 'every message')
    for t in wanted:
        assert got[t] == recorded[t], t  # once each, in order, byte for byte
    span = (
        max(m.log_time for m in reader.messages(wanted))
        - min(m.log_time for m in reader.messages(wanted))
    ) * 1e-9
    assert wall >= span / 2 * 0.9  # paced at rate 2


def test_replay_waits_for_a_late_subscriber_and_sends_it_every_message(run_dir, probe, domain):
    reader = BagReader(run_dir / 'bag')
    recorded = [m.data for m in reader.messages([topics.COMMANDS])]
    proc = subprocess.Popen(
        [executable('omp-replay'), str(run_dir / 'bag'), '--topics', topics.COMMANDS, '--rate',
         '0', '--subscribers', '1', '--delay', '0'], env=node_env(domain),
        stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: probe.node.get_publishers_info_by_topic(topics.COMMANDS), 60,
                   "the replay's publisher")
        got = collect_raw(probe, reader.channels(), topics.COMMANDS)  # after it is up
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    wait_until(lambda: len(got) >= len(recorded), 10, 'every message')
    assert got == recorded  # from the first: it waited for the subscriber's match


def test_replay_with_clock_publishes_the_recorded_time(run_dir, probe, domain):
    clock = probe.collect(Clock, '/clock', 10)
    collect_raw(probe, BagReader(run_dir / 'bag').channels(), topics.E_P)  # a subscriber each
    proc = replay(
        run_dir / 'bag', '--topics', topics.E_P, '--clock', '--rate', '4', '--subscribers', '1',
        '--delay', '0', domain=domain)
    assert proc.returncode == 0, proc.stderr
    wait_until(lambda: clock, 5, '/clock')
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock]
    recorded = sorted({m.log_time for m in BagReader(run_dir / 'bag').messages([topics.E_P])})
    assert (
        stamps == sorted(stamps)
        and set(stamps) <= set(recorded)
        and len(stamps) >= 0.9 * len(recorded)
    )


def test_replay_of_a_bag_cut_short_says_what_it_lost(truncated, domain):
    proc = replay(truncated, '--rate', '0', '--delay', '0', domain=domain)
    assert proc.returncode == 0
    assert 'omp-replay: warning: bag_0.mcap byte ' in proc.stderr and 'cut short' in proc.stderr


#: what the tools say of the corrupted chunk: the recorder compresses with zstd by default, and
#: zstd finds most damage before the chunk's CRC can
DAMAGED_CHUNK = ('a zstd chunk cannot be decompressed', 'a chunk fails its CRC check')


@pytest.fixture(scope='module')
def corrupted(run_dir, tmp_path_factory):
    """
    Return a copy of the run folder, 64 bytes overwritten amid a chunk of its bag's middle.

    The chunk nearest the middle that holds commands and images (which chunk holds what
    follows the recorder's wall-time flushes).
    """
    folder = Path(shutil.copytree(run_dir, tmp_path_factory.mktemp('corrupted') / 'run'))
    mcap = next((folder / 'bag').glob('*.mcap'))
    with open(mcap, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    index = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    both = {i for i, c in summary.channels.items() if c.topic in (topics.COMMANDS, topics.IMAGE)}
    chunk = min((c for c in index if both <= set(c.message_index_offsets)),
                key=lambda c: abs(index.index(c) - len(index) // 2))
    raw = bytearray(mcap.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    raw[middle:middle + 64] = bytes(64)
    mcap.write_bytes(bytes(raw))
    return folder


def test_replay_of_a_corrupted_bag_sends_only_what_can_be_trusted(
        run_dir, corrupted, probe, domain):
    wanted = [topics.COMMANDS, topics.IMAGE]
    intact, damaged = BagReader(run_dir / 'bag'), BagReader(corrupted / 'bag')
    trusted = {t: [m.data for m in damaged.messages([t])] for t in wanted}
    whole = {t: [m.data for m in intact.messages([t])] for t in wanted}
    assert all(len(trusted[t]) < len(whole[t]) for t in wanted)  # the chunk held both
    channels = damaged.channels()
    got = {t: collect_raw(probe, channels, t) for t in wanted}
    proc = replay(corrupted / 'bag', '--topics', *wanted, '--rate', '4', '--subscribers', '1',
                  '--delay', '0', domain=domain)
    assert proc.returncode == 0 and 'omp-replay: warning: ' in proc.stderr
    assert any(s in proc.stderr for s in DAMAGED_CHUNK) and 'missing ' in proc.stderr
    wait_until(lambda: len(got[topics.COMMANDS]) >= len(trusted[topics.COMMANDS]), 10,
               'the commands')
    assert got[topics.COMMANDS] == trusted[topics.COMMANDS]  # reliable: all, once, in order
    assert set(got[topics.IMAGE]) <= set(trusted[topics.IMAGE])  # best effort: no damaged one


def test_plot_and_through_of_a_corrupted_bag_say_so_and_go_on(corrupted, tmp_path, capsys,
                                                              domain):
    assert plot_main([str(corrupted / 'bag'), '--out', str(tmp_path / 'figs')]) == 0
    err = capsys.readouterr().err
    assert 'omp-plot: warning: ' in err and any(s in err for s in DAMAGED_CHUNK)
    assert all((tmp_path / 'figs' / f'{name}.png').is_file() for name in FIGURES)
    proc = replay(corrupted / 'bag', '--through', 'compass', domain=domain)
    assert proc.returncode == 0 and 'omp-replay: warning: ' in proc.stderr, proc.stderr


@pytest.mark.parametrize('args, says', [
    (['--topics', '/no/such/topic'], 'topic /no/such/topic is not in the bag'),
    (['--rate', '-1'], '--rate'), (['--subscribers', '-1'], '--subscribers')])
def test_replay_bad_input(run_dir, domain, args, says):
    proc = replay(run_dir / 'bag', *args, domain=domain)
    assert (
        proc.returncode == 2
        and proc.stderr.startswith('omp-replay: error: ')
        and says in proc.stderr
    )
    assert proc.stderr.count('\n') == 1


def test_replay_of_a_file_that_is_not_mcap(tmp_path, domain):
    (tmp_path / 'x.mcap').write_bytes(b'\x00' * 100)
    proc = replay(tmp_path / 'x.mcap', domain=domain)
    assert proc.returncode == 2 and 'not an MCAP file' in proc.stderr


def test_plot_from_the_bag_and_from_the_csv(run_dir, tmp_path):
    for source, out in (
            (run_dir / 'bag', tmp_path / 'from_bag'),
            (run_dir / 'trajectory.csv', tmp_path / 'from_csv')):
        assert plot_main([str(source), '--out', str(out)]) == 0
        for name in FIGURES:
            png = out / f'{name}.png'
            assert png.read_bytes()[:4] == b'\x89PNG' and png.stat().st_size > 5000, (source, name)


def test_plots_come_from_the_data(run_dir, tmp_path):
    """A run with a known error of 2 mm in e_x shows it; the figures without e_x do not change."""
    shutil.copy(run_dir / 'params.yaml', tmp_path / 'params.yaml')
    rows = list(csv.reader(open(run_dir / 'trajectory.csv', newline='')))
    i = rows[0].index('e_x')
    shifted = [rows[0]] + [r[:i] + [str(float(r[i]) + 0.002)] + r[i + 1:] for r in rows[1:]]
    with open(tmp_path / 'trajectory.csv', 'w', newline='') as fh:
        csv.writer(fh).writerows(shifted)
    assert plot_main([str(run_dir / 'trajectory.csv'), '--out', str(tmp_path / 'a')]) == 0
    assert plot_main([str(tmp_path / 'trajectory.csv'), '--out', str(tmp_path / 'b')]) == 0
    for name, changes in (
            ('posture_error', True), ('tracking_errors_bands', True), ('wheel_speeds', False)):
        same = (tmp_path / 'a' / f'{name}.png').read_bytes() == (
            tmp_path / 'b' / f'{name}.png').read_bytes()
        assert same != changes, name


def test_plot_bad_input(tmp_path, capsys):
    assert plot_main([str(tmp_path / 'none.csv'), '--out', str(tmp_path / 'o')]) == 2
    assert capsys.readouterr().err.startswith('omp-plot: error: RUN: ')


def test_report_puts_our_numbers_beside_the_papers(run_dir, capsys):
    assert report_main([str(run_dir)]) == 0
    text = (run_dir / 'report.md').read_text()
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert f"{summary['convergence_time_s']:.3f}" in text and 'about 4' in text
    assert '0.2056' in text and '±2.96' in text and '0.0115 to 0.0159' in text
    assert '![posture_error](posture_error.png)' in text
    assert np.isfinite(summary['steady_linear_velocity_m_s'])


@pytest.mark.parametrize(
    'node', ['line_detector', 'compass', 'backstepping_master', 'wheel_servo'])
def test_through_a_node_reproduces_the_lockstep_recording(run_dir, domain, node):
    proc = replay(run_dir / 'bag', '--through', node, domain=domain)
    assert proc.returncode == 0, proc.stderr
    assert 'identical to the recording' in proc.stdout, proc.stdout


@pytest.mark.parametrize('node, change, differs, same', [
    ('backstepping_master', 'controller.K2:=[5.0, 5.0, 5.0]', '/wheel_commands', '/master/e_p'),
    ('line_detector', 'line_detector.threshold:=100', '/camera/line', None)])
def test_through_shows_a_changed_parameter(run_dir, domain, node, change, differs, same):
    proc = replay(run_dir / 'bag', '--through', node, '--set', change, domain=domain)
    assert proc.returncode == 0, proc.stderr
    rows = {
        line.split()[0]: line.split() for line in proc.stdout.splitlines() if line.startswith('/')}
    assert float(rows[differs][4]) > 0 and 'DIFFERS' in proc.stdout
    if same:
        assert float(rows[same][4]) == 0  # e_p does not depend on K2


def test_through_runs_as_a_module(run_dir, domain):
    """``python -m omp_cli.replay`` is the same program as omp-replay, --through included."""
    proc = subprocess.run(
        [sys.executable, '-m', 'omp_cli.replay', str(run_dir / 'bag'), '--through', 'compass'],
        env=node_env(domain), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'identical to the recording' in proc.stdout


def test_through_bad_node(run_dir, domain):
    proc = replay(run_dir / 'bag', '--through', 'lidar', domain=domain)
    assert proc.returncode == 2 and "--through: no node 'lidar'" in proc.stderr


def test_replay_stops_cleanly_on_ctrl_c(run_dir, probe, domain):
    import signal

    got = collect_raw(probe, BagReader(run_dir / 'bag').channels(), topics.COMMANDS)
    proc = subprocess.Popen(
        [executable('omp-replay'), str(run_dir / 'bag'), '--loop', '--delay', '0'],
        env=node_env(domain), stderr=subprocess.PIPE, text=True)
    wait_until(lambda: got, 60, 'the replay playing')  # its start-up may take seconds; looping
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 0
    assert 'published' in proc.stderr.read()


def test_replay_of_a_missing_bag(tmp_path, domain):
    proc = replay(tmp_path / 'nowhere', domain=domain)
    assert (
        proc.returncode == 2
        and proc.stderr.startswith('omp-replay: error: ')
        and 'no such bag' in proc.stderr
    )


def test_a_private_node_spins_until_done_or_the_timeout(domain):
    ros = PrivateNode('test_private', domain)
    try:
        calls = []
        assert ros.spin_until(lambda: len(calls) >= 3, 5.0, 0.01, lambda: calls.append(1))
        assert len(calls) == 3  # once before each wait
        assert not ros.spin_until(lambda: False, 0.2, 0.01, lambda: calls.append(1))
        assert len(calls) > 3  # it waited, then gave up
    finally:
        ros.close()
    with pytest.raises(InvalidHandle):  # shut down and destroyed, its participant with it
        ros.context.ok()
