"""
``omp-report RUN_DIR``: RUN_DIR/report.md, our figures and numbers beside the paper's.

RUN_DIR is a folder written by omp-sim or omp-launch (summary.json, the figures). The report
says what was run and how it ended (failed and why, interrupted, the goal reached, its
controlled stops and silent nodes, as omp-sim and omp-launch print them), then has the table
omp-sim prints (omp_cli.api.run_folder.summary_rows: convergence time, steady wheel speeds and
velocities, errors after convergence against the paper's experimental error bands, the
velocity ranges against its bands), with the RMS errors; on the paper's camera lap, the five
figures of its experiment (Figs 13-17) raw and low-pass filtered as the paper's were, each
as a ratio to the paper's (summary.json's ``experiment``, or with ``--lowpass HZ`` computed
anew from the run's data at that cut-off); a graph run's timeline (each node's spawn, ready,
stop and exit); followed by every figure the run has.
"""

from __future__ import annotations

import json
from pathlib import Path
import sys

from omp_cli.api.command import command, Parser
from omp_cli.api.figures import ALONG_TRACK, FIGURES
from omp_cli.api.recorded_run import add_lowpass, checked_lowpass, load_run, resolve
from omp_cli.api.run_folder import cells, EXPERIMENT_ROWS, format_outcome, summary_rows
from omp_control.config import load_config
from omp_control.errors import ConfigError
from omp_sim.metrics import experiment_comparison, EXPERIMENT_FIGURES, LATE_FROM


def report(summary: dict, figures: list[str]) -> str:
    """Return the report's Markdown."""
    run = summary.get('run') if isinstance(summary.get('run'), dict) else {}
    rows = [(r.label.replace('|', '\\|'), *cells(r, 'markdown'))
            for r in summary_rows(summary, rms=True)]
    papers = summary.get('papers_case', True) is not False  # summaries before the key: the paper's
    if papers:
        compared = ("The paper's error and velocity bands are those of its experiment (camera and "
                    'compass at 75 ms); its convergence time and steady values are those of its '
                    'simulation.')
        table = ['| | ours | paper |', '|---|---|---|',
                 *[f'| {a} | {b} | {c} |' for a, b, c in rows]]
    else:
        compared = "This is not the paper's circle at its speed: nothing is set beside it."
        table = ['| | ours |', '|---|---|', *[f'| {a} | {b} |' for a, b, _ in rows]]
    outcome = format_outcome(summary)
    lines = [
        '# Run report',
        '',
        f'Run: {describe_run(run)}.' if run else '',
        '',
        *(['## Outcome', '', *[f'- {line}' for line in outcome], ''] if outcome else []),
        'Errors after convergence are taken from: '
        f'{summary.get("after_convergence_from", "convergence_time")}. ' + compared,
        *[f'Note: {note}.' for note in summary.get('notes', []) if isinstance(note, str)],
        '',
        *table,
        '',
        *experiment_table(summary.get('experiment')),
        *timeline_table(run.get('timeline')),
        '## Figures',
        '',
        *[f'![{name}]({name}.png)\n' for name in figures],
    ]
    return '\n'.join(lines)


def experiment_table(experiment: dict | None) -> list[str]:
    """Return the lines of the experiment's figures raw and filtered beside the paper's."""
    if not experiment:
        return []
    cutoff = experiment['lowpass_hz']
    lines = [
        "## The experiment's figures", '',
        f"From {experiment['from_s']:g} s, as the paper's experiment plots them: raw, and "
        f'low-pass filtered at {cutoff:g} Hz (zero phase) as the paper\'s "data filtered by '
        'low pass filter"; each with its ratio to the paper\'s.', '',
        '| | raw | filtered | paper | ratio raw | ratio filtered |', '|---|---|---|---|---|---|']
    for name, (label, unit, scale) in EXPERIMENT_ROWS.items():
        f = experiment['figures'][name]
        lines.append(f"| {label} [{unit}] | {f['raw'] * scale:.3g} | {f['filtered'] * scale:.3g}"
                     f" | {f['paper'] * scale:.3g} | {f['ratio']['raw']:.2f}"
                     f" | {f['ratio']['filtered']:.2f} |")
    return [*lines, '']


def timeline_table(timeline) -> list[str]:
    """
    Return a graph run's timeline as a table: a row a node, a column an event [s of wall time].

    The events in the order they first came; none (a run of no graph, an older summary's):
    no table.
    """
    if not (isinstance(timeline, dict) and timeline and all(
            isinstance(events, dict) and all(map(_is_number, events.values()))
            for events in timeline.values())):
        return []
    first: dict[str, float] = {}
    for events in timeline.values():
        for event, at in events.items():
            first[event] = min(at, first.get(event, at))
    columns = sorted(first, key=first.get)
    lines = ["## The graph's timeline", '',
             "Seconds of wall time from the command's start (omp-launch --timeline).", '',
             '| | ' + ' | '.join(c.replace('_', ' ') for c in columns) + ' |',
             '|---|' + '---|' * len(columns)]
    for node, events in timeline.items():
        cells = (f'{events[c]:.3f}' if c in events else '' for c in columns)
        lines.append(f'| {node} | ' + ' | '.join(cells) + ' |')
    return [*lines, '']


