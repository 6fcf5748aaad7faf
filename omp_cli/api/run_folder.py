"""
A run folder: its summary against the paper's figures, and the files every run writes.

``summary_of`` gives summary.json's figures of merit for a trajectory (with its controlled
stops and whether the run failed), ``summary_rows`` the table of them beside the paper's,
``format_summary`` that table on one screen, ``write_run`` the run's files (trajectory.csv,
params.yaml, summary.json, the PNG figures), for omp-sim and omp-launch alike, through
``staged``, which every command writing a folder uses; ``FigureWorker`` draws the figures in
processes of their own (omp-sim's and omp-launch's: two, FIGURE_SHARES; a worker started
before its run, so that matplotlib is imported meanwhile, once, and forked for the second
share once the run is done; omp-launch's a fresh interpreter). The figures need matplotlib,
of the extra [studies]:
without it a run's folder gets the rest, and one warning line says the figures were skipped
(a robot-only install still runs and records).
"""

from __future__ import annotations

from contextlib import contextmanager
import json
import math
import os
from pathlib import Path
import pickle
import shutil
import signal
import sys
import tempfile
import traceback
from typing import Callable, Iterator, NamedTuple

from omp_cli.api.command import CLAIM
from omp_control.config import build_path, SimConfig, write_parameters
from omp_control.parent_death import parent_death_signal
from omp_control.registry import MissingExtra
from omp_sim.metrics import EXPERIMENT_FIGURES, is_papers_case, PAPER, trajectory_summary
from omp_sim.trajectory import Trajectory

#: The figures (omp_cli.api.figures' names) in two shares of about the same drawing time, for
#: a FigureWorker of two processes, one a core: each draws those of its share the run has. The
#: paper's camera lap's, each drawn warm (CPU [s]): tracking_errors_bands 0.24, posture_error
#: 0.10, along_track 0.05; path 0.06, backstepping_error 0.06, wheel_speeds 0.07,
#: linear_velocity 0.10, angular_velocity 0.11: 0.39 and 0.40 (bench/bench_loop.py times them)
FIGURE_SHARES = (('tracking_errors_bands', 'posture_error', 'along_track'),
                 ('path', 'backstepping_error', 'wheel_speeds', 'linear_velocity',
                  'angular_velocity'))


def summary_of(result: Trajectory, cfg: SimConfig, run: dict | None = None,
               silences: list = ()) -> dict:
    """
    Return summary.json's content.

    The figures of merit of ``result`` (omp_sim.metrics), whether ``cfg`` is the paper's case
    (only then are they set beside the paper's) and, if given, ``run`` (what was run). A graph
    run's ``silences`` (omp_ros.supervisor.Silence: nodes that published nothing for too long)
    fail it.
    """
    summary = trajectory_summary(result, cfg.params)
    summary['silences'] = [
        {'node': s.node, 'from_s': s.start, 'to_s': s.end, 'periods': s.periods}
        for s in silences]
    if silences and not summary['failed']:
        summary['failed'] = str(silences[0])
    summary['papers_case'] = is_papers_case(cfg.params)
    if run is not None:
        summary['run'] = run
    return summary


@contextmanager
def staged(out: Path, replace: bool = False) -> Iterator[Path]:
    """
    Yield a temporary sibling folder of ``out``; once the block ends well, move it into ``out``.

    An output folder so shows no half-written file, and nothing at all when the block fails.
    ``out`` is created, replaced whole (``replace``), or added to (omp-launch's folder, which
    holds the bag and the logs).
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{out.name}.', dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)  # a folder like any other the user makes, not mkdtemp's 0700
    try:
        yield tmp
        if replace and out.exists():
            for item in out.iterdir():
                if item.name == CLAIM:  # the claim stays with the run that holds it
                    continue
                if item.is_dir() and not item.is_symlink():
                    shutil.rmtree(item)
                else:
                    item.unlink()
        if not out.exists():
            os.replace(tmp, out)
            return
        for item in tmp.iterdir():
            os.replace(item, out / item.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_run(out: Path, result: Trajectory, summary: dict, params: dict, figures: bool = True,
              replace: bool = False, worker: FigureWorker | None = None) -> None:
    """
    Write trajectory.csv, params.yaml, summary.json and the figures into ``out`` (staged).

    The figures drawn by ``worker`` (while the rest is written) if given, else here.
    """
    with staged(out, replace) as tmp:
        try:
            drawn = _draw_figures(tmp, result, summary, params, worker) if figures else None
            result.write_csv(tmp / 'trajectory.csv')
            write_parameters(tmp / 'params.yaml', params)
            (tmp / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n',
                                              encoding='utf-8')
            if drawn is not None:
                drawn()
        finally:
            if worker is not None:  # before the staging folder goes: nothing writes on in it
                worker.stop()


def _draw_figures(tmp: Path, result: Trajectory, summary: dict, params: dict,
                  worker: FigureWorker | None) -> Callable[[], None]:
    """Start drawing the run's figures into ``tmp``; return what waits until they are done."""
    experiment = summary.get('experiment')  # the paper's case: Figs 13-17 filtered
    job = (result.columns, result.velocity(), tmp, params,
           experiment['lowpass_hz'] if experiment else None)
    if worker is not None:
        return worker.draw(*job)
    return lambda: _figures(*job)


