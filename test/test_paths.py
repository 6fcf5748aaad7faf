"""Reference paths: arc-length geometry, closest point, and the reference generator."""

import math

from helpers import PATHS
import numpy as np
from numpy.testing import assert_allclose
from omp_control import paths
from omp_control.config import build_path, load_config
from omp_control.errors import ConfigError
from omp_control.paths import (
    Circle, closest_along, FigureEight, Line, ReferenceGenerator, Sinusoid, Waypoints)
import pytest


@pytest.fixture(params=sorted(PATHS), scope='module')
def path(request):
    return PATHS[request.param]()


def interior(path, n=40):
    margin = 0.02 * path.length
    return np.linspace(margin, path.length - margin, n)


def test_unit_speed_in_arc_length(path):
    s, h = interior(path), 1e-5
    a, b = path.sample(s - h), path.sample(s + h)
    speed = np.hypot(b.x - a.x, b.y - a.y) / (2 * h)
    assert_allclose(speed, 1.0, atol=1e-6)


def test_heading_curvature_and_its_derivative_are_consistent(path):
    s, h = interior(path), 1e-4
    a, m, b = path.sample(s - h), path.sample(s), path.sample(s + h)
    heading_fd = np.arctan2(b.y - a.y, b.x - a.x)
    assert_allclose(np.angle(np.exp(1j * (m.heading - heading_fd))), 0.0, atol=1e-6)
    kappa_fd = np.angle(np.exp(1j * (b.heading - a.heading))) / (2 * h)
    assert_allclose(m.curvature, kappa_fd, atol=1e-4 * max(1.0, np.abs(m.curvature).max()))
    dkappa_fd = (b.curvature - a.curvature) / (2 * h)
    assert_allclose(m.dcurvature, dkappa_fd, atol=1e-3 * max(1.0, np.abs(m.dcurvature).max()))


def test_closest_recovers_the_foot_of_a_normal(path):
    rng = np.random.default_rng(3)
    s = rng.uniform(0.1 * path.length, 0.9 * path.length, 20)
    g = path.sample(s)
    offset = rng.uniform(-0.02, 0.02, s.shape)  # well inside the radius of curvature
    x = g.x - offset * np.sin(g.heading)
    y = g.y + offset * np.cos(g.heading)
    found = np.array([path.closest(xi, yi) for xi, yi in zip(x, y)])
    assert_allclose(found, s, atol=1e-7)


def whole_table(path, x, y, near, reach):
    """Return the nearest point over the whole table, those out of reach masked; every step."""
    p = np.array([x, y])
    d2 = np.sum((path._xy_table - p[:, None]) ** 2, axis=0)
    if near is not None:
        gap = np.abs(path._s_table - near)
        if path.closed:
            gap = np.minimum(gap, path.length - gap)
        d2 = np.where(gap <= reach, d2, np.inf)
    k, U = int(np.argmin(d2)), path._u_table
    u, lo, hi = U[k], U[max(k - 1, 0)], U[min(k + 1, len(U) - 1)]
    for _ in range(paths._NEWTON_STEPS):
        c, c1, c2, _c3 = path._curve(np.array(u))
        g, dg = c1 @ (c - p), c1 @ c1 + c2 @ (c - p)
        if dg <= 0.0:
            break
        u = float(np.clip(u - g / dg, lo, hi))
    return float(np.interp(u, U, path._s_table))


@pytest.mark.parametrize('near, reach', [
    (None, 0.05), ('on', 0.05), ('on', 1e-6), ('on', -1.0), ('on', 100.0), ('start', 0.05),
    ('end', 0.05), ('far', 0.05), ('before', 0.05)])
def test_closest_in_reach_searches_a_window_and_finds_what_the_whole_table_does(
        path, near, reach):
    """The same arc length to the last bit: the window, Newton's steps cut short, near anywhere."""
    rng = np.random.default_rng(5)
    s = rng.uniform(0.0, path.length, 60)
    g = path.sample(s)
    x, y = g.x + rng.normal(0.0, 0.01, s.size), g.y + rng.normal(0.0, 0.01, s.size)
    hint = {None: [None] * s.size, 'on': s + rng.normal(0.0, 0.02, s.size),
            'start': np.zeros(s.size), 'end': np.full(s.size, path.length),
            'far': s + 2.5 * path.length, 'before': s - 1.5 * path.length}[near]
    found = [path.closest(*q) for q in zip(x, y, hint, [reach] * s.size)]
    expected = [whole_table(path, *q) for q in zip(x, y, hint, [reach] * s.size)]
    assert found == expected