def describe_run(run: dict) -> str:
    """
    Return what was run in words: 'config a.yaml, b.yaml; mode lockstep; duration 148.4 s'.

    The timeline is a table of its own (timeline_table).
    """
    parts = []
    for key, value in run.items():
        if isinstance(value, dict):
            continue
        unit = ' s' if key.endswith('_s') else ''
        name = (key[:-2] if unit else key).replace('_', ' ')
        if isinstance(value, list):
            value = ', '.join(Path(str(v)).name for v in value)
        elif isinstance(value, float):
            value = f'{value:.4g}'
        parts.append(f'{name} {value}{unit}')
    return '; '.join(parts)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_numbers(value, n: int) -> bool:
    return isinstance(value, list) and len(value) == n and all(map(_is_number, value))


def _is_per_axis(value) -> bool:
    axes = ('x_m', 'y_m', 'theta_rad')
    return isinstance(value, dict) and all(_is_number(value.get(k)) for k in axes)


#: What a summary.json of omp-sim or omp-launch holds, key by key (None where a run has no value).
SUMMARY = {
    'convergence_time_s': lambda v: v is None or _is_number(v),
    'steady_wheel_speeds_rad_s': lambda v: v is None or _is_numbers(v, 3),
    'steady_linear_velocity_m_s': lambda v: v is None or _is_number(v),
    'steady_angular_velocity_rad_s': lambda v: v is None or _is_number(v),
    'max_abs_error_after_convergence': lambda v: v is None or _is_per_axis(v),
    'rms_error_after_convergence': lambda v: v is None or _is_per_axis(v),
    'linear_velocity_range_after_convergence_m_s': lambda v: v is None or _is_numbers(v, 2),
    'angular_velocity_range_after_convergence_rad_s': lambda v: v is None or _is_numbers(v, 2),
}


def _is_stop(value, *more: str) -> bool:
    return (isinstance(value, dict) and all(_is_number(value.get(k))
                                            for k in ('at_s', 'speed_m_s', *more))
            and all(value.get(k) is None or _is_number(value.get(k))
                    for k in ('rest_s', 'distance_m', 'resumed_s'))
            and (value.get('rest_s') is None) == (value.get('distance_m') is None))


def _is_experiment(value) -> bool:
    if value is None:
        return True
    if not (isinstance(value, dict) and _is_number(value.get('from_s'))
            and _is_number(value.get('lowpass_hz')) and isinstance(value.get('figures'), dict)):
        return False
    figures = value['figures']
    return all(
        isinstance(figures.get(name), dict)
        and all(_is_number(figures[name].get(k)) for k in ('raw', 'filtered', 'paper'))
        and isinstance(figures[name].get('ratio'), dict)
        and all(_is_number(figures[name]['ratio'].get(k)) for k in ('raw', 'filtered'))
        for name in EXPERIMENT_FIGURES)


def _is_silence(value) -> bool:
    return (isinstance(value, dict) and isinstance(value.get('node'), str)
            and all(_is_number(value.get(k)) for k in ('from_s', 'to_s', 'periods')))


#: What a summary may hold besides: how the run ended (absent in older summaries).
OUTCOME = {
    'failed': lambda v: v is None or isinstance(v, str),
    'stops': lambda v: isinstance(v, list) and all(map(_is_stop, v)),
    'goal_reached': lambda v: v is None or (_is_stop(v, 'end_distance_m')
                                            and _is_number(v.get('rest_s'))),
    'silences': lambda v: isinstance(v, list) and all(map(_is_silence, v)),
    'experiment': _is_experiment,
}


def read_summary(path: Path) -> dict:
    """Return the summary.json at ``path``, or a ConfigError saying what it lacks."""
    try:
        summary = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        reason = getattr(err, 'strerror', None) or err
        raise ConfigError('RUN_DIR', f'cannot read {path}: {reason}') from None
    if not isinstance(summary, dict):
        raise ConfigError('RUN_DIR', f'{path} is not a summary of omp-sim or omp-launch')
    for key, valid in SUMMARY.items():
        if key not in summary or not valid(summary[key]):
            raise ConfigError('RUN_DIR', f'{path}: {key} is missing or not what a run writes')
    for key, valid in OUTCOME.items():
        if key in summary and not valid(summary[key]):
            raise ConfigError('RUN_DIR', f'{path}: {key} is not what a run writes')
    return summary


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-report', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        'run_dir', metavar='RUN_DIR', help='folder written by omp-sim or omp-launch')
    add_lowpass(parser, "the experiment's figures, from the run's data,")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-report', lambda: write_report(Path(args.run_dir), args.lowpass))


def write_report(run_dir: Path, lowpass: float | None = None) -> int:
    summary = read_summary(run_dir / 'summary.json')
    if lowpass is not None:
        data, folder = resolve(run_dir, 'RUN_DIR')
        result = load_run(data, load_config([folder / 'params.yaml']), 'omp-report', 'RUN_DIR')
        summary['experiment'] = experiment_comparison(result, checked_lowpass(lowpass, result))
        if summary['experiment'] is None:
            raise ConfigError('--lowpass', 'the run has no measured errors to filter (the '
                                           f"camera's, from the master) after {LATE_FROM:g} s")
    figures = [name for name in (*FIGURES, ALONG_TRACK) if (run_dir / f'{name}.png').is_file()]
    (run_dir / 'report.md').write_text(report(summary, figures) + '\n', encoding='utf-8')
    print(run_dir / 'report.md')
    return 0


if __name__ == '__main__':
    sys.exit(main())
