"""The backstepping law (eqs 10-23) against a literal numpy transcription of the paper."""

import dataclasses
import math

from helpers import PAPER_PLATFORM
import numpy as np
from numpy.testing import assert_allclose
from omp_control.controller import BacksteppingController, gain_matrix, scale_to_limit
from omp_control.dynamics import f
from omp_control.errors import ConfigError
from omp_control.model import A_matrix, B_inv, B_matrix
import pytest

K1, K2 = [1.2, 1.2, 1.9], [4.3346, 4.3346, 4.9617]  # Table 1


def random_spd(rng):
    Q = rng.normal(size=(3, 3))
    return Q @ Q.T + 0.5 * np.eye(3)


def paper_law(params, K1, K2, x1, x2, x_r, x_r_dot, x_r_ddot):
    """Eqs 10, 12, 11 and 20 exactly as printed, with numpy matrices."""
    K1, K2 = np.asarray(K1), np.asarray(K2)
    e_p = np.asarray(x1) - np.asarray(x_r)
    e_p[2] = math.remainder(e_p[2], 2 * math.pi)
    alpha = -K1 @ e_p + x_r_dot
    e_b = np.asarray(x2) - alpha
    A = A_matrix(params)
    u = B_inv(x1[2], params) @ (
        K1 @ x_r_dot + x_r_ddot - e_p - A @ x2 - K1 @ e_b - K1 @ alpha - K2 @ e_b)
    return u, e_p, e_b, alpha


def random_case(rng):
    return (
        rng.normal(size=3) * [0.3, 0.3, 2], rng.normal(size=3) * 0.1,
        rng.normal(size=3) * [0.3, 0.3, 2], rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.01)


@pytest.mark.parametrize('b_row3', ['eq7', 'eq9b'])
@pytest.mark.parametrize('diagonal_gains', [True, False])
@pytest.mark.parametrize('seed', range(3))
def test_compute_equals_the_printed_law(b_row3, diagonal_gains, seed):
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(PAPER_PLATFORM, b_row3=b_row3)
    k1, k2 = (np.diag(K1), np.diag(K2)) if diagonal_gains else (random_spd(rng), random_spd(rng))
    ctl = BacksteppingController(params, k1, k2)
    for _ in range(25):
        case = random_case(rng)
        step = ctl.compute(*case)
        u, e_p, e_b, alpha = paper_law(params, k1, k2, *case)
        assert_allclose(step.u, u, rtol=1e-10, atol=1e-12)
        assert_allclose(step.e_p, e_p, atol=1e-15)
        assert_allclose(step.e_b, e_b, atol=1e-14)
        assert_allclose(step.alpha, alpha, atol=1e-14)
        assert step.V1 == pytest.approx(0.5 * e_p @ e_p, rel=1e-12)
        assert step.V2 == pytest.approx(0.5 * e_p @ e_p + 0.5 * e_b @ e_b, rel=1e-12)


@pytest.mark.parametrize('b_row3', ['eq7', 'eq9b'])
@pytest.mark.parametrize('seed', range(4))
def test_closed_loop_derivatives_are_eq22_and_eq21(b_row3, seed):
    """
    Hold eqs 21 and 22 on the model under eq 20's u.

    e_b' = -e_p - K2 e_b and V2' = -e_p' K1 e_p - e_b' K2 e_b.
    """
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(PAPER_PLATFORM, b_row3=b_row3)
    k1, k2 = random_spd(rng), random_spd(rng)
    ctl = BacksteppingController(params, k1, k2)
    x1, x2, x_r, x_r_dot, x_r_ddot = random_case(rng)
    step = ctl.compute(x1, x2, x_r, x_r_dot, x_r_ddot)
    x_dot = np.array(f(0.0, np.concatenate([x1, x2]), step.u, params))
    e_p, e_b = np.array(step.e_p), np.array(step.e_b)
    e_p_dot = x_dot[:3] - x_r_dot  # eq 13
    alpha_dot = -k1 @ e_p_dot + x_r_ddot
    e_b_dot = x_dot[3:] - alpha_dot  # eq 17
    assert_allclose(e_p_dot, e_b - k1 @ e_p, atol=1e-12)  # eq 13
    assert_allclose(e_b_dot, -e_p - k2 @ e_b, atol=1e-10)  # eq 22
    V2_dot = e_p @ e_p_dot + e_b @ e_b_dot
    assert V2_dot == pytest.approx(-e_p @ k1 @ e_p - e_b @ k2 @ e_b, rel=1e-9)
    assert V2_dot <= 0.0


