"""
One tuning procedure for every control law: the same optimiser, budget, scenario and cost.

The scenario: omp_studies.arena's ``circle`` (the paper's circle with the camera and compass at
75 ms) for DURATION. The cost of a run: the arena's score J [s] over the errors and the
control energy (omp_studies.arena.score). The optimiser: Nelder-Mead (scipy.optimize.minimize)
on the logarithms of the law's TUNABLE gains (omp_control.laws.tunable), a diagonal as two
numbers (x and y together, and theta), started from the table's values with a first simplex
a factor 2 off each, kept within a factor SPAN of them, and stopped after ``budget``
closed-loop runs (gains out of their range count as failed runs); the best run seen is the
result. Everything is deterministic: the same
inputs give the same gains.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from omp_control.errors import ConfigError
from omp_control.laws import tunable
from omp_studies.arena import BY_NAME, FAILED, run_case, scenario_config, score
from omp_studies.engine import run_map
from scipy.optimize import minimize

SCENARIO = 'circle'
DURATION = 20.0  # [s] a tuning run (every law converges within 10 s)
SPAN = 20.0  # [1] the gains stay within a factor 20 of the table's
BUDGET = 80  # [runs] closed-loop evaluations a law
DIGITS = 4  # [1] significant digits of a tuned gain (what is run is what is stored)


@dataclass(frozen=True)
class Tuned:
    """The outcome of tuning one law: its gains, and the cost before and after [s]."""

    law: str
    gains: dict  # parameter name -> value, as the table takes it
    cost: float
    default_cost: float
    evaluations: int


class _Spent(Exception):
    """The budget of runs is spent."""


def _knobs(params: dict, names: Sequence[str]) -> list[tuple[str, int | None]]:
    """Return the numbers tuned: (name, None) for a scalar, (name, 0 / 2) for x and y / theta."""
    knobs = []
    for name in names:
        value = params[name]
        if isinstance(value, (list, tuple)):
            if len(value) != 3:
                raise ConfigError(name, 'a tuning takes its diagonal: 3 numbers')
            knobs += [(name, 0), (name, 2)]
        else:
            knobs.append((name, None))
        if np.any(np.asarray(value, dtype=float) <= 0.0):
            raise ConfigError(name, 'a tuning needs it positive (it works on its logarithm)')
    return knobs


def _gains(params: dict, knobs, z: np.ndarray) -> dict:
    """Return the tuned parameters for log-factors z on the table's values."""
    out = {name: (list(map(float, params[name])) if axis is not None else float(params[name]))
           for name, axis in knobs}
    for (name, axis), zi in zip(knobs, z):
        f = math.exp(float(zi))
        if axis is None:
            out[name] = _rounded(params[name] * f)
        else:
            for i in ((0, 1) if axis == 0 else (2,)):
                out[name][i] = _rounded(params[name][i] * f)
    return out


def _rounded(value: float) -> float:
    return float(f'{value:.{DIGITS}g}')


def tune(files: Sequence[Path | str], law: str, budget: int = BUDGET,
         duration: float = DURATION) -> Tuned:
    """Tune ``law`` on the tuning scenario from the configuration ``files`` (see above)."""
    base = scenario_config(files, BY_NAME[SCENARIO], law).params
    knobs = _knobs(base, tunable(law))
    if not knobs:
        raise ConfigError('controller.law', f'{law} names no TUNABLE gains')
    seen: list[tuple[float, dict]] = []

    def J(z: np.ndarray) -> float:
        if len(seen) >= budget:
            raise _Spent
        gains = _gains(base, knobs, z)
        try:
            cfg = scenario_config(files, BY_NAME[SCENARIO], law, gains, duration)
        except ConfigError:  # out of the gain's range: no run, the score of a failed one
            seen.append((FAILED, gains))
        else:
            seen.append((score(run_case(cfg)[0]), gains))
        return seen[-1][0]

    z0 = np.zeros(len(knobs))
    simplex = np.vstack([z0, z0 + math.log(2.0) * np.eye(len(knobs))])
    try:
        minimize(J, z0, method='Nelder-Mead', bounds=[(-math.log(SPAN), math.log(SPAN))] * len(z0),
                 options={'initial_simplex': simplex, 'maxfev': budget, 'xatol': 1e-3,
                          'fatol': 1e-3})
    except _Spent:
        pass
    best = min(range(len(seen)), key=lambda i: seen[i][0])
    return Tuned(law, seen[best][1], seen[best][0], seen[0][0], len(seen))


def _job(args) -> Tuned:
    return tune(*args)


def tune_all(files: Sequence[Path | str], laws: Sequence[str], budget: int = BUDGET,
             duration: float = DURATION, jobs: int = 1,
             progress: Callable[[float], None] | None = None) -> list[Tuned]:
    """
    Tune every law of ``laws`` (one worker process a law, ``jobs`` at once), in order.

    ``progress`` is told the fraction of the laws tuned, from 0 and as each is done.
    """
    for law in laws:
        _knobs(scenario_config(files, BY_NAME[SCENARIO], law).params, tunable(law))
    results = []
    if progress is not None:
        progress(0.0)
    for result in run_map(_job, [([str(f) for f in files], law, budget, duration)
                                 for law in laws], jobs):
        results.append(result)
        if progress is not None:
            progress(len(results) / len(laws))
    return results
