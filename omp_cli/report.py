"""
``omp-report RUN_DIR``: RUN_DIR/report.md, our figures and numbers beside the paper's.

RUN_DIR is a folder written by omp-sim or omp-launch (summary.json, the figures). The report
has a table of convergence time, steady wheel speeds and velocities, errors after convergence
against the paper's experimental error bands, and the velocity ranges against its bands,
followed by the figures.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import sys

from omp_cli.api.command import command, Parser
from omp_cli.api.figures import FIGURES
from omp_control.errors import ConfigError
from omp_sim.metrics import PAPER


def _num(value, fmt: str) -> str:
    return 'never' if value is None else format(value, fmt)


def report(summary: dict, figures: list[str]) -> str:
    """Return the report's Markdown."""
    run = summary.get('run') if isinstance(summary.get('run'), dict) else {}
    err, rms = (
        summary.get('max_abs_error_after_convergence'), summary.get('rms_error_after_convergence'))
    band = PAPER['error_band']
    rows = [
        (
            'convergence time (1 mm / 1 deg band) [s]', _num(summary['convergence_time_s'], '.3f'),
            'about 4'),
    ]
    if summary['steady_wheel_speeds_rad_s'] is not None:
        for i, (ours, paper) in enumerate(
                zip(summary['steady_wheel_speeds_rad_s'], PAPER['steady_wheel_speeds_rad_s'])):
            rows.append((f'steady w{i + 1} [rad/s]', f'{ours:.4f}', f'{paper:.4f}'))
        for label, key in (('steady linear speed [m/s]', 'steady_linear_velocity_m_s'),
                           ('steady angular speed [rad/s]', 'steady_angular_velocity_rad_s')):
            rows.append((label, f'{summary[key]:.5f}', f'{PAPER[key]:.4f}'))
    if err is not None:
        for key, unit, scale in (
                ('x_m', 'mm', 1e3), ('y_m', 'mm', 1e3), ('theta_rad', 'deg', 180 / math.pi)):
            axis = key.split('_')[0]
            rows.append(
                (
                    f'max / RMS \\|e_{axis}\\| after convergence [{unit}]',
                    f'{err[key] * scale:.3f} / {rms[key] * scale:.3f}',
                    f'within ±{band[key] * scale:.2f}')
            )
    for key, paper_key, unit in (
        ('linear_velocity_range_after_convergence_m_s', 'linear_velocity_band_m_s', 'm/s'),
        ('angular_velocity_range_after_convergence_rad_s', 'angular_velocity_band_rad_s', 'rad/s')
    ):
        span = summary.get(key)
        if span is not None:
            lo, hi = PAPER[paper_key]
            rows.append((f"{'speed' if unit == 'm/s' else 'angular speed'} range [{unit}]",
                         f'{span[0]:.4f} to {span[1]:.4f}', f'{lo:.4f} to {hi:.4f}'))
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
    lines = [
        '# Run report',
        '',
        f'Run: {json.dumps(run)}' if run else '',
        '',
        'Errors after convergence are taken from: '
        f'{summary.get("after_convergence_from", "convergence_time")}. ' + compared,
        *[f'Note: {note}.' for note in summary.get('notes', []) if isinstance(note, str)],
        '',
        *table,
        '',
        '## Figures',
        '',
        *[f'![{name}]({name}.png)\n' for name in figures],
    ]
    return '\n'.join(lines)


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
    return summary


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-report', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        'run_dir', metavar='RUN_DIR', help='folder written by omp-sim or omp-launch')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-report', lambda: write_report(Path(args.run_dir)))


def write_report(run_dir: Path) -> int:
    summary = read_summary(run_dir / 'summary.json')
    figures = [name for name in FIGURES if (run_dir / f'{name}.png').is_file()]
    (run_dir / 'report.md').write_text(report(summary, figures) + '\n', encoding='utf-8')
    print(run_dir / 'report.md')
    return 0


if __name__ == '__main__':
    sys.exit(main())