def _figures(cols: dict, velocity, out_dir: Path, params: dict, lowpass: float | None,
             only: tuple[str, ...] | None = None, warn: bool = True) -> None:
    """
    Draw a run's figures (omp_cli.api.figures.write_figures), or warn without matplotlib.

    ``only``: of them only these (names), by default all; ``warn``: whether to warn (one of
    a FigureWorker's processes does).
    """
    try:
        from omp_cli.api.figures import write_figures  # matplotlib, only here
    except MissingExtra as missing:
        if warn:
            print(f'warning: figures skipped: {missing.message}', file=sys.stderr, flush=True)
    else:
        write_figures(cols, velocity, out_dir, build_path(params), lowpass, only)


class FigureWorker:
    """
    A worker process that draws a run's figures (write_run), each share of them in a process.

    ``shares``: the names each process draws (None: all of them), by default one process
    drawing all. Started before the run, so that it imports matplotlib (a third of a second)
    on the other core while the run runs, and, given the run's ``duration`` [s], makes the
    empty figures of every share then (omp_cli.api.figures.make_ahead, until the run is
    done); given the run, it forks a process for each share
    but the first, which has matplotlib and the run from it (imported once, sent once), and
    draws the first itself. They end with ``stop`` or with the command, whatever ends it
    (omp_studies.engine.worker_start; a share's process with the worker). An error in one is
    raised here (its own exception, from the worker's traceback), and so is its end before it
    is done (killed, say). ``fresh``: the worker a new interpreter (subprocess) instead of a
    fork of this process, for a command whose threads (DDS's: omp-launch) a fork must not
    copy; it imports the figures' modules itself.
    """

    def __init__(self, shares: tuple[tuple[str, ...] | None, ...] = (None,),
                 duration: float | None = None, fresh: bool = False):
        import multiprocessing  # only for figures
        from omp_studies.engine import held_signals
        ours, theirs = multiprocessing.Pipe()
        with held_signals():  # Ctrl-C meanwhile: once the worker is ours to end
            if fresh:
                process = _FreshProcess(theirs.fileno(), shares, duration)
            else:
                process = multiprocessing.Process(
                    target=_serve_figures, args=(os.getpid(), theirs, shares, duration),
                    name='omp-figures', daemon=True)
                process.start()
        theirs.close()
        self._workers = [(ours, process)]  # our end of its pipe, the process

    def draw(self, cols: dict, velocity, out_dir: Path, params: dict,
             lowpass: float | None) -> Callable[[], None]:
        """Start drawing the figures into ``out_dir``; return what waits until they are done."""
        for connection, _ in self._workers:
            try:
                connection.send((cols, velocity, out_dir, params, lowpass))
            except OSError:  # the worker is gone: waiting says so
                pass
        return self._done

    def _done(self) -> None:
        from multiprocessing.connection import wait
        for connection, process in self._workers:
            wait([connection, process.sentinel])
            try:
                error, trace = connection.recv()
            except (EOFError, OSError):  # gone without a word
                process.join()
                raise RuntimeError('the figures were not drawn: their worker ended with status '
                                   f'{process.exitcode}') from None
            if trace is not None:
                raise error from RuntimeError(f"in the figures' worker:\n{trace}")

    def stop(self) -> None:
        """End the workers at once (drawing or not) and wait until they are gone."""
        for connection, process in self._workers:
            if process.is_alive():
                process.kill()  # at once, whatever it is doing
            process.join()
            connection.close()


#: What a fresh worker (FigureWorker(fresh=True)) runs: the command's id, its end of the pipe,
#: the shares and the run's duration (JSON) follow on its command line
FRESH = 'from omp_cli.api.run_folder import serve_fresh; serve_fresh()'