@pytest.mark.parametrize('stride', [0.001, 0.03, 0.06])  # [m] of arc a row: to beyond reach
@pytest.mark.parametrize('headings', [True, False])
def test_closest_along_is_closest_point_after_point_to_the_last_bit(path, stride, headings):
    """Its chunks guessed and checked: where the guess is wrong too (strides past the reach)."""
    rng = np.random.default_rng(9)
    s = 0.1 * path.length + stride * np.arange(700) + rng.normal(0.0, 0.2 * stride, 700)
    g = path.sample(s)
    x, y = g.x + rng.normal(0.0, 0.01, s.size), g.y + rng.normal(0.0, 0.01, s.size)
    x[[0, 5, 300, 301]] = np.nan  # gaps in the record, the first row one
    theta = g.heading if headings else None
    expected, near = [], None
    if headings:  # the first near as closest_along takes it, from the first row's heading
        grid = path.sample(np.linspace(0.0, path.length, 4000))
        d = np.hypot(grid.x - x[0], grid.y - y[0])
        along = np.where(d <= d.min() + 0.01, np.cos(grid.heading - theta[0]), -np.inf)
        near = float(grid.s[int(np.argmax(along))])
    for xi, yi in zip(x, y):
        if np.isnan(xi):
            expected.append(np.nan)
            continue
        near = path.closest(xi, yi, near)
        expected.append(near)
    found = closest_along(path, x, y, theta)
    assert np.array_equal(found, np.array(expected), equal_nan=True)


def test_closed_paths_wrap_and_open_paths_clamp(path):
    s = interior(path, 7)
    if path.closed:
        a, b = path.sample(s), path.sample(s + 3 * path.length)
        assert_allclose([a.x, a.y, a.curvature], [b.x, b.y, b.curvature], atol=1e-9)
        assert_allclose(np.angle(np.exp(1j * (a.heading - b.heading))), 0.0, atol=1e-9)
        start, end = path.sample(0.0), path.sample(path.length - 1e-9)
        assert_allclose([start.x, start.y], [end.x, end.y], atol=1e-8)
    else:
        end, beyond = path.sample(path.length), path.sample(path.length + 5.0)
        assert_allclose([end.x, end.y], [beyond.x, beyond.y])
        assert path.sample(-1.0).s == 0.0


@pytest.mark.parametrize('direction, sign', [('ccw', 1.0), ('cw', -1.0)])
def test_circle_is_the_papers(direction, sign):
    c = Circle(0.3, (0.0, 0.0), direction)
    assert c.length == pytest.approx(2 * math.pi * 0.3, rel=1e-12)
    s = np.linspace(0, c.length, 9)[:-1]
    g = c.sample(s)
    polar = sign * s / 0.3
    assert_allclose(g.x, 0.3 * np.cos(polar), atol=1e-12)
    assert_allclose(g.y, 0.3 * np.sin(polar), atol=1e-12)
    assert_allclose(np.cos(g.heading - (polar + sign * math.pi / 2)), 1.0, atol=1e-12)
    assert_allclose(g.curvature, sign / 0.3, rtol=1e-12)
    assert_allclose(g.dcurvature, 0.0, atol=1e-9)


@pytest.mark.parametrize('closed', [False, True])
def test_spline_passes_through_its_waypoints(closed):
    pts = np.array([[0, 0], [1, 0.3], [2, -0.2], [2.5, 1.0]])
    w = Waypoints(pts, closed=closed)
    found = [w.sample(w.closest(*p)) for p in pts]
    assert_allclose([[g.x, g.y] for g in found], pts, atol=1e-9)
    if closed:  # curvature is continuous across the seam
        assert w.sample(1e-6).curvature == pytest.approx(
            float(w.sample(w.length - 1e-6).curvature), abs=1e-3)
    else:  # natural spline: no curvature at the ends
        assert float(w.sample(0.0).curvature) == pytest.approx(0.0, abs=1e-9)


