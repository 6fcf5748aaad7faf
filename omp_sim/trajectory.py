"""
A run's time series, one row per control period: what every loop, a bag and a CSV yield.

``Trajectory`` is built by ``trajectory(...)`` from per-period records (the offline loops'
rows, a bag's messages) in one place, so every source has the same columns in the same
order; ``true_errors`` is the one computation of the path-following errors from the true
pose; ``periods`` is the one stepping loop with its progress reports.

Columns (SI units, radians), in the order of CSV_COLUMNS: t; the true pose x, y, theta; the
reference x_r, y_r, theta_r; the errors e_x, e_y, e_theta; e_b1..e_b3 (eq 11); the wheel
speeds w1..w3 (eq 4, from the true twist); the applied voltages u1..u3; V2 (eq 16). Runs
of the graph's components add MEASURED_COLUMNS: what the master measured and commanded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator
import warnings

import numpy as np
from omp_control.config import SimConfig
from omp_control.errors import ConfigError
from omp_control.model import (platform_velocity, PlatformParams, wheel_speeds, wrap_angle)
from omp_control.paths import closest_along, ReferenceGenerator, ReferencePath

#: Columns of trajectory.csv, in order (SI units, radians).
CSV_COLUMNS = (
    't', 'x', 'y', 'theta', 'x_r', 'y_r', 'theta_r', 'e_x', 'e_y', 'e_theta',
    'e_b1', 'e_b2', 'e_b3', 'w1', 'w2', 'w3', 'u1', 'u2', 'u3', 'V2',
)
#: What the master measured (e_p by eq 25; NaN while stopped), whether the camera saw the
#: line (1/0), what it commanded before the servos ([V], or [rad/s] in velocity mode), and
#: its estimate of the arc length of the line's point nearest the platform ([m]; camera mode,
#: NaN with ground truth: omp_control.along_track).
MEASURED_COLUMNS = ('e_x_meas', 'e_y_meas', 'e_theta_meas', 'line_found', 'cmd1', 'cmd2', 'cmd3',
                    's_est')

Progress = Callable[[float], None]


@dataclass(frozen=True)
class Trajectory:
    """One run, one row per control period; ``columns`` maps each column name to an array."""

    columns: dict[str, np.ndarray]
    platform: PlatformParams  # the plant's, for the velocity from the wheel speeds

    @property
    def t(self) -> np.ndarray:
        return self.columns['t']

    def array(self, *names: str) -> np.ndarray:
        """Return the named columns stacked as an (N, len(names)) array."""
        return np.stack([self.columns[n] for n in names], axis=-1)

    def velocity(self) -> np.ndarray:
        """Platform velocity q_C' (N, 3) from the wheel speeds by eq 6 [m/s, m/s, rad/s]."""
        return platform_velocity(
            self.array('w1', 'w2', 'w3'), self.columns['theta'], self.platform)

    def write_csv(self, path: str | Path) -> None:
        """trajectory.csv: a header (CSV_COLUMNS, then any extra columns), one row per period."""
        names = list(self.columns)
        np.savetxt(path, self.array(*names), fmt='%.10g', delimiter=',', header=','.join(names),
                   comments='')

    @classmethod
    def read_csv(cls, path: str | Path, platform: PlatformParams) -> 'Trajectory':
        """
        Return a trajectory.csv read back.

        ConfigError (field RUN) if it is unreadable or lacks a column.
        """
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')  # an empty file: said below
                data = np.genfromtxt(path, delimiter=',', names=True)
        except IndexError:  # numpy's word for a file with no line at all
            raise ConfigError('RUN', f'{path} is empty') from None
        except (OSError, ValueError) as err:
            raise ConfigError('RUN', f'cannot read {path}: {err}') from None
        missing = [c for c in CSV_COLUMNS if data.dtype.names is None or c not in data.dtype.names]
        if missing:
            raise ConfigError('RUN', f'{path} has no column {missing[0]}')
        if data.size == 0:
            raise ConfigError('RUN', f'{path} has a header but no rows')
        return cls({n: np.atleast_1d(data[n]) for n in data.dtype.names}, platform)


def trajectory(*, t, pose, twist, x_r, e_p, e_b, u, V2, platform: PlatformParams,
               measured: dict[str, np.ndarray] | None = None) -> Trajectory:
    """
    Return the columns of per-period records, each given by name: arrays of N rows.

    t (N,) [s]; pose, twist, x_r, e_p, e_b, u (N, 3); V2 (N,); ``measured`` more columns.

    The twist is the true one in the global frame [m/s, m/s, rad/s]; the wheel speeds follow
    from it by eq 4 with the plant's platform.
    """
    pose, twist = np.asarray(pose, float), np.asarray(twist, float)
    w = wheel_speeds(twist, pose[:, 2], platform)
    values = [t, *pose.T, *np.asarray(x_r).T, *np.asarray(e_p).T, *np.asarray(e_b).T, *w.T,
              *np.asarray(u).T, V2]
    columns = dict(zip(CSV_COLUMNS, values))
    columns.update(measured or {})
    return Trajectory(columns, platform)


def path_following_errors(path: ReferencePath, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Nearest path point (x_r, y_r, theta_r) and error (pose - it, heading wrapped) per row.

    Followed from row to row, so that through a crossing it is on the platform's branch.
    """
    s = closest_along(path, pose[:, 0], pose[:, 1], pose[:, 2])
    g = path.sample(s)
    ref = np.stack([g.x, g.y, np.unwrap(g.heading)], axis=1)
    err = pose - ref
    err[:, 2] = wrap_angle(err[:, 2])
    return ref, err


def true_errors(cfg: SimConfig, t: np.ndarray, pose: np.ndarray,
                reference=None) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the reference and the true errors of a run of the graph's master, per row.

    Against the reference the master follows: the reference moving at v_R in time for the
    ground-truth and odometry sources (trajectory tracking; ``reference``, anything with
    ``at(t)``, if it was not the configured path's, as after a path on /plan), the path's
    nearest point for the camera (path following).
    """
    if cfg.params['master.error_source'] != 'camera':
        if reference is None:
            x_r = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t).x_r
        else:  # at(t) one time after the other, as the master asked it
            x_r = np.array([reference.at(float(ti)).x_r for ti in t])
        err = pose - x_r
        err[:, 2] = wrap_angle(err[:, 2])
        return x_r, err
    return path_following_errors(cfg.path, pose)


def periods(count: int, progress: Progress | None = None) -> Iterator[int]:
    """0 .. count - 1, reporting the fraction done to ``progress`` a hundred times a run."""
    report_every = max(1, count // 100)
    for k in range(count):
        yield k
        if progress is not None and k % report_every == 0:
            progress(k / count)
    if progress is not None:
        progress(1.0)
