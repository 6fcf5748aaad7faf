"""
Many closed loops at once: the paper's simulation (omp_sim.ideal) for N runs in lockstep arrays.

The runs of a batch share what makes their loops alike: the path and its reference, the
control period, the plant step, the duration, the supply, the law (``backstepping``, eq 20)
with its gains and the controller's model. Each run has its own start (initial.pose and
initial.velocity) and its own plant (plant.scale_*), which is what Monte-Carlo draws change.
Every run's loop, period by period the law (eq 20) on the true state and the plant (eq 9,
the RK4 scheme of omp_control.dynamics.Plant, the voltages held over the period), is
compiled by numba (one thread; omp_studies.montecarlo spreads batches over worker processes).
Each run's trajectory equals omp_sim.ideal.simulate's for its configuration to 1e-9
(tested).

``batchable`` says whether a set of configurations can share a batch; the others (another
law, a rough floor, a trajectory of the graph's components) run one by one.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from omp_control.config import SimConfig
from omp_control.paths import ReferenceGenerator
from omp_control.registry import MissingExtra
from omp_sim.floor import Floor
from omp_sim.trajectory import Trajectory, trajectory

try:
    import numba
except ModuleNotFoundError:  # the extra [studies]
    raise MissingExtra('batch', 'the batch simulator needs numba') from None

#: what the runs of a batch must share (parameters); each may differ in the rest
PER_RUN = ('initial.pose', 'initial.velocity', 'plant.scale_m', 'plant.scale_I',
           'plant.scale_delta', 'plant.scale_beta', 'plant.scale_r', 'run.seed')
#: the parameters that do not enter the paper's simulation (the sensors, the nodes, the graph)
_UNUSED = ('camera.', 'track.', 'line_detector.', 'compass.', 'magnetometer.', 'encoder.',
           'sensors.', 'servo.', 'master.', 'bag.', 'use_sim_time')


def _shared(cfg: SimConfig) -> dict:
    return {k: repr(v) for k, v in cfg.params.items()
            if k not in PER_RUN and not k.startswith(_UNUSED)}


def batchable(cfgs: Sequence[SimConfig]) -> bool:
    """Return whether ``cfgs`` can run as one batch: eq 20, a smooth plant, all else shared."""
    if not cfgs:
        return False
    first = _shared(cfgs[0])
    return all(c.params['controller.law'] == 'backstepping' and not Floor.from_params(
        c.params).rough and _shared(c) == first for c in cfgs)


@numba.njit(cache=True)
def _rk4(x, fx, fy, tau, a, c, h, steps):
    """Advance the state x (6) in place by RK4 steps of eq 9, as omp_control.dynamics.Plant."""
    h2, h6 = 0.5 * h, h / 6.0
    X, Y, th, vx, vy, w = x[0], x[1], x[2], x[3], x[4], x[5]
    for _ in range(steps):
        ct, st = np.cos(th), np.sin(th)
        ax1, ay1, aw1 = a * vx + ct * fx - st * fy, a * vy + st * fx + ct * fy, c * w + tau
        vx2, vy2, w2, th2 = vx + h2 * ax1, vy + h2 * ay1, w + h2 * aw1, th + h2 * w
        ct, st = np.cos(th2), np.sin(th2)
        ax2, ay2, aw2 = a * vx2 + ct * fx - st * fy, a * vy2 + st * fx + ct * fy, c * w2 + tau
        vx3, vy3, w3, th3 = vx + h2 * ax2, vy + h2 * ay2, w + h2 * aw2, th + h2 * w2
        ct, st = np.cos(th3), np.sin(th3)
        ax3, ay3, aw3 = a * vx3 + ct * fx - st * fy, a * vy3 + st * fx + ct * fy, c * w3 + tau
        vx4, vy4, w4, th4 = vx + h * ax3, vy + h * ay3, w + h * aw3, th + h * w3
        ct, st = np.cos(th4), np.sin(th4)
        ax4, ay4, aw4 = a * vx4 + ct * fx - st * fy, a * vy4 + st * fx + ct * fy, c * w4 + tau
        X += h6 * (vx + 2.0 * (vx2 + vx3) + vx4)
        Y += h6 * (vy + 2.0 * (vy2 + vy3) + vy4)
        th += h6 * (w + 2.0 * (w2 + w3) + w4)
        vx += h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
        vy += h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
        w += h6 * (aw1 + 2.0 * (aw2 + aw3) + aw4)
    x[0], x[1], x[2], x[3], x[4], x[5] = X, Y, th, vx, vy, w


_ANGLES = 2.0 * np.pi * np.arange(3) / 3.0
_DRIVE = np.stack([-np.sin(_ANGLES), np.cos(_ANGLES)])  # (2, 3) body-frame drive directions


@numba.njit(cache=True)
def _loop(state, x_r, x_r_dot, x_r_ddot, K1, K1K1_I, K1_K2, A, model, u_max, drive, k_lin,
          k_rot, a_lin, a_rot, h, steps, rows):
    """
    Every period of every run: eq 20 on the true state, the supply's limit, then eq 9.

    As omp_sim.ideal.simulate does it for one run, period by period: e_p (eq 10, heading
    wrapped), alpha (eq 12), e_b (eq 11), the voltages B^-1 (eq 20) scaled to the supply by
    one factor (omp_control.controller.scale_to_limit), recorded in ``rows`` (period, run,
    16), then the plant's RK4 steps with them held. ``model``: the controller's m, delta,
    rot_inertia, L. One thread: worker processes share the cores out (omp_studies.montecarlo).
    """
    n, N = rows.shape[0], rows.shape[1]
    m, delta, inertia, L = model[0], model[1], model[2], model[3]
    two_pi = 2.0 * np.pi
    for j in range(N):
        x = state[j].copy()
        ep, eb, u, acc = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        for k in range(n):
            for i in range(3):
                ep[i] = x[i] - x_r[k, i]
            ep[2] = ep[2] - two_pi * np.round(ep[2] / two_pi)  # math.remainder
            for i in range(3):
                alpha = x_r_dot[k, i] - (K1[i, 0] * ep[0] + K1[i, 1] * ep[1] + K1[i, 2] * ep[2])
                eb[i] = x[3 + i] - alpha
            for i in range(3):
                acc[i] = (x_r_ddot[k, i] + K1K1_I[i, 0] * ep[0] + K1K1_I[i, 1] * ep[1]
                          + K1K1_I[i, 2] * ep[2] - A[i] * x[3 + i]
                          - (K1_K2[i, 0] * eb[0] + K1_K2[i, 1] * eb[1] + K1_K2[i, 2] * eb[2]))
            c, s = np.cos(x[2]), np.sin(x[2])
            bx, by = c * acc[0] + s * acc[1], -s * acc[0] + c * acc[1]
            kk, kr = 2.0 * m / (3.0 * delta), inertia / (3.0 * L * delta) * acc[2]
            peak = 0.0
            for i in range(3):
                u[i] = kk * (drive[0, i] * bx + drive[1, i] * by) + kr
                peak = max(peak, abs(u[i]))
            if not (np.isfinite(u[0]) and np.isfinite(u[1]) and np.isfinite(u[2])):
                u[:] = 0.0
            elif peak > u_max:
                for i in range(3):
                    u[i] = max(-u_max, min(u_max, u[i] * (u_max / peak)))
            V1 = 0.5 * (ep[0] * ep[0] + ep[1] * ep[1] + ep[2] * ep[2])
            rows[k, j, 0:6] = x
            rows[k, j, 6:9] = ep
            rows[k, j, 9:12] = eb
            rows[k, j, 12:15] = u
            rows[k, j, 15] = V1 + 0.5 * (eb[0] * eb[0] + eb[1] * eb[1] + eb[2] * eb[2])
            if k + 1 < n:
                fbx = u[0] * drive[0, 0] + u[1] * drive[0, 1] + u[2] * drive[0, 2]
                fby = u[0] * drive[1, 0] + u[1] * drive[1, 1] + u[2] * drive[1, 2]
                _rk4(x, k_lin[j] * fbx, k_lin[j] * fby, k_rot[j] * (u[0] + u[1] + u[2]),
                     a_lin[j], a_rot[j], h, steps)


def simulate_batch(cfgs: Sequence[SimConfig]) -> list[Trajectory]:
    """Run every configuration of ``cfgs`` (``batchable``) at once; a Trajectory each."""
    if not batchable(cfgs):
        raise ValueError('these configurations cannot share a batch (see batchable)')
    cfg, N = cfgs[0], len(cfgs)
    model = cfg.platform
    K1, K2 = cfg.K1, cfg.K2
    K1K1_I, K1_K2 = K1 @ K1 - np.eye(3), K1 + K2
    A = np.array([model.a_lin, model.a_lin, model.a_rot])  # [1/s] the model's (eq 9a)
    plants = [c.plant_platform for c in cfgs]
    a_lin = np.array([p.a_lin for p in plants])
    a_rot = np.array([p.a_rot for p in plants])
    k_lin = np.array([p.delta / p.m for p in plants])  # [m/(s^2 V)]
    k_rot = np.array([p.delta * p.L / p.rot_inertia for p in plants])  # [rad/(s^2 V)]
    state = np.array([c.pose0 + c.velocity0 for c in cfgs], dtype=float)  # (N, 6)
    n = cfg.periods
    t = np.arange(n) * cfg.period
    ref = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t)
    rows = np.empty((n, N, 16))
    _loop(state, np.ascontiguousarray(ref.x_r), np.ascontiguousarray(ref.x_r_dot),
          np.ascontiguousarray(ref.x_r_ddot), K1, K1K1_I, K1_K2, A,
          np.array([model.m, model.delta, model.rot_inertia, model.L]), float(cfg.u_max),
          _DRIVE, k_lin, k_rot, a_lin, a_rot, cfg.dt, cfg.substeps, rows)
    return [trajectory(t, R[:, 0:3], R[:, 3:6], ref.x_r, R[:, 6:9], R[:, 9:12], R[:, 12:15],
                       R[:, 15], plant) for R, plant in zip(rows.transpose(1, 0, 2), plants)]
