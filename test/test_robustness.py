"""
Robustness of the control.

Every case of omp_studies.robustness, offline with the graph's components and the camera; the graph
itself on two of them.
"""

import math

from helpers import EXPERIMENT, PAPER
import numpy as np
from omp_control.config import config_from_parameters, read_parameters
from omp_sim.components import simulate_components
from omp_sim.metrics import trajectory_summary
from omp_studies.robustness import BOUND, case_metrics, CASES
import pytest

DURATION = 40.0  # [s]


def case_config(case, duration=DURATION):
    return config_from_parameters(
        {**read_parameters([PAPER, EXPERIMENT]), 'simulation.duration': duration, **case.overrides}
    )


@pytest.mark.parametrize('case', [c for c in CASES if c.bounded], ids=lambda c: c.name)
def test_case_stays_in_the_convergence_band_and_the_limits(case):
    cfg = case_config(case)
    result = simulate_components(cfg)
    f = case_metrics(result)
    assert f.within(BOUND), (case.name, f.max_error)
    assert f.max_command <= cfg.u_max
    assert np.abs(result.array('u1', 'u2', 'u3')).max() <= cfg.u_max


def test_the_cases_do_differ():
    """
    The overrides reach the plant and the sensors.

    A compass error moves the measured e_p but not the path: eq 25 turns (e1, e2) into the world by
    theta_C and B(theta_C) of eq 20 turns the law back, so the loop runs in the platform's frame
    and the heading cancels.
    """
    nominal = simulate_components(case_config(CASES[0], 15.0))
    for name in ('plant m +30%', 'plant r -5%', 'sensor delay 1 period'):
        case = next(c for c in CASES if c.name == name)
        other = simulate_components(case_config(case, 15.0))
        assert np.abs(other.array('x', 'y') - nominal.array('x', 'y')).max() > 1e-6, name
    biased = simulate_components(case_config(next(c for c in CASES if 'bias' in c.name), 15.0))
    assert np.abs(biased.columns['e_x_meas'] - nominal.columns['e_x_meas']).max() > 1e-4
    assert np.abs(biased.array('x', 'y') - nominal.array('x', 'y')).max() < 1e-12


def test_two_periods_of_latency_fail_safe():
    """
    The unbounded case: the loop oscillates and loses the line, again and again.

    Every time, after master.line_lost_frames frames without it, the master stops (a controlled
    stop); no command ever passes the limit; the run ends at rest, and failed.
    """
    case = next(c for c in CASES if not c.bounded)
    cfg = case_config(case, 60.0)
    result = simulate_components(cfg)
    f = case_metrics(result)
    assert not f.within(BOUND)
    assert math.isfinite(f.max_command) and f.max_command <= cfg.u_max
    lost = result.columns['line_found'] == 0.0
    m = cfg.params['master.line_lost_frames']
    # the m-th frame in a row without the line
    run_of_m = np.convolve(lost, np.ones(m), 'full')[:len(lost)] == m
    assert run_of_m.sum() >= 3
    assert np.all(np.isnan(result.columns['e_x_meas'][run_of_m]))  # stopped: the law not run
    summary = trajectory_summary(result, cfg.params)
    assert summary['failed'] and summary['stops'][-1]['rest_s'] is not None
    v = result.velocity()[-1]
    assert math.hypot(v[0], v[1]) < cfg.params['master.rest_speed'] * 2


def test_latency_compensation_sees_the_platform_of_now():
    """
    Predict across 2 periods of sensor latency: the master's e_p stays near the true one.

    Its e_p (on its prediction) stays near the true e_p of the period it acts in (0.35 mm
    undelayed, 1.3 mm predicted: its reference moves at v_R while the platform, still
    converging, does not); without the compensation it is off by 13 mm.
    """
    def gap(overrides):
        r = simulate_components(config_from_parameters({**read_parameters([PAPER, EXPERIMENT]),
                                                        'simulation.duration': 8.0, **overrides}))
        early = (r.t >= 0.5) & (r.t <= 4.0)  # while the errors still move
        return np.abs(r.array('e_x_meas', 'e_y_meas') - r.array('e_x', 'e_y'))[early].max()

    undelayed = gap({})
    compensated = gap({'sensors.delay_periods': 2, 'master.latency_periods': 2})
    late = gap({'sensors.delay_periods': 2})
    assert compensated <= 5 * undelayed and late >= 5 * compensated, (undelayed, compensated, late)


def test_latency_compensation_needs_voltage_mode():
    from omp_control.errors import ConfigError
    from omp_control.master import BacksteppingMaster

    cfg = config_from_parameters(
        {
            **read_parameters([PAPER, EXPERIMENT]),
            'master.latency_periods': 1,
            'servo.mode': 'velocity',
        }
    )
    with pytest.raises(ConfigError) as err:
        BacksteppingMaster(cfg)
    assert err.value.field == 'master.latency_periods'
