"""The plant f(t, x, u, params) and its fixed-step RK4 integration."""

import dataclasses
import math

from helpers import EXPERIMENT, PAPER, PAPER_PLATFORM
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import load_config
from omp_control.dynamics import f, Plant, rk4_hold_wheels, saturate, Wheels
from omp_control.errors import ConfigError
from omp_control.model import A_matrix, B_matrix, wheel_rates
from omp_sim.plant import compiled_kernel, PlantSimulator
import pytest
from reference_plant import plain_hold_wheels


def textbook_rk4(x, u, params, dt, steps):
    """Return the classical RK4 scheme on f, written the obvious way (the test oracle)."""
    x = np.array(x, dtype=float)
    for _ in range(steps):
        k1 = np.array(f(0, x, u, params))
        k2 = np.array(f(0, x + dt / 2 * k1, u, params))
        k3 = np.array(f(0, x + dt / 2 * k2, u, params))
        k4 = np.array(f(0, x + dt * k3, u, params))
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize('b_row3', ['eq7', 'eq9b'])
@pytest.mark.parametrize('seed', range(3))
def test_f_is_eq9(b_row3, seed):
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(PAPER_PLATFORM, b_row3=b_row3)
    x, u = rng.normal(size=6), rng.normal(size=3) * 6
    dx = np.array(f(0.0, x, u, params))
    assert_allclose(dx[:3], x[3:])  # x1' = x2
    assert_allclose(dx[3:], A_matrix(params) @ x[3:] + B_matrix(x[2], params) @ u, atol=1e-12)


@pytest.mark.parametrize('b_row3', ['eq7', 'eq9b'])
@pytest.mark.parametrize('dt, steps', [(1e-3, 75), (1e-3, 1), (5e-3, 40)])
def test_advance_is_classical_rk4_of_f(b_row3, dt, steps):
    rng = np.random.default_rng(11)
    params = dataclasses.replace(PAPER_PLATFORM, b_row3=b_row3)
    x0 = (0.2, -0.1, 0.7, 0.05, -0.02, 0.4)
    plant = Plant(params, x0, dt)
    x_ref = np.array(x0)
    for _ in range(5):
        u = tuple(rng.uniform(-12, 12, 3))
        x_ref = textbook_rk4(x_ref, u, params, dt, steps)
        plant.advance(u, steps)
        assert_allclose(plant.x, x_ref, rtol=1e-12, atol=1e-14)
    assert plant.t == pytest.approx(5 * steps * dt)


def test_rk4_is_fourth_order():
    params = PAPER_PLATFORM
    x0, u, T = (0.0, 0.0, 0.0, 0.0, 0.0, 2.0), (3.0, -2.0, 1.0), 1.0
    truth = Plant(params, x0, 1e-4)
    truth.advance(u, 10_000)
    errors = []
    for dt in (0.1, 0.05):
        p = Plant(params, x0, dt)
        p.advance(u, round(T / dt))
        errors.append(np.abs(np.array(p.x) - truth.x).max())
    assert math.log2(errors[0] / errors[1]) == pytest.approx(4.0, abs=0.3)


def test_constant_voltage_reaches_the_friction_limited_velocity():
    """Zero net torque keeps the heading; the velocity settles at -A^-1 B u (eq 9)."""
    params = PAPER_PLATFORM
    u = (2.0, -1.0, -1.0)  # sums to zero: no rotation
    plant = Plant(params, (0, 0, 0.4, 0, 0, 0), 1e-2)
    plant.advance(u, 200_000)  # 2000 s, many time constants 2m/(3 beta) = 300 s
    v_inf = -np.linalg.solve(A_matrix(params), B_matrix(0.4, params) @ u)
    assert_allclose(plant.x[3:], v_inf, rtol=1e-2, atol=1e-9)
    assert plant.x[2] == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize('u, clipped', [
    ((13.0, -20.0, 3.0), (12.0, -12.0, 3.0)), ((12.0, -12.0, 0.0), (12.0, -12.0, 0.0)),
    ((-1e9, 1e9, -11.9), (-12.0, 12.0, -11.9)),
    ((float('nan'), float('inf'), float('-inf')), (0.0, 12.0, -12.0))])
def test_saturate_clips_each_voltage(u, clipped):
    assert saturate(u, 12.0) == clipped