class _FreshProcess:
    """
    A fresh interpreter serving the figures (FigureWorker(fresh=True)), as a Process shows it.

    Started with subprocess (fork and exec at once: nothing of the command's threads is
    copied), holding SIGINT and SIGTERM as the command's held_signals hold them until its
    worker_start; ``fd``: its end of the pipe, the one it keeps of the command's.
    """

    def __init__(self, fd: int, shares: tuple[tuple[str, ...] | None, ...],
                 duration: float | None):
        import subprocess
        self._popen = subprocess.Popen(
            [sys.executable, '-c', FRESH, str(os.getpid()), str(fd), json.dumps(shares),
             json.dumps(duration)],
            pass_fds=(fd,), stdin=subprocess.DEVNULL)
        self.sentinel = os.pidfd_open(self._popen.pid)  # readable once the process has ended

    @property
    def exitcode(self) -> int | None:
        """Return the exit status (-N: ended by signal N), None while it runs."""
        return self._popen.returncode

    def is_alive(self) -> bool:
        return self._popen.poll() is None

    def kill(self) -> None:
        self._popen.kill()

    def join(self) -> None:
        """Wait until the process has ended (its sentinel closed)."""
        self._popen.wait()
        if self.sentinel is not None:
            os.close(self.sentinel)
            self.sentinel = None


def serve_fresh() -> None:
    """In a fresh worker: serve as a forked one does, its arguments from the command line."""
    from multiprocessing.connection import Connection
    parent, fd, shares = int(sys.argv[1]), int(sys.argv[2]), json.loads(sys.argv[3])
    _serve_figures(parent, Connection(fd),
                   tuple(None if share is None else tuple(share) for share in shares),
                   json.loads(sys.argv[4]))


def _serve_figures(parent: int, connection, shares: tuple[tuple[str, ...] | None, ...],
                   duration: float | None) -> None:
    """
    In the worker: import the figures' module, then draw the one run's they are sent.

    Meanwhile, for a run of ``duration`` [s], the empty figures of every share made ahead.
    """
    from omp_studies.engine import worker_start
    worker_start(parent)
    try:
        from omp_cli.api import figures  # matplotlib, while the run runs
        if duration is not None:  # the figures of the shares forked later too
            names = [n for share in shares for n in (share or (*figures.FIGURES,
                                                               figures.ALONG_TRACK))]
            figures.make_ahead(names, duration, until=connection.poll)
    except Exception:  # noqa: B902  (drawing raises it again, to the command)
        pass
    try:
        job = connection.recv()
    except EOFError:  # the command went on without figures
        return
    try:
        _draw_shares(job, shares)
    except Exception as error:  # noqa: B902  (all of it goes to the command)
        connection.send(_outcome(error, traceback.format_exc()))
    else:
        connection.send((None, None))


def _outcome(error: BaseException, trace: str) -> tuple[BaseException, str]:
    """Return (error, trace) to send on: ``error`` itself if it pickles, else its words."""
    try:
        pickle.dumps(error)
    except Exception:  # noqa: B902  (an exception that does not pickle: its words)
        return RuntimeError(f'{type(error).__name__}: {error}'), trace
    return error, trace


def _draw_shares(job: tuple, shares: tuple[tuple[str, ...] | None, ...]) -> None:
    """
    Draw ``job``'s figures: the first share here, each other in a process forked for it.

    The first error raised (here, or sent by a share's process) is raised, and a share's
    process gone without a word is a RuntimeError; none is left running.
    """
    forked = [_fork_share(job, share) for share in shares[1:]]
    try:
        _figures(*job, shares[0], True)
    except BaseException:  # noqa: B902  (raised again, the shares' processes ended first)
        for pid, _ in forked:
            os.kill(pid, signal.SIGKILL)
        raise
    finally:
        outcomes = [_reaped(pid, reader) for pid, reader in forked]
    for error, trace in outcomes:
        if trace is not None:
            raise error from RuntimeError(f"in a share's process:\n{trace}")


def _fork_share(job: tuple, share: tuple[str, ...] | None) -> tuple[int, int]:
    """Fork a process drawing ``share`` of ``job``'s figures; return its id and our pipe end."""
    reader, writer = os.pipe()
    worker = os.getpid()
    pid = os.fork()
    if pid:
        os.close(writer)
        return pid, reader
    os.close(reader)  # in the share's process: it ends with the worker, and never returns
    try:
        parent_death_signal(signal.SIGKILL)
        if os.getppid() != worker:  # the worker was gone before the signal was set
            os._exit(1)
        _figures(*job, share, False)
        outcome = (None, None)
    except BaseException as error:  # noqa: B902  (all of it goes to the worker)
        outcome = _outcome(error, traceback.format_exc())
    with os.fdopen(writer, 'wb') as pipe:
        pickle.dump(outcome, pipe)
    os._exit(0)


