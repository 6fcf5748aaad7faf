"""Offline closed-loop simulation: reference, backstepping controller and plant in one process.

The controller runs every ``period`` seconds on the true state; its output, scaled down as a
whole where a wheel would pass the supply, is held (zero-order hold) while the plant
integrates ``period / dt`` RK4 steps. One row is recorded per
control step: the state at t_k, the reference at t_k, the errors and voltages computed at
t_k (the voltages are those actually applied over [t_k, t_k + period), after the scaling).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Callable

import numpy as np

from omp_control.controller import BacksteppingController, scale_to_limit
from omp_control.model import PlatformParams, platform_velocity, wheel_speeds
from omp_control.paths import ReferenceGenerator
from omp_control.config import SimConfig
from omp_sim.plant import Plant

#: Columns of trajectory.csv, in order (SI units, radians).
CSV_COLUMNS = (
    "t", "x", "y", "theta", "x_r", "y_r", "theta_r", "e_x", "e_y", "e_theta",
    "e_b1", "e_b2", "e_b3", "w1", "w2", "w3", "u1", "u2", "u3", "V2",
)


@dataclass(frozen=True)
class SimResult:
    """One run, one row per control step; ``columns`` maps each CSV column to an array."""

    columns: dict[str, np.ndarray]
    platform: PlatformParams

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    def array(self, *names: str) -> np.ndarray:
        """The named columns stacked as an (N, len(names)) array."""
        return np.stack([self.columns[n] for n in names], axis=-1)

    def velocity(self) -> np.ndarray:
        """Platform velocity q_C' (N, 3) from the wheel speeds by eq 6 [m/s, m/s, rad/s]."""
        return platform_velocity(self.array("w1", "w2", "w3"), self.columns["theta"], self.platform)

    def write_csv(self, path: str | FsPath) -> None:
        """trajectory.csv: a header (CSV_COLUMNS, then any extra columns), one row per step."""
        names = list(self.columns)
        np.savetxt(path, self.array(*names), fmt="%.10g", delimiter=",", header=",".join(names), comments="")


def simulate(cfg: SimConfig, progress: Callable[[float], None] | None = None) -> SimResult:
    """Run the closed loop of ``cfg`` from t = 0 to cfg.duration.

    ``progress``, if given, is called with the fraction done (0 to 1) a hundred times a run.
    """
    controller = BacksteppingController(cfg.platform, cfg.K1, cfg.K2)
    plant = Plant(cfg.plant_platform, cfg.pose0 + cfg.velocity0, cfg.dt)
    n_steps = int(np.floor(cfg.duration / cfg.period + 1e-9)) + 1
    t = np.arange(n_steps) * cfg.period
    # the reference depends on time only: compute it for every step at once
    ref = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t)
    x_r, x_r_dot, x_r_ddot = ref.x_r.tolist(), ref.x_r_dot.tolist(), ref.x_r_ddot.tolist()

    # one flat row per step: state (6), e_p (3), e_b (3), applied u (3), V2
    rows = array("d")
    substeps, u_max, report_every = cfg.substeps, cfg.u_max, max(1, n_steps // 100)
    for k in range(n_steps):
        x = plant.x
        step = controller.compute(x[:3], x[3:], x_r[k], x_r_dot[k], x_r_ddot[k])
        u = scale_to_limit(step.u, u_max)
        rows.extend(x + step.e_p + step.e_b + u)
        rows.append(step.V2)
        if k + 1 < n_steps:
            plant.advance(u, substeps)
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
    if progress is not None:
        progress(1.0)

    R = np.frombuffer(rows, dtype=float).reshape(n_steps, 16)
    w = wheel_speeds(R[:, 3:6], R[:, 2], cfg.plant_platform)
    cols = [t, R[:, 0], R[:, 1], R[:, 2], *ref.x_r.T, *R[:, 6:9].T, *R[:, 9:12].T, *w.T, *R[:, 12:15].T, R[:, 15]]
    return SimResult(columns=dict(zip(CSV_COLUMNS, cols)), platform=cfg.plant_platform)
