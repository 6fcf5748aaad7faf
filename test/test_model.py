"""Kinematics (eqs 1-6) and dynamics (eqs 7-9) of the platform model."""

import dataclasses
import math

from helpers import PAPER_PLATFORM
import numpy as np
from numpy.testing import assert_allclose
from omp_control.errors import ConfigError
from omp_control.model import (
    A_matrix,
    B_inv,
    B_matrix,
    drive_acceleration,
    drive_directions,
    drive_voltage,
    H,
    H_inv,
    platform_velocity,
    rotation,
    SCALED,
    scaled_plant,
    wheel_positions,
    wheel_speeds,
    wrap_angle,
)
import pytest

RNG = np.random.default_rng(7)
HEADINGS = [0.0, 0.3, -1.2, math.pi / 2, math.pi, 2.5, -3.0, 7.0]
P = PAPER_PLATFORM


def test_wheel_positions_are_eq2():
    L = 0.18
    assert_allclose(
        wheel_positions(L),
        [[L, 0], [-L / 2, L * math.sqrt(3) / 2], [-L / 2, -L * math.sqrt(3) / 2]], atol=1e-15)


def test_drive_directions_at_zero_heading_are_eq3():
    s3 = math.sqrt(3)
    assert_allclose(drive_directions(0.0), [[0, 1], [-s3 / 2, -0.5], [s3 / 2, -0.5]], atol=1e-15)


@pytest.mark.parametrize('theta', HEADINGS)
def test_drive_direction_is_perpendicular_to_the_spoke(theta):
    spokes = wheel_positions(1.0) @ rotation(theta).T  # global-frame unit spokes
    assert_allclose(drive_directions(theta), spokes @ rotation(math.pi / 2).T, atol=1e-14)


@pytest.mark.parametrize('theta', HEADINGS)
def test_H_inv_matches_eq5_term_by_term(theta):
    L = 0.18
    expected = [
        [-math.sin(theta), math.cos(theta), L],
        [-math.sin(math.pi / 3 - theta), -math.cos(math.pi / 3 - theta), L],
        [math.sin(math.pi / 3 + theta), -math.cos(math.pi / 3 + theta), L],
    ]
    assert_allclose(H_inv(theta, L), expected, atol=1e-15)


@pytest.mark.parametrize('theta', HEADINGS)
@pytest.mark.parametrize('L', [0.18, 0.05, 1.3])
def test_H_is_the_inverse_of_H_inv(theta, L):
    assert_allclose(H(theta, L) @ H_inv(theta, L), np.eye(3), atol=1e-13)
    assert_allclose(H(theta, L), np.linalg.inv(H_inv(theta, L)), atol=1e-12)


def test_matrix_functions_broadcast_over_headings():
    theta = np.array(HEADINGS)
    stacked = H_inv(theta, 0.18)
    assert stacked.shape == (len(HEADINGS), 3, 3)
    for k, th in enumerate(HEADINGS):
        assert_allclose(stacked[k], H_inv(th, 0.18))
        assert_allclose(B_matrix(theta, P)[k], B_matrix(th, P))


@pytest.mark.parametrize('seed', range(5))
def test_wheel_speed_round_trip_eq4_eq6(seed):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-10, 10, 50)
    q_dot = rng.normal(size=(50, 3))
    z = wheel_speeds(q_dot, theta, P)
    assert_allclose(platform_velocity(z, theta, P), q_dot, atol=1e-12)
    assert_allclose(wheel_speeds(platform_velocity(z, theta, P), theta, P), z, atol=1e-10)


def test_circle_steady_wheel_speeds_follow_from_r():
    """On the paper's circle the body moves along its x axis at v_R and turns at v_R / R."""
    v, R, theta = 0.0127, 0.3, 1.234
    q_dot = [v * math.cos(theta), v * math.sin(theta), v / R]
    z = wheel_speeds(q_dot, theta, P)
    s3 = math.sqrt(3)
    expected = np.array([P.L * v / R, -s3 / 2 * v + P.L * v / R, s3 / 2 * v + P.L * v / R]) / P.r
    assert_allclose(z, expected, rtol=1e-12)
    assert_allclose(z, [0.2056, -0.0929, 0.5120], rtol=0.02)  # the paper's, with r inferred


