"""
Ctrl-C on omp-launch: the graph stops as at the end, and the folder holds what ran.

An interrupted run exits 130, as the other tools do, and leaves a run folder the tools read as
any other: params.yaml, the finalised bag, the trajectory up to the interrupt and a summary
that says the run was interrupted (so failed) and when, in sim time.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import sys

from helpers import EXPERIMENT, PAPER
from omp_bag.reader import BagReader
from omp_cli import launch, plot, report
from omp_cli.api.command import HELD, hold_signals
import pytest

pytestmark = pytest.mark.nodes
INTERRUPT_AT = 1.5  # [s] of sim time


class Interrupted(launch.GraphRun):
    """The graph run, Ctrl-C'd once INTERRUPT_AT s of sim time have run."""

    def run_to_end(self, wall_timeout, progress=None):
        self.spin_until(lambda: self.sim_time >= INTERRUPT_AT, 60.0, None)
        raise KeyboardInterrupt


def test_an_interrupted_run_exits_130_and_leaves_a_folder_the_tools_read(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(launch, 'GraphRun', Interrupted)
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '30',
                        '--record', str(out)])
    err = capsys.readouterr().err
    assert code == 130, err
    assert 'omp-launch: interrupted at ' in err and 'Traceback' not in err
    summary = json.loads((out / 'summary.json').read_text())
    at = summary['run']['interrupted_at_s']
    assert summary['interrupted'] is True and summary['failed'].startswith('interrupted at')
    assert INTERRUPT_AT <= at < 30.0
    with open(out / 'trajectory.csv', newline='') as f:
        t = [float(row['t']) for row in csv.DictReader(f)]
    period = 0.075
    assert t[0] == 0.0 and round(t[-1] / period) >= round(INTERRUPT_AT / period) - 1
    assert (out / 'params.yaml').is_file() and (out / 'bag' / 'metadata.yaml').is_file()
    assert BagReader(out / 'bag').problems() == []  # finalised, nothing lost
    assert plot.main([str(out), '--out', str(tmp_path / 'figures')]) == 0  # no --config needed
    assert report.main([str(out)]) == 0
    assert launch.main(['--config', str(PAPER), '--record', str(out)]) == 2  # the folder's taken


class InterruptedTwice(Interrupted):
    """The interrupted graph run, given a second signal (SECOND) as it starts to stop."""

    SECOND = signal.SIGINT

    def shutdown(self):
        os.kill(os.getpid(), self.SECOND)
        return super().shutdown()


@pytest.mark.parametrize('second', [signal.SIGINT, signal.SIGTERM])
def test_a_second_signal_while_stopping_lets_the_stop_finish(tmp_path, monkeypatch, capfd,
                                                             second):
    monkeypatch.setattr(InterruptedTwice, 'SECOND', second)
    monkeypatch.setattr(launch, 'GraphRun', InterruptedTwice)
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '30',
                        '--record', str(out)])
    err = capfd.readouterr().err
    assert code == 130 and 'Traceback' not in err, err
    assert f'omp-launch: stopping; {second.name} waits until the stop is done' in err
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] is True
    assert (out / 'params.yaml').is_file() and (out / 'trajectory.csv').is_file()
    assert BagReader(out / 'bag').problems() == []  # finalised, nothing lost
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back


class SignalledWhileWriting(io.RawIOBase):
    """A stream whose every write runs SIGINT's handler first, as a signal that came then."""

    def writable(self):
        return True

    def write(self, data):
        signal.getsignal(signal.SIGINT)(signal.SIGINT, None)
        return len(data)


def test_a_signal_held_off_during_a_write_to_stderr_says_so_and_raises_nothing(
        monkeypatch, capfd):
    """The held-off signal's line, from inside a write whose buffer is held, is said whole."""
    previous = {sig: signal.getsignal(sig) for sig in HELD}
    monkeypatch.setattr(sys, 'stderr', io.TextIOWrapper(io.BufferedWriter(
        SignalledWhileWriting()), line_buffering=True))
    try:
        hold_signals('omp-launch')
        print('stopping the graph', file=sys.stderr, flush=True)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    assert capfd.readouterr().err == (
        'omp-launch: stopping; SIGINT waits until the stop is done (SIGKILL ends it at once)\n')


def test_the_timeline_shows_where_a_runs_wall_time_goes(tmp_path, capsys):
    """Every node's spawn, ready, first output, stop and exit, printed and kept."""
    out = tmp_path / 'run'
    assert launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '1',
                        '--timeline', '--record', str(out)]) == 0
    printed = capsys.readouterr().out
    timeline = json.loads((out / 'summary.json').read_text())['run']['timeline']
    nodes = {'plant_sim', 'line_detector', 'compass', 'wheel_servo_1', 'wheel_servo_2',
             'wheel_servo_3', 'backstepping_master', 'bag_recorder'}
    assert set(timeline) == nodes | {'graph'}
    graph = timeline['graph']
    for name in nodes:
        events = timeline[name]
        assert events['spawn'] <= events['ready'] <= graph['plant_started'], name
        assert graph['end_reached'] <= events['stop'] <= events['exit'], name
        # the recorder's output is the bag, not a topic
        assert ('first_output' in events) == (name != 'bag_recorder'), name
    header, *rows = printed[:printed.index('graph run:')].strip().splitlines()
    assert header.split() == list(launch.TIMELINE)
    assert {row.split()[0] for row in rows} == nodes | {'graph'}
