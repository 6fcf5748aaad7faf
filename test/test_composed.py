"""
The graph composed in one process, and the stop of either form.

A composed lockstep run (omp-launch --composed: every node its own rclpy node in one process)
records what the graph of a process a node records, period for period, and equals the
offline components to 1e-9, as the graph of processes forked from the fork server (the
default) equals the graph of console scripts; its nodes stop in the graph's order with exit
status 0; a bad parameter or node name is one line and exit status 2. A node killed mid-run ends
omp-launch with exit status 1 once the others have stopped in order, every wheel's last
word 0 V.
"""

import re
import signal
import subprocess
import sys

from helpers import EXPERIMENT, PAPER
from numpy.testing import assert_allclose
from omp_bag.reader import BagReader
from omp_cli import launch
from omp_control.config import config_from_parameters, read_parameters
from omp_ros import topics
from omp_ros.forkserver import AdoptedProcess
from omp_ros.msgs import decode, stamp_ns
from omp_ros.processes import ManagedProcess, node_env, reserve_domain_id
from omp_ros.recorded import trajectory_from_bag
from omp_ros.supervisor import COMPOSED, graph_nodes, GraphRun, STOP_STAGES
from omp_sim.components import simulate_components
import pytest

pytestmark = pytest.mark.nodes  # node processes over DDS

DURATION = 3.0  # [s] of sim time per run (40 periods of 75 ms)


def run_graph(folder, composed: bool, forked: bool = True):
    """
    One lockstep camera run recorded into folder/bag: (cfg, exit codes, trajectory, run).

    ``forked``: the separate processes forked from the fork server, or each its console script.
    """
    overrides = {'simulation.duration': DURATION}
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]), **overrides})
    (folder / 'logs').mkdir()
    run = GraphRun(cfg, [PAPER, EXPERIMENT], overrides, bag_folder=folder / 'bag',
                   log_dir=folder / 'logs', composed=composed, forked=forked)
    try:
        run.start()
        run.run_to_end(60.0 + 3 * DURATION)
        assert not run.silences, [str(s) for s in run.silences]
    finally:
        codes = run.shutdown()
    return cfg, codes, trajectory_from_bag(folder / 'bag', cfg), run


@pytest.fixture(scope='module')
def composed(tmp_path_factory):
    return run_graph(tmp_path_factory.mktemp('composed'), composed=True)


@pytest.fixture(scope='module')
def separate(tmp_path_factory):
    return run_graph(tmp_path_factory.mktemp('separate'), composed=False)


@pytest.fixture(scope='module')
def scripts(tmp_path_factory):
    return run_graph(tmp_path_factory.mktemp('scripts'), composed=False, forked=False)


def test_a_composed_run_is_one_process_whose_nodes_all_exit_0(composed):
    _, codes, _, run = composed
    assert list(run.processes) == [COMPOSED]
    assert codes == dict.fromkeys((s.name for s in graph_nodes(record=True)), 0)
    log = (run.log_dir / f'{COMPOSED}.log').read_text()
    assert 'Traceback' not in log and 'ERROR' not in log, log


def test_the_composed_graph_equals_the_components_and_the_separate_processes(
        composed, separate):
    cfg, _, graph, _ = composed
    _, _, apart, _ = separate
    offline = simulate_components(cfg)
    assert len(graph.t) == len(apart.t) == cfg.periods
    for name in ('x', 'y', 'theta', 'e_x', 'e_y', 'e_theta', 'u1', 'u2', 'u3'):
        assert_allclose(graph.columns[name], apart.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)
        assert_allclose(graph.columns[name], offline.columns[name][:len(graph.t)], rtol=0,
                        atol=1e-9, err_msg=name)


def test_the_forked_processes_record_the_run_the_console_scripts_record(separate, scripts):
    """Each node forked from the fork server, a child of the launcher, or each its script."""
    cfg, codes, forked, run = separate
    _, script_codes, apart, script_run = scripts
    assert codes == script_codes == dict.fromkeys((s.name for s in graph_nodes(True)), 0)
    assert {type(p.proc) for p in run.processes.values()} == {AdoptedProcess}
    assert {type(p.proc) for p in script_run.processes.values()} == {subprocess.Popen}
    assert len(forked.t) == len(apart.t) == cfg.periods
    for name in ('x', 'y', 'theta', 'e_x', 'e_y', 'e_theta', 'u1', 'u2', 'u3'):
        assert_allclose(forked.columns[name], apart.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)


