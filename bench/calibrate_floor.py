"""
Calibrate a real floor's disturbances to the paper's experiment: the study behind paper_floor.

    .venv/bin/python bench/calibrate_floor.py [--runs N] [--duration S]

The backstepping camera loop of the experiment (config/paper_circle.yaml with
config/paper_experiment.yaml, Table 1's gains) on the plant of omp_sim.floor; Nelder-Mead on
the logarithms of the motors' dead-zone, the Coulomb friction, the rollers' ripple and the
gears' backlash (traction mu 0.6, 12 rollers, a floor sloping 0.0005 rad RMS held), against
the squared log-ratios of five figures to the paper's: the largest |e_x|, |e_y|, |e_theta|
after convergence (Figs 13-15) and the widths of the speed and angular speed ranges (Figs
16-17). Prints each run and the best set, to be written into config/paper_floor.yaml.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from omp_control.config import config_from_parameters, load_config  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.metrics import PAPER, trajectory_summary  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

FILES = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']
KNOBS = {'plant.dead_zone': 0.05, 'plant.coulomb': 0.005, 'plant.ripple': 0.02,
         'plant.backlash': 0.02}  # the start [V, N, 1, rad]
HELD = {'plant.mu': 0.6, 'plant.rollers': 12, 'plant.floor_slope': 0.0005}


def figures(params: dict) -> np.ndarray | None:
    """Return max |e_x| [m], |e_y| [m], |e_theta| [rad], speed and rate range widths, or None."""
    r = simulate_components(config_from_parameters(params))
    s = trajectory_summary(r, params)
    err = s['max_abs_error_after_convergence']
    v = s['linear_velocity_range_after_convergence_m_s']
    w = s['angular_velocity_range_after_convergence_rad_s']
    if s['failed'] or err is None or v is None or w is None:
        return None  # the run failed: no figures to set beside the paper's
    return np.array([err['x_m'], err['y_m'], err['theta_rad'], v[1] - v[0], w[1] - w[0]])


def paper() -> np.ndarray:
    band = PAPER['error_band']
    v, w = PAPER['linear_velocity_band_m_s'], PAPER['angular_velocity_band_rad_s']
    return np.array([band['x_m'], band['y_m'], band['theta_rad'], v[1] - v[0], w[1] - w[0]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=40, help='closed-loop runs')
    parser.add_argument('--duration', type=float, default=60.0, help='sim time a run [s]')
    args = parser.parse_args()
    base = {**load_config(FILES).params, **HELD, 'simulation.duration': args.duration}
    target, names = paper(), list(KNOBS)
    seen = []

    def cost(z):
        params = {**base, **{n: float(f'{KNOBS[n] * math.exp(v):.3g}') for n, v in zip(names, z)}}
        ours = figures(params)
        if ours is None:
            ours = np.full(len(target), np.nan)
        J = float(np.sum(np.log(np.maximum(ours, 1e-12) / target) ** 2)) if np.all(
            np.isfinite(ours)) else 1e3
        seen.append((J, {n: params[n] for n in names}, ours))
        print(f'{len(seen):3d} J {J:7.3f}  ' + '  '.join(f'{n[6:]} {params[n]:.3g}' for n in names)
              + '  ->  ' + ' '.join(f'{o / t:.2f}' for o, t in zip(ours, target)), flush=True)
        return J

    z0 = np.zeros(len(names))
    simplex = np.vstack([z0, z0 + math.log(2) * np.eye(len(z0))])
    minimize(cost, z0, method='Nelder-Mead',
             options={'maxfev': args.runs, 'initial_simplex': simplex})
    J, best, ours = min(seen, key=lambda s: s[0])
    print('best', J, best, 'ratios to the paper', np.round(ours / target, 2).tolist())


if __name__ == '__main__':
    main()
