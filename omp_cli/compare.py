"""
``omp-compare``: control laws against each other on a set of scenarios, with a report.

    omp-compare --config config/paper_circle.yaml --config config/paper_experiment.yaml
                [--config config/tuned_gains.yaml] [--laws a,b,...] [--scenarios a,b,...]
                [--duration S] [--jobs N] [--cluster local|ADDRESS] --out DIR

Every law (default: every one) runs every scenario of omp_studies.arena (default: every one;
each is the configuration with a track file found beside the first --config, and changes)
through the node graph's components, for 60 s or the track's own run. DIR gets
``results.csv`` (a row a law and scenario: omp_studies.arena.ROW_FIELDS), ``summary.json`` (who
wins where: omp_studies.arena.standings, and how the comparison was run), ``report.md`` (the
tables) and the figures of omp_cli.api.arena_figures. Compute times are measured in the loop,
with ``--jobs`` runs at once (or on Dask's workers with ``--cluster``); their ratio to
backstepping's is the figure to compare across machines. Bad options print one line and exit
with status 2 before anything runs (among them a --duration out of simulation.duration's
range, and a law or scenario named twice); DIR appears only once every file in it is
complete.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
import platform
import sys
import time

from omp_cli.api.command import (
    add_cluster, add_folder, add_jobs, checked_folder, checked_parameter, command, Parser)
from omp_cli.api.progress import ProgressBar
from omp_cli.api.run_folder import staged
from omp_control.errors import ConfigError
from omp_control.laws import available
from omp_studies.arena import (
    BY_NAME, compare, DURATION, FAILED, pick, ROW_FIELDS, SCENARIOS, score, standings)


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-compare', description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', required=True, action='append', metavar='FILE',
                        help='ROS 2 parameters file; repeat to override (later wins)')
    parser.add_argument('--laws', metavar='A,B', help='laws to compare (default: every one)')
    parser.add_argument('--scenarios', metavar='A,B',
                        help='scenarios (default: every one: ' + ', '.join(BY_NAME) + ')')
    parser.add_argument('--duration', type=float, default=DURATION, metavar='S',
                        help=f'simulated time of a run at most [s] (default {DURATION:g})')
    add_jobs(parser)
    add_cluster(parser)
    add_folder(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-compare', lambda: run_compare(args))


def run_compare(args) -> int:
    if not args.no_figures:  # matplotlib, the extra [studies]: only for the figures
        from omp_cli.api.arena_figures import write_arena_figures
    out = checked_folder('--out', Path(args.out), may_hold=args.overwrite)
    checked_parameter('--duration', 'simulation.duration', args.duration)
    if args.jobs < 1:
        raise ConfigError('--jobs', f'must be at least 1, got {args.jobs}')
    laws = pick(args.laws, available(), '--laws')
    scenarios = pick(args.scenarios, [s.name for s in SCENARIOS], '--scenarios')
    start = time.monotonic()
    try:
        rows, series = compare(args.config, laws, scenarios, args.jobs, duration=args.duration,
                               progress=ProgressBar('omp-compare', delay=0.0),
                               cluster=args.cluster)
    except KeyboardInterrupt:
        print('omp-compare: interrupted, nothing written', file=sys.stderr)
        return 130
    wall = time.monotonic() - start
    table = standings(rows)
    summary = {
        'laws': laws, 'scenarios': scenarios, 'config': [str(c) for c in args.config],
        'duration_s': args.duration, 'jobs': args.jobs, 'cluster': args.cluster, 'wall_s': wall,
        'python': platform.python_version(), 'machine': platform.machine(),
        'cpu_count': os.cpu_count(), **table}
    with staged(out, replace=args.overwrite) as tmp:
        with open(tmp / 'results.csv', 'w', newline='', encoding='utf-8') as f:
            writer = csv.DictWriter(f, ROW_FIELDS, extrasaction='ignore')
            writer.writeheader()
            writer.writerows(rows)
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
        figures = [] if args.no_figures else write_arena_figures(rows, series, tmp)
        (tmp / 'report.md').write_text(report(rows, summary, figures), encoding='utf-8')
    print(headline(summary))
    print(f'{len(rows)} runs in {wall:.1f} s; wrote {out}/')
    return 0


def _f(value, fmt: str, scale: float = 1.0) -> str:
    return '-' if value is None else format(value * scale, fmt)


def headline(summary: dict) -> str:
    """Return the Markdown table of the laws: where each converged and won, errors, compute."""
    n = len(summary['scenarios'])
    deg = 180.0 / math.pi
    lines = [
        '| law | converged | wins | score / best (median) | max \\|e_xy\\| from 10 s, median '
        '/ worst [mm] | max \\|e_θ\\| from 10 s, median / worst [deg] | compute a step, '
        f'p50 / p99 [µs] | compute / {summary["baseline"]} |',
        '|---|---|---|---|---|---|---|---|']
    for law, s in summary['laws'].items():
        lines.append(
            f'| {law} | {s["converged"]}/{n} | {s["wins"]} | '
            f'{_f(s["median_score_over_best"], ".2f")} | '
            f'{_f(s["median_max_late_xy_m"], ".3f", 1e3)} / '
            f'{_f(s["worst_max_late_xy_m"], ".3f", 1e3)} | '
            f'{_f(s["median_max_late_theta_rad"], ".3f", deg)} / '
            f'{_f(s["worst_max_late_theta_rad"], ".3f", deg)} | '
            f'{s["compute_p50_us"]:.1f} / {s["compute_p99_us"]:.1f} | '
            f'{_f(s["compute_over_baseline"], ".1f")}x |')
    return '\n'.join(lines)


def report(rows: list[dict], summary: dict, figures: list[str]) -> str:
    """Return report.md: the headline, who wins each scenario, then each law's scores."""
    laws = summary['laws']
    what = {s.name: s.what for s in SCENARIOS}
    lines = [
        '# Control laws compared', '',
        f'{len(rows)} runs ({len(laws)} laws x {len(summary["scenarios"])} scenarios, at most '
        f'{summary["duration_s"]:g} s each) of ' + ', '.join(
            f'`{c}`' for c in summary['config']) + f', {summary["jobs"]} at once, in '
        f'{summary["wall_s"]:.1f} s (Python {summary["python"]}, {summary["machine"]}, '
        f'{summary["cpu_count"]} cores).', '',
        'The score J [s] is (IAE_x + IAE_y) / 1 mm + IAE_θ / 1 deg + ∫|u|² dt / 1 V²; '
        'a run that fails or never stays in the 1 mm / 1 deg band scores none. '
        'Compute times are measured in the loop.', '',
        '## The laws', '', headline(summary), '',
        '## Who wins where', '',
        '| scenario | what | winner (= a tie within 1 %) | margin (runner-up / winner) | '
        + ' | '.join(laws) + ' |',
        '|---|---|---|---|' + '---|' * len(laws)]
    by = {(r['law'], r['scenario']): r for r in rows}
    for name, s in summary['scenarios'].items():
        cells = []
        for law in laws:
            row = by.get((law, name))
            value = score(row) if row else FAILED
            cells.append(
                f'{value:.1f}' if value < FAILED else ('failed' if row and row['failed']
                                                       else 'not converged'))
        winners = ' = '.join(s['winners']) or 'none'
        lines.append(f'| {name} | {what.get(name, "")} | {winners} | '
                     f'{_f(s["margin"], ".2f")}{"x" if s["margin"] else ""} | '
                     + ' | '.join(cells) + ' |')
    failures = [(r['law'], r['scenario'], r['failed']) for r in rows if r['failed']]
    if failures:
        lines += ['', '## Runs that failed', '']
        lines += [f'- {law} on {s}: {why}' for law, s, why in failures]
    lines += ['', '## Figures', '']
    lines += [f'![{f[:-4]}]({f})' for f in figures]
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    sys.exit(main())