@pytest.mark.parametrize('dt', [0.0, -1e-3, float('nan')])
def test_bad_step_is_rejected(dt):
    with pytest.raises(ConfigError, match='dt'):
        Plant(PAPER_PLATFORM, (0,) * 6, dt)


def step_by_step(plant, u, steps, angles):
    """Return the wheel angles after ``steps`` single steps, the trapezoid on eq 4 between."""
    angles = list(angles)
    w0 = wheel_rates(plant.x[2], *plant.x[3:], plant.params)
    for _ in range(steps):
        x = plant.advance(u, 1)
        w1 = wheel_rates(x[2], x[3], x[4], x[5], plant.params)
        for i in range(3):
            angles[i] += 0.5 * (w0[i] + w1[i]) * plant.dt
        w0 = w1
    return tuple(angles)


@pytest.mark.parametrize('kernel', ['interpreted', 'compiled'])
def test_the_period_with_its_wheel_angles_is_its_steps_one_by_one_to_the_last_bit(kernel):
    """rk4_hold_wheels, as it is or by numba, takes the same steps as a single step at a time."""
    if kernel == 'compiled':
        pytest.importorskip('numba')
    run = rk4_hold_wheels if kernel == 'interpreted' else compiled_kernel()
    assert (run is rk4_hold_wheels) == (kernel == 'interpreted')
    rng = np.random.default_rng(4)
    x0 = (0.3, 0.01, 1.6, 0.001, 0.012, 0.04)
    fast, slow = Plant(PAPER_PLATFORM, x0, 1e-3), Plant(PAPER_PLATFORM, x0, 1e-3)
    angles = expected = (0.1, -0.2, 0.3)
    for steps in (75, 1, 40, 75):
        u = tuple(rng.uniform(-12.0, 12.0, 3))
        angles = fast.advance_wheels(u, steps, angles, run)
        expected = step_by_step(slow, u, steps, expected)
        assert fast.x == slow.x and angles == expected
    assert fast.steps == slow.steps == 191


@pytest.mark.parametrize('kernel', ['interpreted', 'compiled'])
@pytest.mark.parametrize('steps', [0, 1, 2, 75])
@pytest.mark.parametrize('x0', [
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # at rest at the origin
    (0.3, 0.0, 1.5707963267948966, 0.0, 0.0, 0.0),  # at rest on the paper's circle
    (0.45, -0.2, -2.9, 0.08, -0.05, 1.3),  # off the path, moving and turning
    (-1.2, 3.4, 40.0, -0.3, 0.2, -6.0),  # many turns of heading, fast
])
def test_the_fused_period_is_its_plain_steps_to_the_last_bit(kernel, steps, x0):
    """rk4_hold_wheels, interpreted or compiled, has the plain loop's every bit."""
    if kernel == 'compiled':
        pytest.importorskip('numba')
    run = rk4_hold_wheels if kernel == 'interpreted' else compiled_kernel()
    rng = np.random.default_rng(steps)
    for wheels in (Wheels(PAPER_PLATFORM.L, PAPER_PLATFORM.r), Wheels(0.11, 0.05)):
        for u in ((0.0, 0.0, 0.0), tuple(rng.uniform(-12.0, 12.0, 3))):
            drive = Plant(PAPER_PLATFORM, x0)._drive(u)
            args = (*drive, -0.002, -0.015, 1e-3, steps, wheels, (0.1, -0.2, 7.0))
            x, angles = run(x0, *args)
            assert (tuple(x), tuple(angles)) == plain_hold_wheels(x0, *args)


def test_the_simulator_on_the_compiled_period_reads_as_on_the_interpreted_one():
    pytest.importorskip('numba')
    cfg = load_config([PAPER, EXPERIMENT])
    sims = PlantSimulator(cfg), PlantSimulator(cfg, compiled_kernel())
    for u in ((1.0, -2.0, 0.5), (0.0, 0.0, 0.0), (6.0, 3.0, -4.0)):
        a, b = (sim.frame() for sim in sims)
        assert a.pose == b.pose and a.encoder_angles == b.encoder_angles
        assert np.array_equal(a.image, b.image)
        for sim in sims:
            sim.advance(u)
    assert sims[0].wheel_angles == sims[1].wheel_angles and sims[0].plant.x == sims[1].plant.x
