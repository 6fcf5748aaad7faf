"""
Monte-Carlo runs of the closed loop: draws of the start and the plant, many runs, statistics.

A draws file (YAML) gives, for any of the names below, a distribution (``draws:``) or a grid
of values (``grid:``, every combination of them: a region of attraction):

* ``start.e_x``, ``start.e_y`` [m], ``start.e_theta`` [rad]: where the platform starts, at
  rest, off the reference's pose at t = 0 (world frame);
* ``plant.scale_m``, ``plant.scale_I``, ``plant.scale_delta``, ``plant.scale_beta``,
  ``plant.scale_r`` [1]: the true plant over the controller's model.

A distribution is ``{uniform: [low, high]}``, ``{normal: [mean, std]}`` or ``{fixed: v}``;
with a grid, run i starts from its point i (modulo the grid's size) and draws the rest.
Run i draws each name from numpy's generator seeded (seed, i, the name's place in NAMES), so
that a run's numbers depend neither on how the runs are split into shards or spread over
workers nor on the order of the draws file. Each run is the paper's simulation
(omp_sim.ideal: the law on the true state) from the configuration with its draws; shards of
runs that can share a batch run in omp_sim.batch's lockstep arrays, the others one by one.
Each run yields a row of ROW_FIELDS: its draws, whether it converged (the 1 mm / 1 deg band
to the end), the convergence time, the largest and RMS errors after it, the control energy.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import itertools
import math
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np
from omp_control.config import load_config, SimConfig
from omp_control.errors import ConfigError
from omp_control.model import SCALED, scaled_plant
from omp_control.paths import ReferenceGenerator
from omp_sim.batch import batchable, simulate_batch
from omp_sim.ideal import simulate
from omp_sim.metrics import control_metrics
from omp_studies.engine import run_map

START = ('start.e_x', 'start.e_y', 'start.e_theta')
SCALES = tuple(f'plant.scale_{n}' for n in SCALED)
NAMES = START + SCALES
KINDS = {'uniform': 2, 'normal': 2, 'fixed': 1}
SHARD = 256  # [runs] a worker's share at a time
BATCH_BYTES = 64 * 2**20  # [B] the periods a batch holds at most (a lap at 75 ms: 250 runs)
ROW_FIELDS = ('run', *NAMES, 'converged', 'convergence_time_s', 'max_x_m', 'max_y_m',
              'max_theta_rad', 'rms_x_m', 'rms_y_m', 'rms_theta_rad', 'energy_v2_s')


@dataclass(frozen=True)
class Draws:
    """What each run draws: a distribution per name, or a grid of values per name."""

    distributions: dict  # name -> (kind, numbers)
    grid: dict  # name -> list of values

    @classmethod
    def from_mapping(cls, spec) -> Draws:
        """Return the draws of a parsed draws file, or ConfigError naming what is wrong."""
        if not isinstance(spec, dict) or not set(spec) <= {'draws', 'grid'} or not spec:
            raise ConfigError('draws', "must be a mapping with 'draws' and / or 'grid'")
        dists, grid = {}, {}
        for name, value in (spec.get('draws') or {}).items():
            _known(name)
            if not isinstance(value, dict) or len(value) != 1 or next(iter(value)) not in KINDS:
                raise ConfigError(name, 'must be one of {uniform: [low, high]}, '
                                  '{normal: [mean, std]}, {fixed: value}')
            kind, numbers = next(iter(value.items()))
            numbers = numbers if isinstance(numbers, list) else [numbers]
            if len(numbers) != KINDS[kind] or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in numbers):
                raise ConfigError(name, f'{kind} takes {KINDS[kind]} finite number(s)')
            if (kind, numbers[0] > numbers[-1]) == ('uniform', True) or (
                    kind == 'normal' and numbers[1] < 0):
                raise ConfigError(name, f'{kind} {numbers}: low above high, or std below 0')
            dists[name] = (kind, [float(v) for v in numbers])
        for name, values in (spec.get('grid') or {}).items():
            _known(name)
            if name in dists:
                raise ConfigError(name, 'is both drawn and on the grid')
            if not isinstance(values, list) or not values or not all(
                    isinstance(v, (int, float)) and math.isfinite(v) for v in values):
                raise ConfigError(name, 'a grid takes a list of finite numbers')
            grid[name] = [float(v) for v in values]
        return cls(dists, grid)

    @property
    def grid_size(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) if self.grid else 0

    def run(self, seed: int, i: int) -> dict:
        """Return run i's values of every name (the grid's i-th point, then its draws)."""
        out = {n: (0.0 if n in START else 1.0) for n in NAMES}
        if self.grid:  # run i is on the grid's point i, round again after the last
            point = next(itertools.islice(itertools.product(*self.grid.values()),
                                          i % self.grid_size, None))
            out.update(zip(self.grid, point))
        for name, (kind, v) in self.distributions.items():
            rng = np.random.default_rng((seed, i, NAMES.index(name)))  # a stream a name
            out[name] = (float(rng.uniform(v[0], v[1])) if kind == 'uniform' else
                         float(rng.normal(v[0], v[1])) if kind == 'normal' else v[0])
        return out


def _known(name: str) -> None:
    if name not in NAMES:
        raise ConfigError(name, f'cannot be drawn (only {", ".join(NAMES)})')


def run_config(base: SimConfig, values: dict) -> SimConfig:
    """
    Return the configuration of one run: ``base`` with the run's start and plant.

    Only the start and the plant's scales change, each checked (a drawn scale must be > 0),
    so the rest of the validated ``base`` stands.
    """
    plant = scaled_plant(base.platform, values)
    g = ReferenceGenerator(base.path, base.v_R, base.s0).at(0.0)
    pose = (float(g.x_r[0]) + values['start.e_x'], float(g.x_r[1]) + values['start.e_y'],
            float(g.x_r[2]) + values['start.e_theta'])
    params = {**base.params, **{n: values[n] for n in SCALES}, 'initial.pose': list(pose),
              'initial.velocity': [0.0, 0.0, 0.0]}
    return dataclasses.replace(base, params=params, pose0=pose, velocity0=(0.0, 0.0, 0.0),
                               plant_platform=plant)


def row_of(i: int, values: dict, result, u_max: float) -> dict:
    """Return run i's row: its values and the figures of its trajectory."""
    m = control_metrics(result.t, result.array('e_x', 'e_y', 'e_theta'),
                        result.array('u1', 'u2', 'u3'), u_max)
    after, rms = m['max_after_convergence'] or {}, m['rms_after_convergence'] or {}
    units = (('x', 'm'), ('y', 'm'), ('theta', 'rad'))
    return {'run': i, **values, 'converged': m['converged'],
            'convergence_time_s': m['convergence_time_s'],
            **{f'max_{a}_{u}': after.get(a) for a, u in units},
            **{f'rms_{a}_{u}': rms.get(a) for a, u in units},
            'energy_v2_s': m['energy_v2_s']}


