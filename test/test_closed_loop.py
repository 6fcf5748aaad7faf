"""Closed-loop behaviour: the paper's figures, the Lyapunov argument, convergence grids."""

import dataclasses
import math

from helpers import PAPER as PAPER_CONFIG
from helpers import PAPER_PLATFORM, PATHS
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import load_config
from omp_control.controller import BacksteppingController
from omp_control.paths import ReferenceGenerator
from omp_sim.ideal import simulate
from omp_sim.metrics import convergence_time, PAPER, trajectory_summary, window_errors
from omp_sim.trajectory import trajectory
import pytest


@pytest.fixture(scope='module')
def paper_cfg():
    return load_config(PAPER_CONFIG)


@pytest.fixture(scope='module')
def paper_run(paper_cfg):
    result = simulate(paper_cfg)
    return result, trajectory_summary(result, paper_cfg.params)


def test_paper_config_is_one_lap_at_1ms(paper_cfg):
    assert paper_cfg.duration == pytest.approx(2 * math.pi * 0.3 / 0.0127, abs=0.05)
    assert paper_cfg.period == paper_cfg.dt == 1e-3


def test_paper_convergence_time(paper_run):
    _, summary = paper_run
    assert 2.0 <= summary['convergence_time_s'] <= 5.0


def test_paper_steady_wheel_speeds(paper_run):
    _, summary = paper_run
    assert_allclose(
        summary['steady_wheel_speeds_rad_s'], PAPER['steady_wheel_speeds_rad_s'], rtol=0.02)


def test_paper_steady_velocities(paper_run):
    _, summary = paper_run
    assert summary['steady_linear_velocity_m_s'] == pytest.approx(0.0127, rel=0.01)
    assert summary['steady_angular_velocity_rad_s'] == pytest.approx(0.0423, rel=0.01)


def test_paper_run_stays_converged_and_unsaturated(paper_run, paper_cfg):
    result, summary = paper_run
    assert summary['max_abs_error_after_convergence']['x_m'] <= 1e-3
    assert np.abs(result.array('u1', 'u2', 'u3')).max() < paper_cfg.u_max


# V2 may rise by no more than this per 1 ms step: the zero-order hold makes the sampled loop
# differ from eq 23 by O(T^2) per step. Measured on the paper's run: V2 falls at every step.
V2_STEP_TOLERANCE = 1e-12


def test_lyapunov_V2_never_increases_at_1ms(paper_run):
    result, _ = paper_run
    V2 = result.columns['V2']
    assert np.diff(V2).max() <= V2_STEP_TOLERANCE
    assert V2[-1] < 1e-6 * V2[0]


def test_measured_error_rates_match_eq23(paper_run, paper_cfg):
    """Central differences of (e_p, e_b) along the run equal [[-K1, I], [-I, -K2]] (e_p, e_b)."""
    result, _ = paper_run
    E = result.array('e_x', 'e_y', 'e_theta', 'e_b1', 'e_b2', 'e_b3')
    T = paper_cfg.period
    rate = (E[2:] - E[:-2]) / (2 * T)
    M = BacksteppingController(paper_cfg.platform, paper_cfg.K1, paper_cfg.K2).error_dynamics()
    predicted = E[1:-1] @ M.T
    window = slice(0, 5000)  # the first 5 s, where the errors are large
    scale = np.abs(predicted[window]).max(axis=0)
    # ZOH over T = 1 ms and the central difference each contribute O(T) relative error;
    # measured: 1.4e-5 on e_p' and 3.4e-3 on e_b' (a 10 % error in K2 shows as 7.5e-2)
    mismatch = np.abs(rate[window] - predicted[window]).max(axis=0)
    assert np.all(mismatch <= 5e-3 * scale), mismatch / scale


def test_heading_error_is_wrapped_across_laps(paper_cfg):
    """Theta grows without bound on the circle; e_theta stays small after a full turn."""
    cfg = dataclasses.replace(paper_cfg, duration=160.0, period=0.075)
    result = simulate(cfg)
    assert result.columns['theta'][-1] > 2 * math.pi + math.pi / 2
    assert np.abs(result.columns['e_theta'][-200:]).max() < math.radians(1.0)


# --- convergence over grids of start poses -----------------------------------------------

GRID = [(dx, dy, dth) for dx in (-0.05, 0.05) for dy in (-0.04, 0.04) for dth in (-0.3, 0.3)]


