"""
The paper's simulation: reference, controller (controller.law) and plant in one process.

The controller runs every ``period`` seconds on the true state; its output, scaled down as a
whole where a wheel would pass the supply, is held (zero-order hold) while the plant
integrates ``period / dt`` RK4 steps. One row is recorded per control step: the state at t_k,
the reference at t_k, the errors and voltages computed at t_k (the voltages are those
actually applied over [t_k, t_k + period), after the scaling).
"""

from __future__ import annotations

from array import array

import numpy as np
from omp_control.config import SimConfig
from omp_control.controller import scale_to_limit
from omp_control.laws import make_law
from omp_control.paths import ReferenceGenerator
from omp_sim.floor import make_plant
from omp_sim.trajectory import periods, Progress, Trajectory, trajectory

ROW = 16  # numbers recorded per period: state (6), e_p (3), e_b (3), applied u (3), V2


def simulate(cfg: SimConfig, progress: Progress | None = None) -> Trajectory:
    """
    Run the closed loop of ``cfg`` from t = 0 to cfg.duration.

    ``progress``, if given, is called with the fraction done (0 to 1) a hundred times a run.
    """
    controller = make_law(cfg.platform, cfg.params)  # controller.law
    plant = make_plant(cfg)  # eq 9, or with the floor's disturbances
    n = cfg.periods
    t = np.arange(n) * cfg.period
    # the reference depends on time only: compute it for every step at once
    ref = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t)
    x_r, x_r_dot, x_r_ddot = ref.x_r.tolist(), ref.x_r_dot.tolist(), ref.x_r_ddot.tolist()
    rows = array('d')
    for k in periods(n, progress):
        x = plant.x
        step = controller.compute(x[:3], x[3:], x_r[k], x_r_dot[k], x_r_ddot[k])
        u = scale_to_limit(step.u, cfg.u_max)
        rows.extend(x + step.e_p + step.e_b + u)
        rows.append(step.V2)
        if k + 1 < n:
            plant.advance(u, cfg.substeps)
    R = np.frombuffer(rows, dtype=float).reshape(n, ROW)
    return trajectory(
        t=t, pose=R[:, 0:3], twist=R[:, 3:6], x_r=ref.x_r, e_p=R[:, 6:9], e_b=R[:, 9:12],
        u=R[:, 12:15], V2=R[:, 15], platform=cfg.plant_platform)
