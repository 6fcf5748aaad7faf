"""Paths handed over at runtime: what is refused and why, and the switch without a jump."""

import math

from helpers import EXPERIMENT, PAPER
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import config_from_parameters, read_parameters
from omp_control.dynamics import Plant
from omp_control.errors import PlanRefused
from omp_control.master import BacksteppingMaster
from omp_control.paths import Circle, FigureEight, ReferenceGenerator
from omp_control.plan import BlendedReference, plan_path, smoothstep
import pytest

TH = np.linspace(0.0, 2.0 * math.pi, 61)
CIRCLE = np.column_stack([0.02 + 0.32 * np.cos(TH), 0.32 * np.sin(TH)])  # closed: last = first
EIGHT = FigureEight(0.4, (0.0, 0.0)).sample(np.linspace(0.3, 2.7, 80))  # through its crossing
EIGHT = np.column_stack([EIGHT.x, EIGHT.y])


@pytest.mark.parametrize('points, frame, reason', [
    ([], 'odom', 'empty'),
    ([(0.1, 0.2)], 'odom', 'too short'),
    ([(0.1, 0.2), (0.1, 0.2), (0.1, 0.2)], 'odom', 'too short'),  # one pose, three times
    ([(0.0, 0.0), (0.005, 0.0)], 'odom', 'too short'),  # 5 mm
    ([(0.0, 0.0), (math.nan, 0.5), (1.0, 0.0)], 'odom', 'non-finite'),
    ([(0.0, 0.0), (math.inf, 0.5)], 'odom', 'non-finite'),
    (CIRCLE, 'map', "frame 'map'"),
    (CIRCLE, '', "frame ''"),
    (EIGHT, 'odom', 'self-intersecting'),
    ([(0, 0), (1, 0), (1, 1), (0.5, -0.5)], 'odom', 'self-intersecting'),  # a polyline crossing
])
def test_a_path_that_cannot_be_followed_is_refused_naming_why(points, frame, reason):
    with pytest.raises(PlanRefused, match=reason.replace('(', r'\(')):
        plan_path(points, frame, 'odom', allow_crossing=False)


def test_crossings_pass_when_allowed_and_closed_loops_close():
    eight = plan_path(EIGHT, 'odom', 'odom', allow_crossing=True)
    assert not eight.closed and eight.length > 2.0
    loop = plan_path(CIRCLE, 'odom', 'odom', allow_crossing=False)
    assert loop.closed
    assert loop.length == pytest.approx(2 * math.pi * 0.32, rel=1e-3)  # spline by arc length
    g = loop.sample(np.linspace(0.0, loop.length, 50))
    assert_allclose(np.hypot(g.x - 0.02, g.y), 0.32, atol=2e-5)
    assert_allclose(np.diff(np.unwrap(g.heading)), np.diff(np.unwrap(g.heading))[0], atol=1e-3)


def test_smoothstep_is_flat_at_both_ends():
    assert smoothstep(0.0) == (0.0, 0.0, 0.0) and smoothstep(1.0) == (1.0, 0.0, 0.0)
    h = 1e-6
    for tau in (0.1, 0.5, 0.9):
        s, d1, d2 = smoothstep(tau)
        assert d1 == pytest.approx((smoothstep(tau + h)[0] - smoothstep(tau - h)[0]) / (2 * h),
                                   abs=1e-6)
        assert d2 == pytest.approx((smoothstep(tau + h)[1] - smoothstep(tau - h)[1]) / (2 * h),
                                   abs=1e-5)