def _reaped(pid: int, reader: int) -> tuple:
    """Return the (error, trace) a share's process sent, once it has ended."""
    with os.fdopen(reader, 'rb') as pipe:
        sent = pipe.read()
    _, status = os.waitpid(pid, 0)
    if sent:
        return pickle.loads(sent)
    code = os.waitstatus_to_exitcode(status)
    return RuntimeError("the figures were not drawn: a share's process ended with status "
                        f'{code}'), 'no traceback: it ended without a word'


class Row(NamedTuple):
    """One figure of the summary table: our numbers beside the paper's, formatted."""

    label: str
    ours: tuple[str, ...]
    paper: tuple[str, ...] = ()  # none: the paper has no such figure
    kind: str = 'value'  # 'value', 'approx' (the paper's is rough), 'band', 'range' (two each)


#: How a row of each kind shows its numbers, (ours, the paper's), on the terminal and in
#: Markdown (omp-report).
STYLES = {
    'text': {'value': ('{}', '{}'), 'approx': ('{}', '~{}'), 'band': ('{}', '({})'),
             'range': ('{}-{}', '({}-{})')},
    'markdown': {'value': ('{}', '{}'), 'approx': ('{}', 'about {}'),
                 'band': ('{}', 'within ±{}'), 'range': ('{} to {}', '{} to {}')},
}


def cells(row: Row, style: str) -> tuple[str, str]:
    """Return (ours, the paper's) of ``row`` as shown in ``style`` (STYLES)."""
    ours, paper = STYLES[style][row.kind]
    return ours.format(*row.ours), paper.format(*row.paper) if row.paper else ''


def summary_rows(summary: dict, rms: bool = False) -> list[Row]:
    """
    Return the rows of the summary table, ours beside the paper's (summary.json's figures).

    Only what the run supports; with ``rms`` the RMS errors after convergence too. A summary
    without the keys that say where the windows start (one omp-report reads) gets plain
    labels.
    """
    t_c = summary['convergence_time_s']
    rows = [Row('convergence time [s]', ('never' if t_c is None else f'{t_c:.3f}',), ('4',),
                'approx')]
    if summary['steady_wheel_speeds_rad_s'] is not None:
        for i, (ours, paper) in enumerate(zip(summary['steady_wheel_speeds_rad_s'],
                                              PAPER['steady_wheel_speeds_rad_s'])):
            rows.append(Row(f'steady w{i + 1} [rad/s]', (f'{ours:.4f}',), (f'{paper:.4f}',)))
        for label, key in (('steady linear speed [m/s]', 'steady_linear_velocity_m_s'),
                           ('steady angular speed [rad/s]', 'steady_angular_velocity_rad_s')):
            rows.append(Row(label, (f'{summary[key]:.5f}',), (f'{PAPER[key]:.5f}',)))
    err = summary['max_abs_error_after_convergence']
    if err is not None:
        band = PAPER['error_band']
        since = summary.get('after_convergence_from')
        after = (f'from {since.split(">= ")[-1]}' if t_c is None and isinstance(since, str)
                 and '>= ' in since else 'after convergence')
        axes = (('x', 'x_m', 1e3, 'mm'), ('y', 'y_m', 1e3, 'mm'),
                ('theta', 'theta_rad', 180 / math.pi, 'deg'))  # shown in [mm], [mm], [deg]
        for axis, key, scale, unit in axes:
            label = f'max |e_{axis}| {after} [{unit}]'
            if len(label) > 34:
                label = f'max |e_{axis}| after conv. [{unit}]'
            rows.append(Row(label, (f'{err[key] * scale:.3f}',), (f'{band[key] * scale:.2f}',),
                            'band'))
        if rms and summary.get('rms_error_after_convergence') is not None:
            rms_err = summary['rms_error_after_convergence']
            rows += [Row(f'RMS |e_{axis}| {after} [{unit}]', (f'{rms_err[key] * scale:.3f}',))
                     for axis, key, scale, unit in axes]
    for what, unit, key, paper_key in (
            ('speed', 'm/s', 'linear_velocity_range_after_convergence_m_s',
             'linear_velocity_band_m_s'),
            ('angular speed', 'rad/s', 'angular_velocity_range_after_convergence_rad_s',
             'angular_velocity_band_rad_s')):
        span = summary.get(key)
        if span is not None:
            start = summary.get('velocity_ranges_from_s')
            label = (f'{what} from {start:g} s [{unit}]' if isinstance(start, (int, float))
                     else f'{what} range [{unit}]')
            rows.append(Row(label, tuple(f'{v:.4f}' for v in span),
                            tuple(f'{v:.4f}' for v in PAPER[paper_key]), 'range'))
    if summary.get('along_track_error_max_m') is not None:
        rows.append(Row(f"along-track error from {summary['along_track_error_from_s']:g} s [mm]",
                        (f"{summary['along_track_error_max_m'] * 1e3:.1f}",)))
    return rows