def stamps(bag: BagReader) -> dict[str, set[int]]:
    """
    Return topic -> the stamps of its messages [ns].

    A frame the lockstep plant sent again (a busy machine's late answer) is the same frame,
    the same stamp: what differs between runs is how many repeats, not what they hold. The
    master's lifecycle transitions are left out (their times are not the graph's).
    """
    out = {topic: set() for topic in bag.counts()}
    for m in bag.messages():
        msg = decode(m)
        if hasattr(msg, 'clock'):
            stamp = msg.clock
        elif hasattr(msg, 'markers'):
            stamp = msg.markers[0].header.stamp
        elif hasattr(msg, 'transition'):
            continue  # the master's lifecycle: when it changed state, not a period's data
        else:
            stamp = msg.header.stamp
        out[m.topic].add(stamp_ns(stamp))
    return out


def test_the_composed_bag_holds_what_the_separate_processes_bag_holds(composed, separate):
    """
    Every topic with the same stamps, the servos' last 0 V included (their own stop).

    /diagnostics aside: it says what happened when it happened (the period counts each wall
    second they change, a stop's causes), so two runs hold the same topic, not the same times.
    """
    bags = [BagReader(run.bag_folder) for *_, run in (composed, separate)]
    held = [stamps(bag) for bag in bags]
    for h in held:
        assert h.pop(topics.DIAGNOSTICS)
    assert held[0].keys() == held[1].keys()
    assert held[0] == held[1], {t: (held[0][t] - held[1][t], held[1][t] - held[0][t])
                                for t in held[0] if held[0][t] != held[1][t]}
    for bag in bags:
        for i in (1, 2, 3):
            last = list(bag.messages([topics.wheel_voltage(i)]))[-1]
            assert decode(last).effort[0] == 0.0


def stamped(bag: BagReader, topic: str) -> list[tuple[int, float]]:
    """Return (stamp [ns], first effort) of every message of ``topic`` the bag holds."""
    return [(stamp_ns(msg.header.stamp), msg.effort[0])
            for msg in (decode(m) for m in bag.messages([topic]))]


def assert_every_servos_stop_word_recorded(bag: BagReader) -> int:
    """
    Assert the bag holds each servo's stop word: 0 V stamped 1 ns after the last command.

    Its last /wheel_i/voltage is 0 V, too. Return the last command's stamp [ns].
    """
    last_command = max(stamp for stamp, _ in stamped(bag, topics.COMMANDS))
    for i in (1, 2, 3):
        voltages = stamped(bag, topics.wheel_voltage(i))
        assert (last_command + 1, 0.0) in voltages, (i, voltages[-3:])
        assert voltages[-1][1] == 0.0, (i, voltages[-3:])
    return last_command


@pytest.mark.parametrize('form', ['composed', 'separate'])
def test_every_wheels_last_voltage_in_the_bag_is_its_servos_stop(request, form):
    """
    After the run's last period the servos say 0 V, and the recorder, stopped last, has it.

    Counted in periods: the last period's command drove the wheels (not 0 V), the stop word
    follows it within the period, and nothing of the servos' comes after it.
    """
    cfg, _, _, run = request.getfixturevalue(form)
    T = round(cfg.period * 1e9)
    bag = BagReader(run.bag_folder)
    last_command = assert_every_servos_stop_word_recorded(bag)
    assert last_command >= run.end_ns - T  # the run's last period was commanded
    for i in (1, 2, 3):
        voltages = stamped(bag, topics.wheel_voltage(i))
        assert voltages[-1] == (last_command + 1, 0.0), voltages[-3:]
        assert voltages[-2][0] == last_command and voltages[-2][1] != 0.0, voltages[-3:]


