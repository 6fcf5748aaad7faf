"""Wheel odometry (eqs 4-6 by dead reckoning), /odom's source and the master's /cmd_vel twist."""

import math

from helpers import EXPERIMENT, PAPER, PAPER_PLATFORM
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import config_from_parameters, load_config, read_parameters
from omp_control.dynamics import Plant
from omp_control.errors import ConfigError
from omp_control.master import BacksteppingMaster
from omp_control.model import wheel_rates, world_to_body
from omp_control.odometry import WheelOdometry
from omp_sim.components import simulate_components
from omp_sim.plant import PlantSimulator
import pytest


def dead_reckon(twist_of_t, pose0, h, n):
    """Feed WheelOdometry the exact wheel angles of a body twist held over each interval."""
    odo = WheelOdometry(PAPER_PLATFORM, pose0)
    angles, pose = np.zeros(3), np.array(pose0, float)
    for k in range(n):
        v_body = np.asarray(twist_of_t(k * h))
        # the exact motion under a body twist held for h: an arc
        sub = 1000
        for _ in range(sub):
            c, s = math.cos(pose[2]), math.sin(pose[2])
            q = np.array([c * v_body[0] - s * v_body[1], s * v_body[0] + c * v_body[1],
                          v_body[2]])
            angles += np.array(wheel_rates(pose[2], *q, PAPER_PLATFORM)) * h / sub
            pose += q * h / sub
        odo.update(angles, h)
    return np.array(odo.pose), pose, odo


@pytest.mark.parametrize('twist, tol', [
    ((0.02, 0.0, 0.0), 1e-9),      # straight ahead: exact
    ((0.0, -0.01, 0.0), 1e-9),     # sideways: exact
    ((0.0127, 0.0, 0.0423), 1e-6),  # the paper's circle: an arc, second order
    ((0.01, 0.005, -0.2), 1e-5),   # turning fast while crabbing
])
def test_dead_reckoning_follows_the_wheels(twist, tol):
    got, true, odo = dead_reckon(lambda t: twist, (0.35, -0.03, 1.761), 0.075, 200)
    assert_allclose(got[:2], true[:2], atol=tol)
    assert abs(math.remainder(got[2] - true[2], 2 * math.pi)) < tol
    assert_allclose(world_to_body(got[2], *odo.twist[:2]), twist[:2], atol=1e-9)
    assert odo.twist[2] == pytest.approx(twist[2], abs=1e-12)


def test_odometry_refuses_a_zero_interval():
    with pytest.raises(ValueError, match='interval'):
        WheelOdometry(PAPER_PLATFORM, (0, 0, 0)).update((0.1, 0.1, 0.1), 0.0)


def paper_lap(**overrides):
    return config_from_parameters(
        {**read_parameters([PAPER, EXPERIMENT]), 'simulation.duration': 30.0, **overrides})


def test_the_plants_odometry_starts_true_and_drifts_with_the_floor():
    """Exact but for whole encoder counts on eq 9; a real floor's rollers and play drift it."""
    drift = {}
    rough = {'plant.ripple': 0.04, 'plant.backlash': 0.02, 'plant.mu': 0.6}
    for name, floor in {'eq 9': {}, 'rough': rough}.items():
        sim = PlantSimulator(paper_lap(**floor))
        first = sim.frame()
        assert first.odom_pose == tuple(first.pose)
        assert first.odom_twist == (0.0, 0.0, 0.0)
        for _ in range(200):
            sim.advance((0.02, -0.01, 0.016))
            f = sim.frame()
        assert f.odom_pose != tuple(f.pose)
        assert sim.frame().odom_pose == f.odom_pose  # a frame sent again moves nothing
        drift[name] = np.hypot(*np.subtract(f.odom_pose[:2], f.pose[:2]))
    assert drift['eq 9'] < 1e-4  # [m] whole counts, over 15 s and 0.6 m
    assert drift['rough'] > 10 * drift['eq 9']


def test_the_master_on_wheel_odometry_holds_the_circle():
    cfg = paper_lap(**{'master.error_source': 'odometry'})
    r = simulate_components(cfg)
    late = r.t >= 15.0
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[late]).max(axis=0)
    assert err[0] < 1e-4 and err[1] < 1e-4 and err[2] < math.radians(0.05)
    # and it is the odometry it acts on, not the ground truth
    truth = simulate_components(paper_lap(**{'master.error_source': 'ground_truth'}))
    assert np.abs(r.columns['x'] - truth.columns['x']).max() > 1e-7


STATE = ((0.35, -0.03, 1.761), (0.004, -0.002, 0.03))  # pose, twist


@pytest.mark.parametrize('mode', ['off', 'alpha', 'reached'])
def test_the_master_s_twist_for_cmd_vel(mode):
    cfg = config_from_parameters({**read_parameters(PAPER), 'master.cmd_vel': mode})
    out = BacksteppingMaster(cfg).from_pose(0.5, *STATE)
    theta = STATE[0][2]
    if mode == 'off':
        assert out.twist == (0.0, 0.0, 0.0)
        return
    if mode == 'alpha':
        a = out.step.alpha
        expected = (*world_to_body(theta, a[0], a[1]), a[2])
    else:
        x = Plant(cfg.platform, (0.0, 0.0, theta, *STATE[1]), cfg.dt).advance(
            out.command, cfg.substeps)
        expected = (*world_to_body(x[2], x[3], x[4]), x[5])
        assert out.twist != pytest.approx(world_to_body(theta, *out.step.alpha[:2]) + (0,))
    assert_allclose(out.twist, expected, rtol=1e-9, atol=1e-15)


def test_a_stopped_master_asks_a_twist_base_for_rest():
    cfg = config_from_parameters({**read_parameters(PAPER), 'master.cmd_vel': 'alpha'})
    assert BacksteppingMaster(cfg).stopped('line lost', (0.1, 0.2, 0.3)).twist == (0.0,) * 3


def test_an_unknown_cmd_vel_or_error_source_is_refused_by_name():
    for field, value in (('master.cmd_vel', 'twist'), ('master.error_source', 'gps')):
        with pytest.raises(ConfigError, match=field.replace('.', r'\.')):
            config_from_parameters({**read_parameters(PAPER), field: value})
    assert load_config(PAPER).params['master.cmd_vel'] == 'off'
