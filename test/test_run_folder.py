"""
A run folder's figures: every one written, the same drawn by omp-sim's workers as here, whole.

omp-sim draws the figures in two processes, each its share (FIGURE_SHARES): a worker
(omp_cli.api.run_folder.FigureWorker) started before the run, forked for the second share
once the run is done; what they draw is the same, byte for byte, as write_run draws in the
process itself. An error in drawing a figure, or a worker's or a share's process's death, is
raised by the command, with no run folder, no staging folder and no half-written file left,
and no worker; omp-sim ended by a signal while its workers run leaves neither.
The command's start-up imports only what it uses.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from helpers import camera_run, EXPERIMENT, PAPER, REPO
from matplotlib.backends.backend_agg import FigureCanvasAgg
from omp_cli.api import figures
from omp_cli.api.figures import ALONG_TRACK, FIGURES
from omp_cli.api.run_folder import FIGURE_SHARES, FigureWorker, summary_of, write_run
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


@pytest.fixture(scope='module')
def drawn_here(lap, tmp_path_factory):
    """Return the lap's run folder as write_run draws it in this process (no staging left)."""
    cfg, result, summary = lap
    root = tmp_path_factory.mktemp('here')
    write_run(root / 'here', result, summary, cfg.params)
    assert [p.name for p in root.iterdir()] == ['here']  # no staging left
    return root / 'here'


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


def test_omp_sims_two_shares_of_the_figures_are_every_figure_once():
    drawn = [name for share in FIGURE_SHARES for name in share]
    assert sorted(drawn) == sorted((*FIGURES, ALONG_TRACK))
    assert len(FIGURE_SHARES) == 2  # a process each, one a core


@pytest.mark.parametrize('ahead, fresh', [(False, False), (True, False), (True, True)],
                         ids=['forked', 'forked, figures made ahead', 'fresh, figures made ahead'])
@pytest.mark.parametrize('shares', [(None,), FIGURE_SHARES])
def test_the_worker_draws_every_figure_the_same_as_the_process_itself(
        lap, drawn_here, tmp_path, children, shares, ahead, fresh):
    cfg, result, summary = lap
    worker = FigureWorker(shares, cfg.duration if ahead else None, fresh=fresh)
    write_run(tmp_path / 'worker', result, summary, cfg.params, worker=worker)
    assert children() == []  # write_run ended the worker
    names = {f'{name}.png' for name in (*FIGURES, ALONG_TRACK)} | RUN_FILES
    for folder in (drawn_here, tmp_path / 'worker'):
        assert {p.name for p in folder.iterdir()} == names
    for name in names:
        here, worker = (folder / name for folder in (drawn_here, tmp_path / 'worker'))
        assert here.read_bytes() == worker.read_bytes(), name
    assert sorted(p.name for p in tmp_path.iterdir()) == ['worker']  # no staging left


def failing(*args, **kwargs):
    raise RuntimeError('no wheel speeds today')


@pytest.mark.parametrize('where', ['here', 'worker', 'two workers'])
def test_an_error_in_a_figure_is_raised_and_leaves_nothing(
        lap, tmp_path, monkeypatch, where, children):
    cfg, result, summary = lap
    monkeypatch.setattr(figures, '_wheel_speeds', failing)  # before the worker forks: its too
    worker = {'worker': (None,), 'two workers': FIGURE_SHARES}.get(where)
    worker = None if worker is None else FigureWorker(worker)
    with pytest.raises(RuntimeError, match='no wheel speeds today'):
        write_run(tmp_path / 'run', result, summary, cfg.params, worker=worker)
    assert list(tmp_path.iterdir()) == []  # neither the folder nor a staging folder
    assert children() == []


@pytest.mark.parametrize('fresh', [False, True])
@pytest.mark.parametrize('shares', [(None,), FIGURE_SHARES])
def test_a_worker_that_dies_before_it_is_done_is_an_error(lap, tmp_path, children, shares,
                                                          fresh):
    cfg, result, summary = lap
    worker = FigureWorker(shares, fresh=fresh)
    processes = children()
    assert len(processes) == 1  # one worker, whatever the shares: forked for them once drawing
    processes[-1].kill()
    with pytest.raises(RuntimeError, match='their worker ended with status -9'):
        write_run(tmp_path / 'run', result, summary, cfg.params, worker=worker)
    assert list(tmp_path.iterdir()) == []
    assert children() == []


@pytest.mark.parametrize('duration', [12.0, 5.0], ids=['steady panels', 'too short for them'])
def test_figures_made_ahead_are_taken_and_drawn_byte_for_byte_as_new_ones(
        tmp_path, duration, monkeypatch):
    """Made for the run's duration, each is its drawing's; made for another, none is taken."""
    cfg, result = camera_run(**{'simulation.duration': duration})
    summary = summary_of(result, cfg)
    names = (*FIGURES, ALONG_TRACK)
    write_run(tmp_path / 'new', result, summary, cfg.params)
    made = {}
    monkeypatch.setattr(figures, '_AHEAD', made)
    figures.make_ahead(names, 12.0)
    assert len(made) == len(names)
    write_run(tmp_path / 'ahead', result, summary, cfg.params)
    assert len(made) == (0 if duration == 12.0 else 3)  # Figs 13-17's steady panels left
    for name in names:
        new, ahead = (tmp_path / folder / f'{name}.png' for folder in ('new', 'ahead'))
        assert new.read_bytes() == ahead.read_bytes(), name