def test_error_dynamics_is_eq23_and_stable():
    ctl = BacksteppingController(PAPER_PLATFORM, K1, K2)
    M = ctl.error_dynamics()
    assert_allclose(M[:3, :3], -np.diag(K1))
    assert_allclose(M[:3, 3:], np.eye(3))
    assert_allclose(M[3:, :3], -np.eye(3))
    assert_allclose(M[3:, 3:], -np.diag(K2))
    assert np.linalg.eigvals(M).real.max() < 0


@pytest.mark.parametrize('offset', [2 * math.pi, -2 * math.pi, 4 * math.pi])
def test_heading_error_is_wrapped(offset):
    ctl = BacksteppingController(PAPER_PLATFORM, K1, K2)
    args = {'x2': (0, 0, 0), 'x_r': (0, 0, 0.5), 'x_r_dot': (0, 0, 0), 'x_r_ddot': (0, 0, 0)}
    near = ctl.compute(x1=(0.01, 0, 0.6), **args)
    far = ctl.compute(x1=(0.01, 0, 0.6 + offset), **args)
    assert far.e_p[2] == pytest.approx(0.1, abs=1e-12)
    assert_allclose(far.u, near.u, atol=1e-9)


def test_at_rest_on_the_reference_only_feedforward_remains():
    """Zero error on a straight line at constant speed: u only balances the friction A x2."""
    params = PAPER_PLATFORM
    ctl = BacksteppingController(params, K1, K2)
    v = np.array([0.02, 0.0, 0.0])
    step = ctl.compute((0.1, 0.0, 0.3), v, (0.1, 0.0, 0.3), v, (0, 0, 0))
    assert_allclose(step.e_p, 0, atol=0)
    assert_allclose(step.e_b, 0, atol=1e-18)
    assert_allclose(B_matrix(0.3, params) @ step.u, -A_matrix(params) @ v, atol=1e-15)


@pytest.mark.parametrize(
    'value, reason',
    [
        ([1.0, -1.0, 1.0], 'positive definite'),
        ([1.0, 0.0, 1.0], 'positive definite'),
        ([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], 'symmetric'),
        ([[1, 2, 0], [2, 1, 0], [0, 0, 1]], 'positive definite'),
        ([1.0, float('nan'), 1.0], 'finite'),
        ([1.0, float('inf'), 1.0], 'finite'),
        ([1.0, 1.0], '3 numbers'),
        ('fast', '3 numbers'),
    ],
)
def test_gains_must_be_symmetric_positive_definite(value, reason):
    with pytest.raises(ConfigError, match=reason) as err:
        gain_matrix(value, 'K2')
    assert err.value.field == 'K2'


@pytest.mark.parametrize('u', [(20.0, -5.0, 3.0), (-30.0, 30.0, 1.0), (12.5, 1.0, -2.0)])
@pytest.mark.parametrize('theta', [0.0, 1.3, -2.2])
def test_saturation_keeps_the_direction_of_the_acceleration(u, theta):
    params = PAPER_PLATFORM
    scaled = scale_to_limit(u, 12.0)
    assert max(abs(v) for v in scaled) == pytest.approx(12.0)
    a, b = B_matrix(theta, params) @ np.array(u), B_matrix(theta, params) @ np.array(scaled)
    assert_allclose(b / np.linalg.norm(b), a / np.linalg.norm(a), atol=1e-12)  # same direction
    clipped = np.clip(u, -12, 12)  # what clipping each wheel alone would do: a turned direction
    c = B_matrix(theta, params) @ clipped
    assert np.linalg.norm(c / np.linalg.norm(c) - a / np.linalg.norm(a)) > 1e-3


@pytest.mark.parametrize(
    'u, expected',
    [
        ((1.0, -2.0, 3.0), (1.0, -2.0, 3.0)),
        ((1.0, float('nan'), 0.0), (0.0, 0.0, 0.0)),
        ((float('inf'), 1.0, 0.0), (0.0, 0.0, 0.0)),
    ],
)
def test_saturation_leaves_small_commands_and_stops_on_nan(u, expected):
    assert scale_to_limit(u, 12.0) == expected


@pytest.mark.parametrize('u', [(-24.515934065934065, 12.269820806921356, 12.87413523703469),
                               (1e308, -3e307, 2.0), (-7.3, 0.1, 7.2999999)])
@pytest.mark.parametrize('limit', [12.0, 20.0, 0.3])
def test_saturation_never_passes_the_limit_by_rounding(u, limit):
    scaled = scale_to_limit(u, limit)
    assert max(abs(v) for v in scaled) <= limit  # exactly: a driver rejects 12.000000000000002 V
    assert max(abs(v) for v in scaled) == pytest.approx(min(limit, max(abs(v) for v in u)))