def format_summary(summary: dict, cfg: SimConfig) -> str:
    """
    Return a one-screen table of our figures, beside the paper's on the paper's case.

    Only what the run supports is printed; the summary's notes say why the rest is missing.
    """
    papers = summary.get('papers_case', False)

    def row(label: str, ours: str, paper: str = '', wide: bool = False) -> str:
        widths = (14, 17) if wide else (12, 12)  # a range: wider columns
        return f'{label:34}{ours:>{widths[0]}}{paper if papers else "":>{widths[1]}}'.rstrip()

    lines = [
        f'run: {cfg.duration:g} s simulated, control period {cfg.period * 1e3:g} ms, '
        f'plant step {cfg.dt * 1e3:g} ms',
        row('', 'ours', 'paper'),
        *(row(r.label, *cells(r, 'text'), r.kind == 'range') for r in summary_rows(summary)),
    ]
    if papers and summary['max_abs_error_after_convergence'] is not None:
        lines.append("(bracketed: the paper's experimental bands, camera and compass at 75 ms)")
    if not papers:
        lines.append("(not the paper's circle at its speed: nothing to set beside the paper's)")
    lines += [f'({note})' for note in summary.get('notes', [])]
    lines += format_experiment(summary.get('experiment'))
    lines += format_outcome(summary)
    return '\n'.join(lines)


#: How each of the paper's experimental figures shows: its label, unit and scale
EXPERIMENT_ROWS = dict(zip(EXPERIMENT_FIGURES, (
    ('largest abs e_x (Fig 13)', 'mm', 1e3), ('largest abs e_y (Fig 14)', 'mm', 1e3),
    ('largest abs e_theta (Fig 15)', 'deg', 180.0 / math.pi),
    ('speed range (Fig 16)', 'mm/s', 1e3), ('angular speed range (Fig 17)', 'rad/s', 1.0))))


def format_experiment(experiment: dict | None) -> list[str]:
    """Return the experiment's five figures, raw and filtered, with their ratios, a line each."""
    if not experiment:
        return []
    lines = [f"the experiment's figures from {experiment['from_s']:g} s, raw and low-pass "
             f"filtered at {experiment['lowpass_hz']:g} Hz (the ratio to the paper's):"]
    for name, (label, unit, scale) in EXPERIMENT_ROWS.items():
        f, what = experiment['figures'][name], f'{label} [{unit}]'
        lines.append(f"  {what:38}{f['raw'] * scale:9.3g}{f['filtered'] * scale:9.3g}   "
                     f"({f['ratio']['raw']:.2f}, {f['ratio']['filtered']:.2f})")
    return lines


def format_outcome(summary: dict) -> list[str]:
    """Return how a run ended, a line each: its stops, the goal, silences, why it failed."""
    lines = format_stops(summary.get('stops', []))
    goal = summary.get('goal_reached')
    if goal:
        lines.append(f"goal reached: the end of the path, stopped at {goal['at_s']:.3f} s and at "
                     f"rest {goal['end_distance_m'] * 1e3:.1f} mm from it")
    lines += [f"silent: {s['node']} published nothing from {s['from_s']:.3f} s to "
              f"{s['to_s']:.3f} s ({s['periods']} periods)" for s in summary.get('silences', [])]
    if summary.get('failed'):
        lines.append(f"RUN FAILED: {summary['failed']}")
    return lines


def format_stops(stops: list[dict], shown: int = 5) -> list[str]:
    """Return a line for each of the first ``shown`` controlled stops, and how many more."""
    lines = []
    for stop in stops[:shown]:
        rest = ('never at rest' if stop['rest_s'] is None else
                f"at rest {stop['rest_s']:.3f} s and {stop['distance_m'] * 1e3:.1f} mm on")
        again = ('never drove again' if stop['resumed_s'] is None else
                 f"drove again at {stop['resumed_s']:.3f} s")
        lines.append(f"controlled stop at {stop['at_s']:.3f} s from {stop['speed_m_s']:.4f} m/s:"
                     f' {rest}; {again}')
    if len(stops) > shown:
        lines.append(f'... and {len(stops) - shown} more controlled stops')
    return lines