def test_reference_derivatives_are_time_derivatives(path):
    v_R = 0.05
    gen = ReferenceGenerator(path, v_R, s0=0.01 * path.length)
    t_end = 0.9 * path.length / v_R
    t, h = np.linspace(0.5, t_end, 60), 1e-3
    a, m, b = gen.at(t - h), gen.at(t), gen.at(t + h)
    x_r_dot_fd = (b.x_r - a.x_r) / (2 * h)
    x_r_ddot_fd = (b.x_r_dot - a.x_r_dot) / (2 * h)
    assert_allclose(m.x_r_dot, x_r_dot_fd, atol=1e-6)
    assert_allclose(m.x_r_ddot, x_r_ddot_fd, atol=1e-5)
    assert_allclose(np.hypot(m.x_r_dot[:, 0], m.x_r_dot[:, 1]), v_R, rtol=1e-12)


def test_reference_heading_is_unwrapped_over_a_lap():
    gen = ReferenceGenerator(Circle(0.3), 0.0127)
    t = np.arange(0, 2 * 148.4, 0.075)
    theta_r = gen.at(t).x_r[:, 2]
    assert np.all(np.diff(theta_r) > 0)  # counter-clockwise: heading only grows
    assert theta_r[-1] - theta_r[0] == pytest.approx(4 * math.pi, rel=1e-3)


def test_reference_stops_at_the_end_of_an_open_path():
    line = Line((0, 0), (1, 0))
    ref = ReferenceGenerator(line, 0.1).at(np.array([5.0, 10.0, 20.0]))
    assert_allclose(ref.x_r[:, 0], [0.5, 1.0, 1.0])
    assert_allclose(ref.x_r_dot[1:], 0.0)
    assert_allclose(ref.x_r_dot[0], [0.1, 0, 0])


@pytest.mark.parametrize(
    'build, field',
    [
        (lambda: Circle(radius=0.0), 'radius'),
        (lambda: Circle(radius=float('nan')), 'radius'),
        (lambda: Circle(direction='left'), 'direction'),
        (lambda: Circle(center=[0.0]), 'center'),
        (lambda: Line((0, 0), (0, 0)), 'end'),
        (lambda: Sinusoid(wavelength=-1.0), 'wavelength'),
        (lambda: FigureEight(size=float('inf')), 'size'),
        (lambda: Waypoints([[0, 0]]), 'points'),
        (lambda: Waypoints([[0, 0], [0, 0], [1, 1]]), 'points'),
        (lambda: Waypoints([[0, 0], [1, float('nan')]]), 'points'),
        (lambda: ReferenceGenerator(Circle(), v_R=0.0), 'v_R'),
    ],
)
def test_bad_path_parameters_name_the_field(build, field):
    with pytest.raises(ConfigError) as err:
        build()
    assert err.value.field == field


def test_the_nearest_points_along_a_trajectory_stay_on_its_branch_through_a_crossing():
    """Through the figure-eight's centre, the nearest point anywhere jumps to the other branch."""
    path = FigureEight(0.4)
    s = np.linspace(path.length - 0.03, path.length + 0.03, 61) % path.length
    g = path.sample(s)
    x, y = g.x + 1e-4, g.y  # a hair off the branch: at the centre both are as near
    along = closest_along(path, x, y)
    d = (along - s + path.length / 2) % path.length - path.length / 2
    assert np.abs(d).max() < 1e-3
    anywhere = np.array([path.closest(xi, yi) for xi, yi in zip(x, y)])
    assert np.abs((anywhere - s + path.length / 2) % path.length - path.length / 2).max() > 0.1


@pytest.mark.parametrize('beside', [0.0, 0.002, -0.004])  # [m] to the left of its branch
@pytest.mark.parametrize('heading, branch', [(0.25 * math.pi, 0.0), (0.75 * math.pi, 0.5)])
def test_a_trajectory_starting_on_the_crossing_is_on_the_branch_it_heads_along(
        heading, branch, beside):
    """Beside its branch at the crossing, it is on the other one: still the branch it heads."""
    path = FigureEight(0.4)
    x0, y0 = -beside * math.sin(heading), beside * math.cos(heading)
    along = closest_along(path, [x0, x0 + 0.001 * math.cos(heading)],
                          [y0, y0 + 0.001 * math.sin(heading)], [heading, heading])
    s = branch * path.length
    assert abs((along[0] - s + path.length / 2) % path.length - path.length / 2) < 1e-3
    assert float(path.sample(along[1]).heading) == pytest.approx(heading, abs=0.05)


def same_bits(a: float, b: float) -> bool:
    """Return whether two floats are one value, the sign of a zero and NaN alike."""
    return (a == b and math.copysign(1.0, a) == math.copysign(1.0, b)) or (a != a and b != b)