def composed_process(tmp_path, *argv):
    domain, sock = reserve_domain_id()
    try:
        proc = ManagedProcess(COMPOSED, [sys.executable, '-m', 'omp_nodes.composed', *argv],
                              node_env(domain), tmp_path / 'composed.log')
        proc.proc.wait(timeout=60)
        return proc.stop(), proc.output()
    finally:
        sock.close()


@pytest.mark.parametrize('argv, line', [
    (['compass', 'wheel_servo_9'],
     'composed_graph: error: no node wheel_servo_9: the graph has line_detector, compass'),
    ([], 'composed_graph: error: no node given'),
    (['compass', 'wheel_servo_2', 'bad'],
     'wheel_servo_2: error: servo.kp: must be in [0, 10000] V s/rad, got -2.0'),
])
def test_a_bad_node_or_parameter_exits_2_in_one_line(tmp_path, argv, line):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    servo: {kp: -2.0}\n')
    files = ['--params-file', str(PAPER)] + (['--params-file', str(bad)] if 'bad' in argv else [])
    code, out = composed_process(tmp_path, *(a for a in argv if a != 'bad'), '--ros-args', *files)
    assert code == 2, out
    assert out.startswith(line) and len(out.strip().splitlines()) == 1, out


def timeline_of(printed: str) -> dict[str, dict[str, float]]:
    """Return omp-launch --timeline's table as node -> {event: wall s} (the events it had)."""
    header, *rows = printed[:printed.index('graph run:') if 'graph run:' in printed else None] \
        .strip().splitlines()
    events = header.split()
    return {name: {e: float(v) for e, v in zip(events, values) if v != '-'}
            for name, *values in (row.split() for row in rows)}


@pytest.mark.parametrize('composed_flag', [False, True])
def test_a_node_killed_mid_run_ends_the_launcher_once_the_rest_stopped_in_order(
        tmp_path, monkeypatch, capsys, composed_flag):
    """
    Kill the master (or the composed graph's process) mid-run: omp-launch exits 1.

    The death is noticed before anything is stopped; the plant stops first, the nodes acting
    on its frames next, the recorder last, each of them exiting 0, and every wheel's last
    voltage in the bag is 0 V (each servo's own stop). The composed graph's process takes
    all its nodes with it.
    """

    class Killing(launch.GraphRun):
        """The graph run, its master (or the composed process) killed at 1 s of sim time."""

        def run_to_end(self, wall_timeout, progress=None):
            self.spin_until(lambda: self.sim_time >= 1.0, 60.0, None)
            victim = self.processes[COMPOSED if self.composed else 'backstepping_master']
            victim.proc.send_signal(signal.SIGKILL)
            super().run_to_end(wall_timeout, progress)

    monkeypatch.setattr(launch, 'GraphRun', Killing)
    out = tmp_path / 'run'
    argv = ['--config', str(PAPER), '--config', str(EXPERIMENT), '--mode', 'realtime',
            '--duration', '10', '--record', str(out), '--timeline']
    code = launch.main(argv + (['--composed'] if composed_flag else []))
    printed, err = capsys.readouterr()
    assert code == 1, err
    timeline = timeline_of(printed)
    victims = set(timeline) - {'graph'} if composed_flag else {'backstepping_master'}
    died = [name for name, events in timeline.items() if 'died' in events]
    assert set(died) == victims, timeline
    exits = dict(re.findall(r'^omp-launch: (\w+) exited with status (-?\d+)$', err, re.M))
    assert exits == dict.fromkeys(victims, '-9'), err
    if composed_flag:
        return
    death = timeline['backstepping_master']['died']
    stage = {name: i for i, names in enumerate(STOP_STAGES) for name in names}
    for name, events in timeline.items():
        if name in ('graph', 'backstepping_master'):
            continue
        assert death <= events['stop'] <= events['exit'], name
        for other, its in timeline.items():  # a later stage stops once the earlier exited
            if other != 'graph' and stage[other] < stage[name]:
                assert its['exit'] <= events['stop'], (other, name)
    assert_every_servos_stop_word_recorded(BagReader(out / 'bag'))