@pytest.mark.parametrize('period', [1e-3, 75e-3])
@pytest.mark.parametrize('b_row3', ['eq7', 'eq9b'])
@pytest.mark.parametrize('path_name', sorted(PATHS))
def test_converges_from_a_grid_of_start_poses(paper_cfg, path_name, b_row3, period):
    path = PATHS[path_name]()
    v_R = 0.02  # [m/s]
    s0 = 0.05 * path.length
    start = ReferenceGenerator(path, v_R, s0).at(0.0).x_r
    duration = 15.0
    platform = dataclasses.replace(PAPER_PLATFORM, b_row3=b_row3)
    for dx, dy, dth in GRID:
        cfg = dataclasses.replace(
            paper_cfg,
            platform=platform, plant_platform=platform,
            path=path, v_R=v_R, s0=s0, period=period, duration=duration,
            pose0=(start[0] + dx, start[1] + dy, start[2] + dth),
        )
        result = simulate(cfg)
        e = result.array('e_x', 'e_y', 'e_theta')
        t_c = convergence_time(result.t, e)
        assert t_c is not None and t_c < 10.0, (path_name, (dx, dy, dth), t_c)
        assert np.abs(result.array('u1', 'u2', 'u3')).max() <= cfg.u_max


def test_control_metrics_integrate_the_errors_and_the_voltages():
    """With e = exp(-t): IAE 1, ISE 1/2, ITAE 1; u = 2 V on one wheel: 4 V^2 s a second."""
    from omp_sim.metrics import control_metrics

    t = np.linspace(0.0, 40.0, 40001)
    e = np.stack([np.exp(-t), 2 * np.exp(-t), 0.01 * np.exp(-t)], axis=1)
    u = np.zeros((t.size, 3))
    u[:, 0] = 2.0
    u[t >= 30.0, 1] = 12.0  # the last quarter at the supply
    m = control_metrics(t, e, u, u_max=12.0)
    assert_allclose(list(m['iae'].values()), [1.0, 2.0, 0.01], rtol=1e-6)
    assert_allclose(list(m['ise'].values()), [0.5, 2.0, 0.5e-4], rtol=1e-6)
    assert_allclose(list(m['itae'].values()), [1.0, 2.0, 0.01], rtol=1e-6)
    assert m['energy_v2_s'] == pytest.approx(4.0 * 40.0 + 144.0 * 10.0, rel=1e-4)
    assert m['saturated_share'] == pytest.approx(0.25, abs=1e-4)
    # |e_y| = 2 exp(-t) <= 1 mm from ln(2000) = 7.6 s on
    assert m['converged'] and m['convergence_time_s'] == pytest.approx(math.log(2000), abs=1e-3)
    assert m['max_after_convergence']['y'] == pytest.approx(1e-3, rel=1e-3)
    e[-1] = 0.5  # ends outside the band: not converged, no figures after convergence
    m = control_metrics(t, e, u, u_max=12.0)
    assert not m['converged'] and m['max_after_convergence'] is None


@pytest.mark.parametrize('start, largest, rms', [
    (0.0, [3.0, 4.0], [math.sqrt(14.0 / 3.0), math.sqrt(26.0 / 3.0)]),  # t = 1 has a NaN: out
    (1.5, [3.0, 4.0], [math.sqrt(13.0 / 2.0), math.sqrt(17.0 / 2.0)]),
    (2.5, [3.0, 4.0], [3.0, 4.0]),
])
def test_window_errors_are_the_largest_and_rms_from_the_start(start, largest, rms):
    t = np.array([0.0, 1.0, 2.0, 3.0])
    e = np.array([[1.0, -3.0], [np.nan, 9.0], [2.0, 1.0], [-3.0, 4.0]])
    got = window_errors(t, e, start)
    assert_allclose(got[0], largest)
    assert_allclose(got[1], rms)
    assert window_errors(t, e, 3.5) is None


def test_a_trajectory_takes_its_columns_by_name_only():
    n3 = np.zeros((2, 3))
    with pytest.raises(TypeError):
        trajectory(np.zeros(2), n3, n3, n3, n3, n3, n3, np.zeros(2), PAPER_PLATFORM)
    r = trajectory(t=np.zeros(2), pose=n3, twist=n3, x_r=n3, e_p=n3 + 1.0, e_b=n3, u=n3,
                   V2=np.zeros(2), platform=PAPER_PLATFORM)
    assert_allclose(r.array('e_x', 'e_y', 'e_theta'), n3 + 1.0)