def run_shard(files: Sequence[str], draws: Draws, seed: int, runs: Sequence[int]) -> list[dict]:
    """
    Return the rows of runs ``runs``: in batches if they can share them, else one by one.

    A batch holds every period of its runs, so a batch is cut to BATCH_BYTES of them.
    """
    base = load_config(files)
    values = [draws.run(seed, i) for i in runs]
    cfgs = [run_config(base, v) for v in values]
    if not batchable(cfgs):
        results = (simulate(c) for c in cfgs)
    else:
        size = max(1, BATCH_BYTES // (cfgs[0].periods * 16 * 8))  # [runs]
        results = (r for a in range(0, len(cfgs), size) for r in simulate_batch(cfgs[a:a + size]))
    return [row_of(i, v, r, c.u_max) for i, v, r, c in zip(runs, values, results, cfgs)]


def _shard(args) -> list[dict]:
    return run_shard(*args)


def montecarlo(files: Sequence[Path | str], draws: Draws, runs: int, seed: int, jobs: int = 1,
               shard: int = SHARD, progress: Callable[[float], None] | None = None,
               cluster: str | None = None) -> Iterator[dict]:
    """
    Yield the rows of ``runs`` runs in run order, shard by shard, as they are done.

    The shards go to ``jobs`` local worker processes, or the workers of ``cluster``
    (omp_studies.engine.run_map). The rows do not depend on ``jobs``, ``shard`` or where they
    ran. The first run's configuration is
    checked before any worker starts.
    """
    files = [str(f) for f in files]
    run_config(load_config(files), draws.run(seed, 0))
    work = [(files, draws, seed, range(a, min(a + shard, runs))) for a in range(0, runs, shard)]
    done = 0
    for rows in run_map(_shard, work, jobs, cluster):
        yield from rows
        done += len(rows)
        if progress is not None:
            progress(done / runs)


def statistics(rows: Sequence[dict]) -> dict:
    """Return the success rate and the percentiles (5, 50, 95, 100) of the figures."""
    ok = [r for r in rows if r['converged']]
    out = {'runs': len(rows), 'converged': len(ok),
           'success_rate': len(ok) / len(rows) if rows else None}
    for key in ('convergence_time_s', 'max_x_m', 'max_y_m', 'max_theta_rad', 'energy_v2_s'):
        values = np.array([r[key] for r in ok if r[key] is not None], dtype=float)
        out[key] = (dict(zip(('p5', 'p50', 'p95', 'max'), np.percentile(
            values, [5, 50, 95, 100]).tolist())) if values.size else None)
    return out