def test_A_is_eq9a():
    assert_allclose(
        A_matrix(P), np.diag([-3 * 0.01 / 9.0, -3 * 0.01 / 9.0, -3 * 0.01 * 0.18**2 / 0.12]))


@pytest.mark.parametrize('b_row3, row3', [('eq7', 0.8 * 0.18 / 0.12), ('eq9b', 0.8 * 0.18)])
@pytest.mark.parametrize('theta', HEADINGS)
def test_B_matches_eq8_term_by_term(b_row3, row3, theta):
    p = dataclasses.replace(PAPER_PLATFORM, b_row3=b_row3)
    k = p.delta / p.m
    a, b = math.pi / 3 - theta, math.pi / 3 + theta
    expected = [
        [-k * math.sin(theta), -k * math.sin(a), k * math.sin(b)],
        [k * math.cos(theta), -k * math.cos(a), -k * math.cos(b)],
        [row3, row3, row3],
    ]
    assert_allclose(B_matrix(theta, p), expected, atol=1e-15)
    assert_allclose(B_inv(theta, p) @ B_matrix(theta, p), np.eye(3), atol=1e-12)


@pytest.mark.parametrize('b_row3', ['eq7', 'eq9b'])
@pytest.mark.parametrize('seed', range(4))
def test_scalar_forms_equal_matrix_forms(b_row3, seed):
    rng = np.random.default_rng(seed)
    p = dataclasses.replace(
        PAPER_PLATFORM, b_row3=b_row3, m=rng.uniform(1, 10), I=rng.uniform(0.05, 1),
        L=rng.uniform(0.1, 0.4))
    for _ in range(20):
        theta, u, acc = rng.uniform(-7, 7), rng.normal(size=3) * 5, rng.normal(size=3)
        assert_allclose(drive_acceleration(theta, *u, p), B_matrix(theta, p) @ u, atol=1e-12)
        assert_allclose(drive_voltage(theta, *acc, p), B_inv(theta, p) @ acc, atol=1e-10)


@pytest.mark.parametrize(
    'field, value',
    [
        ('m', 0.0), ('m', -4.5), ('I', 0.0), ('r', -0.01), ('L', float('nan')),
        ('delta', float('inf')), ('beta', -0.1), ('r', '0.03'), ('m', True), ('b_row3', 'eq8')],
)
def test_bad_parameters_are_rejected_naming_the_field(field, value):
    with pytest.raises(ConfigError) as err:
        dataclasses.replace(PAPER_PLATFORM, **{field: value})
    assert err.value.field == field
    assert str(err.value).startswith(f'{field}: ')


@pytest.mark.parametrize(
    'angle, wrapped',
    [
        (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
        (2 * math.pi + 0.1, 0.1), (-2 * math.pi - 0.1, -0.1), (math.pi + 0.2, -math.pi + 0.2)],
)
def test_wrap_angle_into_minus_pi_pi(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert_allclose(wrap_angle(np.array([angle])), [wrapped], atol=1e-12)


def test_the_plant_is_the_model_times_its_scales():
    scales = {f'plant.scale_{k}': 1.0 + 0.1 * i for i, k in enumerate(SCALED)}
    plant = scaled_plant(P, scales)
    for k in SCALED:
        assert getattr(plant, k) == pytest.approx(getattr(P, k) * scales[f'plant.scale_{k}'])
    assert (plant.L, plant.b_row3) == (P.L, P.b_row3)  # the rest is the model's


@pytest.mark.parametrize('bad', [0.0, -0.5, math.nan, math.inf])
def test_a_plant_scale_not_above_0_is_refused_naming_it(bad):
    scales = {f'plant.scale_{k}': 1.0 for k in SCALED}
    with pytest.raises(ConfigError) as err:
        scaled_plant(P, {**scales, 'plant.scale_I': bad})
    assert err.value.field == 'plant.scale_I'
