"""
A run folder: its summary against the paper's figures, and the files every run writes.

``summary_of`` gives summary.json's figures of merit for a trajectory (with its controlled
stops and whether the run failed), ``format_summary`` the one-screen table of them beside the
paper's, ``write_run`` the run's files (trajectory.csv,
params.yaml, summary.json, the PNG figures), for omp-sim and omp-launch alike, through
``staged``, which every command writing a folder uses. The figures need matplotlib, of the
extra [studies]: without it a run's folder gets the rest, and one warning line says the figures
were skipped (a robot-only install still runs and records).
"""

from __future__ import annotations

from contextlib import contextmanager
import json
import math
import os
from pathlib import Path
import shutil
import sys
import tempfile
from typing import Iterator

from omp_cli.api.command import CLAIM
from omp_control.config import build_path, SimConfig, write_parameters
from omp_control.registry import MissingExtra
from omp_sim.metrics import is_papers_case, PAPER, trajectory_summary
from omp_sim.trajectory import Trajectory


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
              replace: bool = False) -> None:
    """Write trajectory.csv, params.yaml, summary.json and the figures into ``out`` (staged)."""
    with staged(out, replace) as tmp:
        result.write_csv(tmp / 'trajectory.csv')
        write_parameters(tmp / 'params.yaml', params)
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
        if figures:
            try:
                from omp_cli.api.figures import write_figures  # matplotlib, only here
            except MissingExtra as missing:
                print(f'warning: figures skipped: {missing.message}', file=sys.stderr,
                      flush=True)
            else:
                write_figures(result.columns, result.velocity(), tmp, build_path(params))


def format_summary(summary: dict, cfg: SimConfig) -> str:
    """
    Return a one-screen table of our figures, beside the paper's on the paper's case.

    Only what the run supports is printed; the summary's notes say why the rest is missing.
    """
    papers = summary.get('papers_case', False)

    def row(label: str, ours: str, paper: str = '', widths=(12, 12)) -> str:
        return f'{label:34}{ours:>{widths[0]}}{paper if papers else "":>{widths[1]}}'.rstrip()

    t_c = summary['convergence_time_s']
    lines = [
        f'run: {cfg.duration:g} s simulated, control period {cfg.period * 1e3:g} ms, '
        f'plant step {cfg.dt * 1e3:g} ms',
        row('', 'ours', 'paper'),
        row('convergence time [s]', 'never' if t_c is None else f'{t_c:.3f}', '~4'),
    ]
    if summary['steady_wheel_speeds_rad_s'] is not None:
        for i, (ours, paper) in enumerate(zip(summary['steady_wheel_speeds_rad_s'],
                                              PAPER['steady_wheel_speeds_rad_s'])):
            lines.append(row(f'steady w{i + 1} [rad/s]', f'{ours:.4f}', f'{paper:.4f}'))
        for label, key in (('steady linear speed [m/s]', 'steady_linear_velocity_m_s'),
                           ('steady angular speed [rad/s]', 'steady_angular_velocity_rad_s')):
            lines.append(row(label, f'{summary[key]:.5f}', f'{PAPER[key]:.5f}'))
    err = summary['max_abs_error_after_convergence']
    if err is not None:
        band = PAPER['error_band']
        after = 'after convergence' if t_c is not None else \
            f'from {summary["after_convergence_from"].split(">= ")[-1]}'
        for axis, key, scale, unit in (('x', 'x_m', 1e3, 'mm'), ('y', 'y_m', 1e3, 'mm'),
                                       ('theta', 'theta_rad', 180 / math.pi, 'deg')):
            label = f'max |e_{axis}| {after} [{unit}]'
            if len(label) > 34:
                label = f'max |e_{axis}| after conv. [{unit}]'
            lines.append(row(label, f'{err[key] * scale:.3f}', f'({band[key] * scale:.2f})'))
    for what, unit, key, paper_key in (
            ('speed', 'm/s', 'linear_velocity_range_after_convergence_m_s',
             'linear_velocity_band_m_s'),
            ('angular speed', 'rad/s', 'angular_velocity_range_after_convergence_rad_s',
             'angular_velocity_band_rad_s')):
        span = summary.get(key)
        if span is not None:
            lo, hi = PAPER[paper_key]
            label = f'{what} from {summary["velocity_ranges_from_s"]:g} s [{unit}]'
            ours, paper = f'{span[0]:.4f}-{span[1]:.4f}', f'({lo:.4f}-{hi:.4f})'
            lines.append(row(label, ours, paper, (14, 17)))
    if summary.get('along_track_error_max_m') is not None:
        lines.append(row(f"along-track error from {summary['along_track_error_from_s']:g} s [mm]",
                         f"{summary['along_track_error_max_m'] * 1e3:.1f}"))
    if papers and err is not None:
        lines.append("(bracketed: the paper's experimental bands, camera and compass at 75 ms)")
    if not papers:
        lines.append("(not the paper's circle at its speed: nothing to set beside the paper's)")
    lines += [f'({note})' for note in summary.get('notes', [])]
    lines += format_stops(summary.get('stops', []))
    goal = summary.get('goal_reached')
    if goal:
        lines.append(f"goal reached: the end of the path, stopped at {goal['at_s']:.3f} s and at "
                     f"rest {goal['end_distance_m'] * 1e3:.1f} mm from it")
    lines += [f"silent: {s['node']} published nothing from {s['from_s']:.3f} s to "
              f"{s['to_s']:.3f} s ({s['periods']} periods)" for s in summary.get('silences', [])]
    if summary.get('failed'):
        lines.append(f"RUN FAILED: {summary['failed']}")
    return '\n'.join(lines)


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