def test_making_figures_ahead_stops_once_the_run_is_done(monkeypatch):
    made, asked = {}, []
    monkeypatch.setattr(figures, '_AHEAD', made)
    figures.make_ahead(FIGURES, 12.0, until=lambda: asked.append(1) or len(asked) > 2)
    assert len(made) == 2


@pytest.mark.parametrize('shares', [(None,), FIGURE_SHARES])
def test_an_error_in_a_fresh_workers_figure_is_raised_with_its_message(
        lap, tmp_path, children, shares):
    """A fresh worker imports the figures itself: the error comes of what it is sent."""
    cfg, result, summary = lap
    cols = {name: values for name, values in result.columns.items() if name != 'w2'}
    worker = FigureWorker(shares, fresh=True)
    try:
        with pytest.raises(KeyError, match='w2'):
            worker.draw(cols, result.velocity(), tmp_path, cfg.params, None)()
    finally:
        worker.stop()
    assert children() == []
    assert [p.name for p in tmp_path.iterdir() if p.suffix != '.png'] == []  # no part left


def killed(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.parametrize('fails, match', [
    (failing, 'no wheel speeds today'),
    (killed, "a share's process ended with status -9")])
def test_a_share_drawn_by_a_process_of_its_own_raises_its_error_or_its_end(
        lap, tmp_path, monkeypatch, children, fails, match):
    cfg, result, summary = lap
    assert 'wheel_speeds' in FIGURE_SHARES[1]  # the second share: a process forked for it
    monkeypatch.setattr(figures, '_wheel_speeds', fails)
    with pytest.raises(RuntimeError, match=match):
        write_run(tmp_path / 'run', result, summary, cfg.params,
                  worker=FigureWorker(FIGURE_SHARES))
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


def test_each_title_is_where_matplotlibs_own_placement_puts_it(lap, tmp_path, monkeypatch):
    cfg, result, summary = lap
    drawn, real = [], figures._save

    def keep(fig, out_dir, name):
        drawn.append(fig)
        return real(fig, out_dir, name)

    monkeypatch.setattr(figures, '_save', keep)
    figures.write_figures(result.columns, result.velocity(), tmp_path, cfg.path, 0.5)
    titled = [ax for fig in drawn for ax in fig.axes if ax.get_title()]
    assert len(titled) == 15  # the split panels' too: 12 s reach the steady ones
    assert [ax.get_title() for ax in titled if ax._autotitlepos] == []  # none measured
    for fig in drawn:
        renderer = FigureCanvasAgg(fig).get_renderer()
        fig.draw(renderer)
        for ax in fig.axes:
            fixed = ax.title.get_position()
            ax._autotitlepos = True  # matplotlib's placement, which measures the tick labels
            ax._update_title_position(renderer)
            assert ax.title.get_position() == fixed, ax.get_title()


def env() -> dict:
    return {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}


EARLY_SIGTERM = """
import os, signal, sys
from omp_cli.api.command import command
from omp_cli.api.run_folder import FigureWorker
from omp_studies import engine
start = engine.worker_start
def early(parent):  # SIGTERM to the worker before it has its own handlers: the command's
    os.kill(os.getpid(), signal.SIGTERM)
    start(parent)
engine.worker_start = early
def body():
    worker = FigureWorker()
    for _, process in worker._workers:
        process.join()
        print(process.exitcode)
    return 0
sys.exit(command('early', body))
"""


def test_a_worker_signalled_before_it_has_its_own_handlers_dies_of_it_quietly(tmp_path):
    """The worker holds SIGTERM from its fork to worker_start: not the command's handler."""
    proc = subprocess.run([sys.executable, '-c', EARLY_SIGTERM], env=env(), cwd=tmp_path,
                          capture_output=True, text=True, timeout=WAIT)
    assert (proc.returncode, proc.stdout) == (0, f'{-signal.SIGTERM}\n'), proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr


FRESH_HELD = """
import time
from omp_cli.api.run_folder import FigureWorker
worker = FigureWorker(fresh=True)
print(worker._workers[0][1]._popen.pid, flush=True)
time.sleep(600)
"""


def test_a_fresh_worker_ends_with_its_command_killed(tmp_path):
    """SIGKILL of the command: its fresh worker (not a fork of it) ends too."""
    proc = subprocess.Popen([sys.executable, '-c', FRESH_HELD], env=env(), cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        worker = psutil.Process(int(proc.stdout.readline()))
        assert worker.ppid() == proc.pid
        proc.kill()
        proc.wait(timeout=WAIT)
        _, alive = psutil.wait_procs([worker], timeout=WAIT)
        assert alive == []
    finally:
        proc.kill()
        proc.communicate()


@pytest.mark.parametrize('how', [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_omp_sim_ended_while_its_worker_runs_leaves_nothing(tmp_path, how):
    proc = subprocess.Popen(
        [sys.executable, '-m', 'omp_cli.sim', '--config', str(PAPER), '--config',
         str(EXPERIMENT), '--mode', 'components', '--duration', '600', '--out',
         str(tmp_path / 'run')], env=env(), cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    workers = []
    while len(workers) < 2:  # the figures' worker, and the noise's once the loop runs
        assert proc.poll() is None, proc.communicate()
        workers = parent.children()
    proc.send_signal(how)
    _, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}.get(how, -how), err
    assert 'Traceback' not in err
    _, alive = psutil.wait_procs(workers, timeout=WAIT)
    assert alive == []  # SIGKILL: the workers end of the parent-death signal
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
