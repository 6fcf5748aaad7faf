"""
Many closed loops at once: the paper's simulation (omp_sim.ideal) for N runs in lockstep arrays.

The runs of a batch share what makes their loops alike: the path and its reference, the
control period, the plant step, the duration, the supply, the law (``backstepping``, eq 20)
with its gains and the controller's model. Each run has its own start (initial.pose and
initial.velocity) and its own plant (plant.scale_*), which is what Monte-Carlo draws change.
Every run's loop, period by period the law (eq 20) on the true state and the plant (eq 9,
the RK4 scheme of omp_control.dynamics.Plant, the voltages held over the period), is
compiled by numba from the very functions the serial loop calls (one thread;
omp_studies.montecarlo spreads batches over worker processes).
Each run's trajectory equals omp_sim.ideal.simulate's for its configuration to 1e-9
(tested).

``batchable`` says whether a set of configurations can share a batch; the others (another
law, a rough floor, a trajectory of the graph's components) run one by one.

``rk4_hold_wheels`` is omp_control.dynamics' function of that name compiled: the plant's period
with its wheel angles, which the graph's components in one process take from here
(omp_sim.plant.compiled_kernel) in a process that runs numba already.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from omp_control import dynamics
from omp_control.config import SimConfig
from omp_control.controller import backstepping_law, scale_to_limit
from omp_control.dynamics import rk4_hold
from omp_control.laws import make_law
from omp_control.model import b_inv_times, b_times
from omp_control.paths import ReferenceGenerator
from omp_control.registry import MissingExtra
from omp_sim.floor import Floor
from omp_sim.trajectory import Trajectory, trajectory

try:
    import numba
    from numba.extending import overload, register_jitable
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


# math.remainder in compiled code: x less the multiple of y nearest to it (ties to even)
@overload(math.remainder)
def _remainder(x, y):
    return lambda x, y: x - y * np.round(x / y)


# the functions of the serial loop that _loop and rk4_hold_wheels call, compiled as they are
# (numba's overloads). numba's cache of _loop does not see an edit of them in omp_control:
# remove omp_sim/__pycache__/batch._loop-* after one (the batch-equals-serial test fails until
# then); nor does the cache of rk4_hold_wheels (omp_control/__pycache__/dynamics.rk4_hold_wheels-*,
# renewed by an edit of omp_control/dynamics.py) see one of the drive directions DRIVE_COS and
# DRIVE_SIN in omp_control/model.py
for _kernel in (b_times, b_inv_times, backstepping_law, scale_to_limit, rk4_hold):
    register_jitable(_kernel)

#: omp_control.dynamics.rk4_hold_wheels compiled: the same function, its cache beside its source
rk4_hold_wheels = numba.njit(cache=True)(dynamics.rk4_hold_wheels)


@numba.njit(cache=True)
def _loop(state, x_r, x_r_dot, x_r_ddot, k, p, q, A, model, u_max, k_lin, k_rot, a_lin,
          a_rot, h, steps, rows):
    """
    Every period of every run: eq 20 on the true state, the supply's limit, then eq 9.

    As omp_sim.ideal.simulate does it for one run, period by period and with the same
    functions: the law (omp_control.controller.backstepping_law; k, p, q, A, model: the
    controller's constants), the voltages scaled to the supply by one factor
    (omp_control.controller.scale_to_limit), recorded in ``rows`` (period, run, 16), then the
    plant's RK4 steps with them held (omp_control.dynamics.rk4_hold). One thread: worker
    processes share the cores out (omp_studies.montecarlo).
    """
    n, N = rows.shape[0], rows.shape[1]
    for j in range(N):
        x = (state[j, 0], state[j, 1], state[j, 2], state[j, 3], state[j, 4], state[j, 5])
        for i in range(n):
            u, e_p, e_b, _, _, V2 = backstepping_law(
                (x[0], x[1], x[2]), (x[3], x[4], x[5]), x_r[i], x_r_dot[i], x_r_ddot[i],
                k, p, q, A, model)
            u = scale_to_limit(u, u_max)
            row = rows[i, j]
            for c in range(3):
                row[c], row[3 + c] = x[c], x[3 + c]
                row[6 + c], row[9 + c], row[12 + c] = e_p[c], e_b[c], u[c]
            row[15] = V2
            if i + 1 < n:
                fx, fy, tau = b_times(0.0, u[0], u[1], u[2], k_lin[j], k_rot[j])
                x = rk4_hold(x, fx, fy, tau, a_lin[j], a_rot[j], h, steps)


def simulate_batch(cfgs: Sequence[SimConfig]) -> list[Trajectory]:
    """Run every configuration of ``cfgs`` (``batchable``) at once; a Trajectory each."""
    if not batchable(cfgs):
        raise ValueError('these configurations cannot share a batch (see batchable)')
    cfg = cfgs[0]
    plants = [c.plant_platform for c in cfgs]
    a_lin, a_rot, k_lin, k_rot = (np.array([getattr(p, name) for p in plants])
                                  for name in ('a_lin', 'a_rot', 'k_lin', 'k_rot'))
    state = np.array([c.pose0 + c.velocity0 for c in cfgs], dtype=float)  # (N, 6)
    n = cfg.periods
    t = np.arange(n) * cfg.period
    ref = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t)
    rows = np.empty((n, len(cfgs), 16))
    _loop(state, np.ascontiguousarray(ref.x_r), np.ascontiguousarray(ref.x_r_dot),
          np.ascontiguousarray(ref.x_r_ddot), *make_law(cfg.platform, cfg.params).constants,
          float(cfg.u_max), k_lin, k_rot, a_lin, a_rot, cfg.dt, cfg.substeps, rows)
    return [trajectory(t=t, pose=R[:, 0:3], twist=R[:, 3:6], x_r=ref.x_r, e_p=R[:, 6:9],
                       e_b=R[:, 9:12], u=R[:, 12:15], V2=R[:, 15], platform=plant)
            for R, plant in zip(rows.transpose(1, 0, 2), plants)]