def test_sample_at_is_sample_on_floats_to_the_last_bit(path):
    """Every field of sample_at(s) is sample(s)'s, also off the path's ends and remembered."""
    rng = np.random.default_rng(11)
    L = path.length
    s_values = [*rng.uniform(-2.0 * L, 3.0 * L, 300), *path._s_table[::401], 0.0, -0.0, L, -L,
                2.0 * L, L * (1.0 - 1e-16), 1e-20, -1e-20, -1e-300, math.nan, math.inf, -math.inf]
    for s in [float(v) for v in s_values] * 2:  # the second time, from what it remembers
        with np.errstate(invalid='ignore'):  # np.mod of inf
            g = path.sample(s)
        want = [float(v) for v in (g.s, g.x, g.y, g.heading, g.curvature, g.dcurvature)]
        for got in (path.sample_at(s), path.sample_at(np.float64(s))):
            assert all(same_bits(a, b) for a, b in zip(want, got)), (s, want, got)
            assert all(type(v) is float for v in got)


def plain_window(path, near, reach):
    """Return _window's indices the plain way: np.searchsorted, then the images' spans."""
    S, n = path._s_table, paths._TABLE_POINTS
    a, b = np.searchsorted(S, (near - reach, near + reach)).tolist()
    if not path.closed or 4 <= a and b <= n - 4:
        return np.arange(max(a - 2, 0), max(min(b + 2, n), a - 2, 0))
    if not 0.0 <= near <= path.length:
        spans = [(0.0, path.length)]
    else:
        spans = [(near + k * path.length - reach, near + k * path.length + reach)
                 for k in (0, -1, 1)]
    keep = np.zeros(n, dtype=bool)
    for a, b in np.searchsorted(S, spans).tolist():
        keep[max(a - 2, 0):min(b + 2, n)] = True
    return np.flatnonzero(keep)


def test_the_window_is_the_plain_one_and_a_nan_finds_none(path):
    """The table's window by bisection is np.searchsorted's; a NaN near or reach: none."""
    L = path.length
    for near in (0.0, 1e-4, 0.3 * L, L - 1e-4, L, -0.01, L + 0.01, 2.5 * L, -1.5 * L, np.inf):
        for reach in (1e-6, 0.05, 0.3 * L, 2.0 * L):
            window = path._window(near, reach)
            got = np.arange(window.start, window.stop) if isinstance(window, slice) else window
            np.testing.assert_array_equal(got, plain_window(path, near, reach))
    q = np.array(path._xy_table[:, 7])
    for near, reach in ((math.nan, 0.05), (0.1, math.nan), (math.nan, math.nan)):
        assert path._nearest_in_reach(q, near, reach) == 0


@pytest.mark.parametrize('name', sorted(PATHS))
def test_closest_along_remembers_the_last_trajectory_and_gives_a_copy(name, monkeypatch):
    """The same trajectory again: the same arc lengths without a search; another: searched."""
    path, fresh = PATHS[name](), PATHS[name]()
    s = interior(path, 50)
    g = path.sample(s)
    x, y = g.x + 0.003, g.y - 0.002
    first = closest_along(path, x, y, g.heading)
    first[:] = -1.0  # the caller's copy

    def searched(*args):
        raise AssertionError('searched again')

    with monkeypatch.context() as m:
        m.setattr(path, '_nearest_in_reach', searched)
        again = closest_along(path, x.copy(), y.copy(), g.heading.copy())
    np.testing.assert_array_equal(again, closest_along(fresh, x, y, g.heading))
    for other in ((x, y + 1e-4, g.heading), (x, y, g.heading + 0.1), (x, y, None),
                  (x[:-1], y[:-1], g.heading[:-1])):
        np.testing.assert_array_equal(closest_along(path, *other), closest_along(fresh, *other))
    np.testing.assert_array_equal(closest_along(path, x, y, g.heading, reach=0.01),
                                  closest_along(fresh, x, y, g.heading, reach=0.01))


def test_build_path_gives_the_last_path_again_for_the_same_parameters():
    """One path object for one path's parameters, whatever else differs; a new one else."""
    p = load_config([]).params
    path = build_path(p)
    assert build_path({**p, 'controller.period': 0.075}) is path
    other = build_path({**p, 'path.radius': 0.4})
    assert other is not path and other.length == pytest.approx(2 * math.pi * 0.4)
    assert build_path(p) is not other and build_path(p).length == path.length
