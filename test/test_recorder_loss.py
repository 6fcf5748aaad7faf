"""
No run says it succeeded while its bag lost data.

A split size below what one file needs (a chunk) is refused before anything starts, by
omp-launch, by the recorder node and by the bag writer; and a recorder that falls behind the
graph (here: frozen with SIGSTOP while the lockstep graph runs on) fails the run, which names
how many periods the bag lost.
"""

from __future__ import annotations

import json
import os
import signal

from helpers import EXPERIMENT, PAPER
from omp_bag.errors import BagError
from omp_bag.writer import BagWriter
from omp_cli import launch
import pytest


@pytest.mark.parametrize('size', ['1', '1000', '262143'])
def test_a_split_size_below_a_chunk_is_refused_before_any_node_starts(tmp_path, capsys, size):
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '3',
                        '--split-size', size, '--compression', 'none', '--record', str(out)])
    lines = capsys.readouterr().err.splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert lines[0] == (
        'omp-launch: error: --split-size: must be 0 (one file) or at least the chunk size, '
        f'262144 B: a file holds at least one chunk, got {size}')
    assert not out.exists()


def test_the_writer_refuses_files_smaller_than_a_chunk(tmp_path):
    with pytest.raises(BagError, match='at least the chunk size, 4096 B'):
        BagWriter(tmp_path / 'bag', chunk_size=4096, max_bytes=4095)
    BagWriter(tmp_path / 'ok', chunk_size=4096, max_bytes=4096).close()


@pytest.mark.nodes
def test_the_recorder_node_refuses_a_split_below_a_chunk(start_node, tmp_path):
    proc = start_node('bag_recorder', '-p', f'bag.folder:={tmp_path / "bag"}', '-p',
                      'bag.max_size:=100')
    assert proc.proc.wait(timeout=60) == 2
    proc.stopped_by_us = True
    out = proc.output().strip().splitlines()
    assert len(out) == 1 and out[0] == (
        'bag_recorder: error: bag.max_size: must be 0 (one file) or at least the chunk size, '
        '262144 B: a file holds at least one chunk, got 100')
    assert not (tmp_path / 'bag').exists()


class FrozenRecorder(launch.GraphRun):
    """The lockstep graph run, its bag recorder frozen from 1 s to 4 s of sim time."""

    def run_to_end(self, wall_timeout, progress=None):
        pid = self.processes['bag_recorder'].proc.pid
        self.spin_until(lambda: self.sim_time >= 1.0, 60.0, None)
        os.kill(pid, signal.SIGSTOP)
        try:
            self.spin_until(lambda: self.sim_time >= 4.0, 60.0, None)
        finally:
            os.kill(pid, signal.SIGCONT)
        super().run_to_end(wall_timeout, progress)


@pytest.mark.nodes
def test_a_recorder_that_falls_behind_fails_the_run_naming_what_it_lost(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(launch, 'GraphRun', FrozenRecorder)
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '6',
                        '--record', str(out)])
    err = capsys.readouterr().err
    summary = json.loads((out / 'summary.json').read_text())
    periods = round(6 / 0.075) + 1
    assert code == 1, err
    assert summary['failed'] == summary['lost_periods']
    assert 'omp-launch: error: the bag lost ' in err and f"of the run's {periods} periods" in err
    lost = int(summary['lost_periods'].split()[3])
    assert 0 < lost < periods
