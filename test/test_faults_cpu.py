"""
A busy CPU: commands that come late or never are counted, and none reaches a motor late.

And omp-launch's --realtime-priority (SCHED_FIFO for the master and the servos) and --cpus
(every node's affinity); the jitter they buy is measured by bench/bench_faults_cpu.py.
"""

import json
import os
import subprocess

from helpers import EXPERIMENT, PAPER, run
from omp_bag.reader import BagReader
from omp_cli.launch import main as launch_main
from omp_control.config import write_parameters
from omp_control.servo import ServoParams, WheelServo
from omp_ros import topics
from omp_ros.msgs import serialized_stamp_ns
from omp_ros.supervisor import schedule
import pytest

T = 75_000_000  # [ns] the experiment's period
S = 1_000_000_000  # [ns]


def servo() -> WheelServo:
    return WheelServo(ServoParams('voltage', 0.0, 0.0, 12.0, stale_after=4 * T * 1e-9,
                                  period=T * 1e-9))


@pytest.mark.parametrize('clock, applied', [(S + T, 5.0), (S + T + 1, None), (S + 2 * T, None)])
def test_a_command_after_its_period_never_reaches_the_motor(clock, applied):
    s = servo()
    s.measure(S, 0.0)
    s.tick(clock)  # the servo's clock when the command of the period S comes
    assert s.apply(S, 5.0) == applied
    assert s.late == (applied is None)
    assert s.voltage == (5.0 if applied else 0.0)


def test_the_servo_counts_the_periods_without_a_command_in_time():
    s = servo()
    s.measure(S, 0.0)
    s.tick(S)
    s.apply(S, 1.0)  # period 0: in time
    for k in (1, 2, 3, 4, 5):
        s.measure(S + k * T, 0.0)
        s.tick(S + k * T)
        if k in (1, 4):
            s.apply(S + k * T, 1.0)  # in time
        if k == 2:
            s.tick(S + 3 * T + 1)  # the command of period 2 comes after period 3 began
            s.apply(S + 2 * T, 1.0)
    s.measure(S + 6 * T, 0.0)
    # periods 0 to 5 are over: 2 (late), 3 and 5 (never) had no command in time
    assert (s.periods, s.missed, s.late) == (6, 3, 1)


def test_a_realtime_priority_not_permitted_is_one_line_exit_2(tmp_path, monkeypatch):
    def refuse(*args):
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    code, out, err = run(launch_main, ['--config', str(PAPER), '--realtime-priority', '10',
                                       '--record', str(tmp_path / 'run')])
    assert code == 2 and out == ''
    assert err.splitlines() == ['omp-launch: error: --realtime-priority: SCHED_FIFO is not '
                                'permitted here (it needs root or CAP_SYS_NICE)']
    assert not (tmp_path / 'run').exists()


@pytest.mark.parametrize('options, line', [
    (['--cpus', '0-999'], 'omp-launch: error: --cpus: CPU '),
    (['--cpus', 'one'], 'omp-launch: error: argument --cpus: CPU numbers or ranges'),
    (['--cpus', '1-0'], 'omp-launch: error: argument --cpus: CPU numbers or ranges'),
    (['--cpus', '0-99999999'], 'omp-launch: error: argument --cpus: CPU 99999999: Linux'),
    (['--realtime-priority', '0'], 'omp-launch: error: argument --realtime-priority: must be'),
])
def test_bad_cpu_options_are_one_line_exit_2(tmp_path, options, line):
    code, out, err = run(launch_main, ['--config', str(PAPER), *options,
                                       '--record', str(tmp_path / 'run')])
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith(line), err
    assert not (tmp_path / 'run').exists()


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root')
def test_schedule_puts_every_thread_of_a_process_under_fifo_on_its_cpus():
    proc = subprocess.Popen(['sleep', '30'])
    try:
        schedule(proc.pid, 10, frozenset({0}))
        assert os.sched_getscheduler(proc.pid) == os.SCHED_FIFO
        assert os.sched_getparam(proc.pid).sched_priority == 10
        assert os.sched_getaffinity(proc.pid) == {0}
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root')
def test_a_realtime_run_says_each_control_nodes_periods_in_its_summary(tmp_path):
    write_parameters(tmp_path / 'run.yaml', {'simulation.duration': 3.0, 'run.mode': 'realtime'})
    configs = [a for f in (PAPER, EXPERIMENT, tmp_path / 'run.yaml') for a in ('--config', str(f))]
    code, out, err = run(launch_main, [*configs, '--realtime-priority', '10', '--cpus', '0',
                                       '--record', str(tmp_path / 'run')])
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert 'periods' in summary, summary['failed']  # the graph ran
    periods = summary['periods']
    assert set(periods) == {'backstepping_master', 'wheel_servo_1', 'wheel_servo_2',
                            'wheel_servo_3'}, err
    read = [topics.ODOM, topics.E_P, *(f(i) for f in (topics.wheel_speed, topics.wheel_voltage)
                                       for i in (1, 2, 3))]
    bag = {topic: set() for topic in read}  # topic -> the distinct stamps [ns] the bag holds
    for m in BagReader(tmp_path / 'run' / 'bag').messages(read):
        bag[m.topic].add(serialized_stamp_ns(m.data))
    frames = len(bag[topics.ODOM])  # the run's periods: 3 s of 75 ms, and the last frame
    for node, counts in periods.items():
        if node == 'backstepping_master':
            # its periods are the frames it had: at least those it answered with the law,
            # at most the run's
            assert len(bag[topics.E_P]) <= counts['periods'] <= frames, (node, counts)
        else:
            # a servo's are the encoder readings it took after its first command in time (a
            # starved machine can make the first ones late); its speeds answer each reading,
            # its voltages each command, the first one first. Its last word, at the stop, has
            # them all but the reading its first command may have come after.
            wheel = int(node[-1])
            first = min(bag[topics.wheel_voltage(wheel)])
            after = sum(t > first for t in bag[topics.wheel_speed(wheel)])
            assert after - 1 <= counts['periods'] <= after, (node, counts, after)
        # a loaded machine may make some late; never more missed than there were
        assert 0 <= counts['missed'] <= counts['periods'] and counts['late'] >= 0
