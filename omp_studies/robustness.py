"""
Robustness of the control.

The plant, the sensors and the supply off from what the controller assumes, with the camera and
compass as the error source.

Each case is a set of parameter changes to the paper's experiment (config/paper_circle.yaml
with config/paper_experiment.yaml): the plant's m, I, delta, beta off by +-30 % from the
controller's model (plant.scale_*), the wheel radius by +-5 %, compass noise and bias, one
and two periods of extra sensor latency, and a 6 V supply. ``case_metrics`` gives the
largest and RMS path-following errors over t >= omp_sim.metrics.LATE_FROM (every case has
converged by then) and the largest command the master sent.

The tests hold every bounded case to BOUND, the 1 mm / 1 deg convergence band of
omp_sim.metrics, from LATE_FROM on. Two periods of extra latency (150 ms on top of the
75 ms hold) are more than the paper's gains stand: that loop oscillates and loses the line
again and again, and each time the master stops the platform (fail safe) until it is back,
so that case is only held to its limits. With master.latency_periods = 2 the master predicts
across the latency, and the same plant stays in the band (also with a 30 % heavier plant,
which the prediction does not know of).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omp_sim.metrics import BAND, LATE_FROM, window_errors
from omp_sim.trajectory import Trajectory

KEYS = ('x_m', 'y_m', 'theta_rad')
BOUND = dict(zip(KEYS, BAND.tolist()))  # [m, m, rad] the convergence band


@dataclass(frozen=True)
class Case:
    name: str
    overrides: dict  # dotted parameter names -> values
    bounded: bool = True  # False: the loop is known to lose the line (docs/robustness.md)


def _scaled(name: str, factor: float) -> Case:
    return Case(f'plant {name} {factor - 1:+.0%}', {f'plant.scale_{name}': factor})


CASES = (
    Case('nominal (the model is right)', {}),
    *(_scaled(name, f) for name in ('m', 'I', 'delta', 'beta') for f in (0.7, 1.3)),
    *(_scaled('r', f) for f in (0.95, 1.05)),
    Case('compass noise 1 deg', {'compass.noise_std': 1.0}),
    Case('compass bias +3 deg', {'compass.bias': 3.0}),
    Case('sensor delay 1 period', {'sensors.delay_periods': 1}),
    Case('sensor delay 2 periods', {'sensors.delay_periods': 2}, bounded=False),
    Case(
        'sensor delay 2 periods, compensated',
        {'sensors.delay_periods': 2, 'master.latency_periods': 2}),
    Case(
        'sensor delay 2 periods, compensated, m +30%',
        {'sensors.delay_periods': 2, 'master.latency_periods': 2, 'plant.scale_m': 1.3}),
    Case('6 V supply', {'plant.u_max': 6.0}),
    Case('1 V supply (saturates at the start)', {'plant.u_max': 1.0}),
)


@dataclass(frozen=True)
class CaseMetrics:
    max_error: dict  # "x_m", "y_m", "theta_rad": largest |error| over t >= LATE_FROM
    rms_error: dict  # the same, RMS
    # largest |command| of the master over the run [V] (or [rad/s]); inf if one was
    max_command: float

    def within(self, bound: dict = BOUND) -> bool:
        return all(self.max_error[k] <= bound[k] for k in bound)


def case_metrics(result: Trajectory) -> CaseMetrics:
    """Return the metrics of a run (offline components or a recorded graph run)."""
    e = result.array('e_x', 'e_y', 'e_theta')
    commands = result.array('cmd1', 'cmd2', 'cmd3')
    if not np.all(np.isfinite(e[result.t >= LATE_FROM])):
        raise ValueError('non-finite errors in the run')
    largest, rms = window_errors(result.t, e, LATE_FROM)
    return CaseMetrics(
        max_error=dict(zip(KEYS, largest.tolist())),
        rms_error=dict(zip(KEYS, rms.tolist())),
        max_command=float(np.nanmax(np.abs(commands))),
    )
