"""
A run folder's figures: every one written, the same drawn by omp-sim's worker as here, whole.

omp-sim draws the figures in a worker process started before the run (omp_cli.api.run_folder
.FigureWorker); what it draws is the same, byte for byte, as write_run draws in the process
itself. An error in drawing a figure, or the worker's death, is raised by the command, with no
run folder, no staging folder and no half-written file left, and no worker; omp-sim ended by a
signal while its worker runs leaves neither. The command's start-up imports only what it uses.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from helpers import camera_run, EXPERIMENT, PAPER, REPO
from omp_cli.api import figures
from omp_cli.api.figures import ALONG_TRACK, FIGURES
from omp_cli.api.run_folder import FigureWorker, summary_of, write_run
import psutil
import pytest

pytestmark = pytest.mark.forks  # the figure worker forks

WAIT = 60.0  # [s] wall: the longest a check waits for a process to appear or to end
RUN_FILES = {'trajectory.csv', 'params.yaml', 'summary.json'}


@pytest.fixture(scope='module')
def lap():
    """Return (config, trajectory, summary) of 12 s of the paper's camera loop."""
    cfg, result = camera_run(**{'simulation.duration': 12.0})
    return cfg, result, summary_of(result, cfg)


@pytest.fixture
def children():
    """Return a function listing the processes this test started (and still has)."""
    before = {p.pid for p in psutil.Process().children(recursive=True)}  # another test's

    def started() -> list[psutil.Process]:  # multiprocessing's resource tracker is its own
        ours = []
        for p in psutil.Process().children(recursive=True):
            try:
                if p.pid not in before and 'resource_tracker' not in ' '.join(p.cmdline()):
                    ours.append(p)
            except (psutil.ZombieProcess, psutil.NoSuchProcess):
                pass  # ended already: nothing left running
        return ours
    return started


def test_the_worker_draws_every_figure_the_same_as_the_process_itself(lap, tmp_path, children):
    cfg, result, summary = lap
    write_run(tmp_path / 'here', result, summary, cfg.params)
    write_run(tmp_path / 'worker', result, summary, cfg.params, worker=FigureWorker())
    assert children() == []  # write_run ended the worker
    names = {f'{name}.png' for name in (*FIGURES, ALONG_TRACK)} | RUN_FILES
    for folder in ('here', 'worker'):
        assert {p.name for p in (tmp_path / folder).iterdir()} == names
    for name in names:
        here, worker = (tmp_path / folder / name for folder in ('here', 'worker'))
        assert here.read_bytes() == worker.read_bytes(), name
    assert sorted(p.name for p in tmp_path.iterdir()) == ['here', 'worker']  # no staging left


def failing(*args, **kwargs):
    raise RuntimeError('no wheel speeds today')


@pytest.mark.parametrize('where', ['here', 'worker'])
def test_an_error_in_a_figure_is_raised_and_leaves_nothing(
        lap, tmp_path, monkeypatch, where, children):
    cfg, result, summary = lap
    monkeypatch.setattr(figures, '_wheel_speeds', failing)  # before the worker forks: its too
    worker = FigureWorker() if where == 'worker' else None
    with pytest.raises(RuntimeError, match='no wheel speeds today'):
        write_run(tmp_path / 'run', result, summary, cfg.params, worker=worker)
    assert list(tmp_path.iterdir()) == []  # neither the folder nor a staging folder
    assert children() == []


def test_a_worker_that_dies_before_it_is_done_is_an_error(lap, tmp_path, children):
    cfg, result, summary = lap
    worker = FigureWorker()
    [process] = children()
    process.kill()
    with pytest.raises(RuntimeError, match='their worker ended with status -9'):
        write_run(tmp_path / 'run', result, summary, cfg.params, worker=worker)
    assert list(tmp_path.iterdir()) == []
    assert children() == []


def test_a_figure_whose_file_fails_midway_leaves_no_part_of_it(lap, tmp_path, monkeypatch):
    cfg, result, summary = lap
    real = figures.Figure.savefig

    def half_then_fail(fig, path, **kwargs):
        if 'tracking_errors_bands' in str(path):
            real(fig, path, **kwargs)
            with open(path, 'r+b') as png:
                png.truncate(100)
            raise OSError(28, 'No space left on device')
        return real(fig, path, **kwargs)

    monkeypatch.setattr(figures.Figure, 'savefig', half_then_fail)
    cols, velocity = result.columns, result.velocity()
    with pytest.raises(OSError, match='No space left'):
        figures.write_figures(cols, velocity, tmp_path, cfg.path, 0.5)
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == ['backstepping_error.png', 'path.png', 'posture_error.png',
                       'wheel_speeds.png']  # those before it whole, none of it


def env() -> dict:
    return {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}


@pytest.mark.parametrize('how', [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_omp_sim_ended_while_its_worker_runs_leaves_nothing(tmp_path, how):
    proc = subprocess.Popen(
        [sys.executable, '-m', 'omp_cli.sim', '--config', str(PAPER), '--config',
         str(EXPERIMENT), '--mode', 'components', '--duration', '600', '--out',
         str(tmp_path / 'run')], env=env(), cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    worker = None
    while worker is None:
        assert proc.poll() is None, proc.communicate()
        worker = next(iter(parent.children()), None)
    proc.send_signal(how)
    _, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}.get(how, -how), err
    assert 'Traceback' not in err
    _, alive = psutil.wait_procs([worker], timeout=WAIT)
    assert alive == []  # SIGKILL: the worker ends of the parent-death signal
    left = [p.name for p in tmp_path.iterdir()]
    # killed outright, the command leaves the folder it claimed (its claim in it), no more
    assert left == (['run'] if how == signal.SIGKILL else [])  # and no staging folder


@pytest.mark.parametrize('argv, unused', [
    (['--help'], ['matplotlib', 'omp_sim.components', 'omp_sim.ideal', 'multiprocessing']),
    (['--duration', '1', '--no-figures', '--out', 'run'],
     ['matplotlib', 'multiprocessing', 'omp_sim.components']),
])
def test_omp_sim_imports_only_what_it_uses(tmp_path, argv, unused):
    probe = ('import sys\nfrom omp_cli.sim import main\ntry:\n    main(sys.argv[1:])\n'
             'finally:\n    print(" ".join(sorted(sys.modules)))\n')
    proc = subprocess.run([sys.executable, '-c', probe, *argv], env=env(), cwd=tmp_path,
                          capture_output=True, text=True, timeout=WAIT)
    loaded = set(proc.stdout.split())
    assert 'omp_cli.sim' in loaded, proc.stderr
    assert loaded.isdisjoint(unused), loaded & set(unused)
