"""
The graph paced to the wall clock, and omp-launch's runs of it.

A node frozen mid-run fails the run and is named; the realtime graph converges within the
paper's bands; omp-launch records a run, says when the line was never in view and refuses a
bad configuration.
"""

import json
import math
import os
import signal

from helpers import EXPERIMENT, PAPER
import numpy as np
from omp_cli import launch
from omp_cli.launch import main as launch_main
import pytest
from test_graph import run_graph

pytestmark = pytest.mark.nodes  # node processes over DDS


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
