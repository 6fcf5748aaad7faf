"""
``mppi``: sampling-based MPC in the manner of Nav2's MPPI.

Model-predictive path integral control (Williams et al., Information theoretic MPC for
model-based reinforcement learning, ICRA 2017): each period K sequences of voltages, the last
period's plan plus Gaussian noise, are rolled out through eq 9 (semi-implicit Euler,
``mppi.dt``) over the horizon, against the reference carried ahead by its first two
derivatives; each scores q |e_p|^2 + r |e_v|^2 summed over the horizon, and the new plan is
their average weighted by exp(-cost / temperature). The plan's first voltages are sent and
the plan shifted by the control period (warm start; interpolated between its steps when the
period is not ``mppi.dt``). The noise is seeded by run.seed, so that a run is repeatable.
e_b = e_v, alpha = x_r' - e_p / (the horizon).
"""

from __future__ import annotations

import numpy as np
from omp_control.controller import ControlStep
from omp_control.laws.common import diagonal, errors, result
from omp_control.model import B_matrix, PlatformParams
from omp_control.parameters import own_spec

WEIGHT_LIMIT = 1e12  # the largest weight of the cost
PARAMETERS = (
    own_spec('mppi', 'samples', 'integer', '1', 'voltage sequences rolled out each period',
             'mppi_samples', low=1, high=100000, default=1000),
    own_spec('mppi', 'horizon', 'integer', '1', 'steps of mppi.dt rolled out', 'mppi_horizon',
             low=1, high=1000, default=10),
    own_spec('mppi', 'dt', 'double', 's', 'step of the rollouts (10 x 75 ms: 0.75 s ahead)',
             'mppi_dt', high=10.0, positive=True, default=0.075),
    own_spec('mppi', 'noise', 'double', 'V', "standard deviation of the samples' voltage noise",
             'mppi_noise', high=1000.0, positive=True, default=0.1),
    own_spec('mppi', 'temperature', 'double', '1', 'temperature of the softmax over the costs',
             'mppi_temperature', high=1e12, positive=True, default=30.0),
    own_spec('mppi', 'q', 'double_array', '1/m^2, 1/m^2, 1/rad^2', 'weight of e_p in the cost, '
             'diagonal (1 mm costs 1, 1 deg 9)', 'mppi_q', low=0.0, high=WEIGHT_LIMIT,
             default=(1e6, 1e6, 3e4)),
    own_spec('mppi', 'r', 'double_array', 's^2/m^2, s^2/m^2, s^2/rad^2', 'weight of the velocity '
             'error in the cost, diagonal (1 cm/s costs 1, 0.1 rad/s 10)', 'mppi_r', low=0.0,
             high=WEIGHT_LIMIT, default=(1e4, 1e4, 1e3)),
)
#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.mppi.q', 'controller.mppi.noise', 'controller.mppi.temperature')


class MPPI:
    """Sampling-based MPC: batched rollouts of eq 9 in numpy, softmax-weighted (see above)."""

    def __init__(self, platform: PlatformParams, samples: int, horizon: int, dt: float,
                 noise: float, temperature: float, q, r, u_max: float, seed: int,
                 period: float):
        self.platform, self.samples, self.horizon, self.dt = platform, samples, horizon, dt
        self.noise, self.temperature, self.u_max = noise, temperature, u_max
        self.q, self.r = np.array(q), np.array(r)
        self.A = np.array([platform.a_lin, platform.a_lin, platform.a_rot])  # [1/s]
        self.plan = np.zeros((horizon, 3))  # [V] the voltages planned over the horizon
        self.rng = np.random.default_rng([seed, 0x4D505049])
        self.tau = dt * np.arange(1, horizon + 1)[:, None]  # [s] the horizon's steps
        steps = np.arange(horizon, dtype=float)
        # [steps] where each step of the next period's plan lies on this period's
        self.shift = (steps, np.minimum(steps + period / dt, horizon - 1))

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = errors(x1, x2, x_r, x_r_dot)
        r0, r1, r2 = np.array(x_r), np.array(x_r_dot), np.array(x_r_ddot)
        ref = r0 + r1 * self.tau + 0.5 * r2 * self.tau**2  # the reference ahead
        ref_v = r1 + r2 * self.tau
        noise = self.rng.normal(0.0, self.noise, (self.samples, self.horizon, 3))
        v = np.clip(self.plan + noise, -self.u_max, self.u_max)  # [V] (K, H, 3)
        pos = np.tile(np.array(x1, dtype=float), (self.samples, 1))
        vel = np.tile(np.array(x2, dtype=float), (self.samples, 1))
        cost = np.zeros(self.samples)
        for k in range(self.horizon):
            accel = self.A * vel + np.einsum('kij,kj->ki', B_matrix(pos[:, 2], self.platform),
                                             v[:, k])
            vel = vel + self.dt * accel  # eq 9, semi-implicit Euler
            pos = pos + self.dt * vel
            e = pos - ref[k]
            e[:, 2] = np.remainder(e[:, 2] + np.pi, 2.0 * np.pi) - np.pi
            cost += (self.q * e * e).sum(axis=1) + (self.r * (vel - ref_v[k])**2).sum(axis=1)
        w = np.exp(-(cost - cost.min()) / self.temperature)
        self.plan = np.einsum('k,khj->hj', w / w.sum(), v)
        u = tuple(float(c) for c in self.plan[0])
        steps, ahead = self.shift  # warm start: the plan a period on
        self.plan = np.stack([np.interp(ahead, steps, self.plan[:, j]) for j in range(3)], 1)
        alpha = tuple(x_r_dot[i] - ep[i] / (self.horizon * self.dt) for i in range(3))
        return result(u, ep, ev, alpha)


def make(platform: PlatformParams, params: dict) -> MPPI:
    """Return the law with the controller.mppi.* parameters, period, plant.u_max, run.seed."""
    return MPPI(
        platform, params['controller.mppi.samples'], params['controller.mppi.horizon'],
        params['controller.mppi.dt'], params['controller.mppi.noise'],
        params['controller.mppi.temperature'], diagonal(params, 'controller.mppi.q'),
        diagonal(params, 'controller.mppi.r'), params['plant.u_max'], params['run.seed'],
        params['controller.period'])