@pytest.mark.parametrize('duration', [0.5, 2.0])
def test_the_blend_is_continuous_and_its_derivatives_are_its_own(duration):
    old = ReferenceGenerator(Circle(0.3, (0.0, 0.0), 'ccw'), 0.0127)
    new_path = plan_path(CIRCLE, 'odom', 'odom', allow_crossing=False)
    blend = BlendedReference(old, new_path, 10.0, duration)
    for t, other in ((10.0, old), (10.0 + duration, blend.new)):
        for side in (-1e-9, 1e-9):
            a, b = blend.at(t + side), other.at(t)
            assert_allclose(a.x_r, b.x_r, atol=1e-9)
            assert_allclose(a.x_r_dot, b.x_r_dot, atol=1e-7)
            assert_allclose(a.x_r_ddot, b.x_r_ddot, atol=1e-6)
    # x_r' and x_r'' are the derivatives of x_r along the blend
    h = 1e-5
    for t in np.linspace(10.0, 10.0 + duration, 7)[1:-1]:
        num = (blend.at(t + h).x_r - blend.at(t - h).x_r) / (2 * h)
        assert_allclose(blend.at(t).x_r_dot, num, atol=1e-7)
        num2 = (blend.at(t + h).x_r_dot - blend.at(t - h).x_r_dot) / (2 * h)
        assert_allclose(blend.at(t).x_r_ddot, num2, atol=1e-5)


def drive(blend: float, plan_at: int = 400, periods: int = 800):
    """Drive on the true pose, a new circle 2 cm over planned at ``plan_at``; (u, last state)."""
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]),
                                  'master.error_source': 'ground_truth',
                                  'master.plan_blend': blend})
    master = BacksteppingMaster(cfg)
    plant = Plant(cfg.platform, [*cfg.params['initial.pose'], 0.0, 0.0, 0.0], cfg.dt)
    us = []
    for k in range(periods):
        if k == plan_at:
            master.replan(k * cfg.period, CIRCLE, 'odom', 'odom')
        out = master.from_pose(k * cfg.period, plant.x[:3], plant.x[3:])
        us.append(out.command)
        plant.advance(out.command, cfg.substeps)
    return np.array(us), plant.x


def test_a_new_path_takes_over_without_a_jump_and_is_followed():
    blended, x = drive(2.0)
    sudden, _ = drive(0.0)
    step = lambda u: np.abs(np.diff(u, axis=0)).max(axis=1)  # noqa: E731 [V] a period
    before = step(blended)[300:399].max()
    assert step(sudden)[399] > 0.4  # switched at once: half a volt in a period
    assert step(blended)[395:430].max() < 0.1 * step(sudden)[399]
    assert before < 1e-6  # settled on the old circle
    assert abs(math.hypot(x[0] - 0.02, x[1]) - 0.32) < 1e-5  # on the new circle at the end


def test_a_refused_path_leaves_the_old_one_and_camera_mode_refuses_any():
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]),
                                  'master.error_source': 'odometry'})
    master = BacksteppingMaster(cfg)
    before = master.reference
    with pytest.raises(PlanRefused, match='empty'):
        master.replan(1.0, [], 'odom', 'odom')
    assert master.reference is before
    camera = BacksteppingMaster(config_from_parameters(read_parameters([PAPER, EXPERIMENT])))
    with pytest.raises(PlanRefused, match='camera'):
        camera.replan(1.0, CIRCLE, 'odom', 'odom')


def test_plans_in_quick_succession_settle_on_the_last():
    cfg = config_from_parameters({**read_parameters(PAPER), 'master.plan_blend': 2.0})
    master = BacksteppingMaster(cfg)
    for i in range(20):  # a planner at 2 Hz, each blend cut short by the next
        master.replan(0.5 * i, CIRCLE + [0.001 * i, 0.0], 'odom', 'odom')
        master.reference.at(0.5 * i + 0.25)
    ref = master.reference
    depth = 0
    while isinstance(ref, BlendedReference):
        ref, depth = ref.old, depth + 1
    assert depth <= 5  # blends that ended are let go
    end = master.reference.at(20.0).x_r
    assert abs(math.hypot(end[0] - 0.039, end[1]) - 0.32) < 1e-4  # on the last one
