"""
The control-law arena: every law on the same scenarios, with the same figures.

A scenario is the configuration a comparison starts from (the paper's experiment: camera and
compass at 75 ms) with a track file of its own and parameter changes: every path type, the
plant off from the model, latency, sensor noise, a weak supply and other control periods
(SCENARIOS). ``run_case`` runs one law on one scenario through the node graph's components
(omp_sim.components, what the lockstep graph reproduces) for at most DURATION, timing each
of the law's steps in the loop, and returns one row of figures (ROW_FIELDS): the control
figures of omp_sim.metrics.control_metrics (the errors "after convergence" are those from
the time the 1 mm / 1 deg band holds to the end, so within it), the largest and RMS errors
from omp_sim.metrics.LATE_FROM on (``max_late``, ``rms_late``: what a law holds once past
its transient), whether the run failed (the master stopped for good), and the law's compute
time per step, median and 99th percentile. ``compare`` runs a set of laws against a set of
scenarios in worker processes; ``standings`` says who wins where.

One number ranks the runs, the score [s]

    J = (IAE_x + IAE_y) / 1 mm + IAE_theta / 1 deg + W_U int |u|^2 dt,    W_U = 1 / V^2

(the units: the convergence band of omp_sim.metrics; a millimetre held for a second costs
as much as a volt on each of the wheels for a third of one), and FAILED for a run the master
had to stop, or one that never reached the 1 mm / 1 deg band and stayed there
(omp_sim.metrics.convergence_time). omp_studies.tuning minimises it.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field
import math
from pathlib import Path
import time
from typing import Callable, Sequence

import numpy as np
from omp_control.config import config_from_parameters, load_config, SimConfig
from omp_control.errors import ConfigError
from omp_sim.components import Components, simulate_components
from omp_sim.metrics import (
    HEADING_TOLERANCE, LATE_FROM, POSITION_TOLERANCE, trajectory_summary, window_errors)
from omp_studies.engine import run_map

DURATION = 60.0  # [s] a run: 60 s, or the track's own run where that is shorter
W_U = 1.0  # [1/V^2] the score's weight of the control energy
FAILED = 1e6  # [s] the score of a run that failed or never converged
TIE = 0.01  # [1] scores within 1 % of the best share the win


@dataclass(frozen=True)
class Scenario:
    """A track file (found beside the base configuration; None: its own path) and changes."""

    name: str
    what: str
    track: str | None = None
    overrides: dict = field(default_factory=dict)


def _plant(factor: float, radius: float) -> dict:
    """Return the plant off from the model: m and I by ``factor``, delta the other way."""
    return {'plant.scale_m': factor, 'plant.scale_I': factor, 'plant.scale_delta': 2.0 - factor,
            'plant.scale_r': radius}


SCENARIOS = (
    Scenario('circle', "the paper's circle, nominal (R 0.3 m, 0.0127 m/s)"),
    Scenario('circle_cw', 'the circle clockwise', 'track_circle_cw.yaml'),
    Scenario('line', 'a straight line', 'track_line.yaml'),
    Scenario('sinusoid', 'a sinusoid', 'track_sinusoid.yaml'),
    Scenario('figure_eight', 'a figure-eight', 'track_figure_eight.yaml'),
    Scenario('oval', 'a closed spline through eight way-points', 'track_waypoints.yaml'),
    Scenario('open_course', 'an open spline course', 'track_waypoints_open.yaml'),
    Scenario('plant_weak', 'plant m, I +30 %, delta -30 %, r +5 %', overrides=_plant(1.3, 1.05)),
    Scenario('plant_strong', 'plant m, I -30 %, delta +30 %, r -5 %',
             overrides=_plant(0.7, 0.95)),
    Scenario('latency_1', 'sensors a period late (75 ms)', overrides={'sensors.delay_periods': 1}),
    Scenario('latency_2', 'sensors two periods late (150 ms)',
             overrides={'sensors.delay_periods': 2}),
    Scenario('noise_x3', 'camera and compass noise x3 (18 grey, 0.9 deg)',
             overrides={'camera.noise_std': 18.0, 'compass.noise_std': 0.9}),
    Scenario('supply_1v', 'a 1 V supply', overrides={'plant.u_max': 1.0}),
    Scenario('period_10ms', 'control (and camera) period 10 ms',
             overrides={'controller.period': 0.01}),
    Scenario('period_150ms', 'control (and camera) period 150 ms',
             overrides={'controller.period': 0.15}),
)
BY_NAME = {s.name: s for s in SCENARIOS}

AXES = ('x', 'y', 'theta')
ROW_FIELDS = (
    'law', 'scenario', 'converged', 'failed', 'convergence_time_s',
    *(f'{m}_{a}' for m in ('iae', 'ise', 'itae', 'max_after', 'rms_after', 'max_late',
                           'rms_late') for a in AXES),
    'max_late_xy', 'energy_v2_s', 'saturated_share', 'compute_p50_us', 'compute_p99_us', 'steps',
)


def pick(names: str | None, known: Sequence[str], what: str) -> list[str]:
    """Return the comma-separated ``names`` (all of ``known`` if None), each known and once."""
    if names is None:
        return list(known)
    chosen = [n.strip() for n in names.split(',') if n.strip()]
    unknown = [n for n in chosen if n not in known]
    if not chosen or unknown:
        raise ConfigError(what, f'unknown {", ".join(unknown) or "(none given)"} '
                          f'(known: {", ".join(known)})')
    repeated = sorted({n for n in chosen if chosen.count(n) > 1})
    if repeated:
        raise ConfigError(what, f'{", ".join(repeated)} named more than once')
    return chosen


def scenario_config(files: Sequence[Path | str], scenario: Scenario, law: str,
                    extra: dict | None = None, duration: float = DURATION) -> SimConfig:
    """
    Return the run of ``law`` on ``scenario``.

    The configuration files, the scenario's track file (found beside the first of them) given
    after the first, its changes, then ``extra``; for ``duration`` [s] or the track's own run
    where that is shorter.
    """
    files = [Path(f) for f in files]
    track = [files[0].parent / scenario.track] if scenario.track else []
    params = load_config(files[:1] + track + files[1:]).params
    params = {**params, **scenario.overrides, 'controller.law': law, **(extra or {})}
    params['simulation.duration'] = min(duration, params['simulation.duration'])
    return config_from_parameters(params)


def score(row: dict) -> float:
    """Return the cost J [s] of a row (see above): what the tuning minimises, what ranks laws."""
    if not row['converged']:
        return FAILED
    return ((row['iae_x'] + row['iae_y']) / POSITION_TOLERANCE
            + row['iae_theta'] / HEADING_TOLERANCE + W_U * row['energy_v2_s'])


class TimedLaw:
    """A law whose every step is timed in the loop [s] (time.perf_counter)."""

    def __init__(self, law):
        self.law, self.times = law, array('d')

    def compute(self, *args):
        t0 = time.perf_counter()
        step = self.law.compute(*args)
        self.times.append(time.perf_counter() - t0)
        return step


def run_case(cfg: SimConfig, law: str = '', scenario: str = '') -> tuple[dict, dict]:
    """
    Return (the row of figures, the error series) of one run of ``cfg``.

    The series: t [s] and the true position and heading errors |e_xy| [m], |e_theta| [rad].
    """
    comps = Components(cfg)
    timed = comps.master.controller = TimedLaw(comps.master.controller)
    result = simulate_components(cfg, comps=comps)
    summary = trajectory_summary(result, cfg.params)
    control = summary['control']
    times = np.array(timed.times) * 1e6  # [us]
    row = {'law': law or cfg.params['controller.law'], 'scenario': scenario,
           'converged': control['converged'] and not summary['failed'],
           'failed': summary['failed'] or '', 'convergence_time_s': control['convergence_time_s']}
    for metric in ('iae', 'ise', 'itae'):
        row.update({f'{metric}_{a}': control[metric][a] for a in AXES})
    for metric in ('max_after', 'rms_after'):
        values = control[f'{metric}_convergence'] or {}
        row.update({f'{metric}_{a}': values.get(a) for a in AXES})
    e = result.array('e_x', 'e_y', 'e_theta')
    late = window_errors(result.t, e, LATE_FROM)
    xy = window_errors(result.t, np.hypot(e[:, 0], e[:, 1])[:, None], LATE_FROM)
    for i, a in enumerate(AXES):
        row[f'max_late_{a}'] = None if late is None else float(late[0][i])
        row[f'rms_late_{a}'] = None if late is None else float(late[1][i])
    row['max_late_xy'] = None if xy is None else float(xy[0][0])
    row.update({'energy_v2_s': control['energy_v2_s'],
                'saturated_share': control['saturated_share'],
                'compute_p50_us': float(np.percentile(times, 50)) if times.size else math.nan,
                'compute_p99_us': float(np.percentile(times, 99)) if times.size else math.nan,
                'steps': int(times.size)})
    series = {'t': result.t, 'e_xy': np.hypot(e[:, 0], e[:, 1]), 'e_theta': np.abs(e[:, 2])}
    return row, series


def _job(args) -> tuple[dict, dict]:
    files, scenario, law, extra, duration = args
    return run_case(scenario_config(files, BY_NAME[scenario], law, extra, duration), law,
                    scenario)


def compare(files: Sequence[Path | str], laws: Sequence[str], scenarios: Sequence[str],
            jobs: int = 1, extra: dict | None = None, duration: float = DURATION,
            progress: Callable[[float], None] | None = None,
            cluster: str | None = None) -> tuple[list[dict], dict]:
    """
    Run every law on every scenario; rows in law, scenario order.

    The runs go to ``jobs`` local worker processes, or the workers of ``cluster``
    (omp_studies.engine.run_map).

    Returns the rows and {(law, scenario): error series}. Every configuration is built (and
    so checked) before the first run starts.
    """
    cases = [(law, s) for law in laws for s in scenarios]
    for law, s in cases:
        scenario_config(files, BY_NAME[s], law, extra, duration)
    out = {}
    work = [([str(f) for f in files], s, law, extra, duration) for law, s in cases]
    for done, (case, result) in enumerate(zip(cases, run_map(_job, work, jobs, cluster)), 1):
        out[case] = result
        if progress is not None:
            progress(done / len(cases))
    return [out[c][0] for c in cases], {c: out[c][1] for c in cases}


def standings(rows: Sequence[dict], baseline: str = 'backstepping') -> dict:
    """
    Return who wins where: per scenario and per law, from ``compare``'s rows.

    Per scenario: each law's score, the winners (the lowest score of the runs that converged,
    and every other within TIE of it: laws with the same error dynamics tie) and the margin
    (the best score outside them over the lowest). Per law: the scenarios it
    converged on and won, the median of its score over the best in each scenario (over the
    scenarios it converged on), its largest errors after convergence, and its compute time a
    step (the median of its runs' medians, the largest p99) with its ratio to ``baseline``'s
    in the same comparison (absolute times drift with the machine; the ratio does not).
    """
    scenarios = list(dict.fromkeys(r['scenario'] for r in rows))
    laws = list(dict.fromkeys(r['law'] for r in rows))
    by = {(r['law'], r['scenario']): r for r in rows}
    per_scenario = {}
    for s in scenarios:
        scores = {law: score(by[law, s]) for law in laws if (law, s) in by}
        ranked = sorted((v, law) for law, v in scores.items() if v < FAILED)
        tied = [law for v, law in ranked if v <= ranked[0][0] * (1.0 + TIE)]
        rest = ranked[len(tied):]
        per_scenario[s] = {
            'scores': scores, 'winners': tied,
            'margin': rest[0][0] / ranked[0][0] if rest else None}
    base_p50 = None
    per_law = {}
    for law in laws:
        mine = [by[law, s] for s in scenarios if (law, s) in by]
        ok = [r for r in mine if r['converged']]
        ratios = [score(r) / per_scenario[r['scenario']]['scores'][
            per_scenario[r['scenario']]['winners'][0]] for r in ok]

        def worst(key):
            values = [r[key] for r in ok if r[key] is not None]
            return max(values) if values else None

        def median(key):
            values = [r[key] for r in ok if r[key] is not None]
            return float(np.median(values)) if values else None
        p50 = float(np.median([r['compute_p50_us'] for r in mine]))
        if law == baseline:
            base_p50 = p50
        per_law[law] = {
            'runs': len(mine), 'converged': len(ok),
            'wins': sum(1 for s in scenarios if law in per_scenario[s]['winners']),
            'failed_on': [r['scenario'] for r in mine if not r['converged']],
            'median_score_over_best': float(np.median(ratios)) if ratios else None,
            'median_max_late_xy_m': median('max_late_xy'),
            'worst_max_late_xy_m': worst('max_late_xy'),
            'median_max_late_theta_rad': median('max_late_theta'),
            'worst_max_late_theta_rad': worst('max_late_theta'),
            'median_convergence_time_s': median('convergence_time_s'),
            'compute_p50_us': p50,
            'compute_p99_us': float(max(r['compute_p99_us'] for r in mine)),
        }
    for law in laws:
        per_law[law]['compute_over_baseline'] = (
            per_law[law]['compute_p50_us'] / base_p50 if base_p50 else None)
    return {'scenarios': per_scenario, 'laws': per_law, 'baseline': baseline}
