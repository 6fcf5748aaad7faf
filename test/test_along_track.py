"""
The along-track estimate: odometry corrected by the line's heading, on every path type.

First the filter alone against a point that moves along each path (its odometry and the
line's heading with the sensors' noise, from a start 2 cm off); then the camera loop on every
track configuration, where the estimate sets the curvature the master feeds forward.
"""

import math

from helpers import EXPERIMENT, PAPER, PATHS
import numpy as np
from omp_control.along_track import AlongTrackParams, ArcLengthEstimator
from omp_control.config import load_config
from omp_control.model import wrap_angle
from omp_control.paths import closest_along
from omp_sim.components import simulate_components
from omp_sim.metrics import along_track_error
from omp_sim.trajectory import Trajectory
from omp_studies.engine import run_map
import pytest

pytestmark = pytest.mark.forks  # the studies' pools fork (omp_studies.engine.run_map)

CFG = load_config([PAPER, EXPERIMENT])
PARAMS = AlongTrackParams(q=CFG.params['master.along_track_q'],
                          R=CFG.params['master.along_track_heading_std']**2,
                          P0=CFG.params['master.along_track_s0_std']**2)
T = CFG.period  # [s]
#: The paper's circle and every track file in config/
TRACKS = ('circle', 'circle_cw', 'line', 'sinusoid', 'figure_eight', 'waypoints',
          'waypoints_open')


def wrapped(path, d):
    """Return an arc length difference d [m], on a closed path the shorter way round."""
    return (d + path.length / 2) % path.length - path.length / 2 if path.closed else d


def follow(path, s_true0: float, s_est0: float, seconds: float, v: float = 0.0127,
           heading_noise: float = 0.005, speed_noise: float = 1e-4, offset: float = 0.001,
           seed: int = 1):
    """
    Run the filter along a path: the platform offset to the left, at v [m/s] along it.

    Return (times [s], estimation errors [m], the estimator).
    """
    rng = np.random.default_rng(seed)
    est = ArcLengthEstimator(path, s_est0, PARAMS)
    s, errors = s_true0, []
    for _ in range(round(seconds / T)):
        g = path.sample(s)
        errors.append(wrapped(path, est.s - float(g.s)))  # before this period's heading
        est.correct(float(g.heading) + rng.normal(0.0, heading_noise))
        v_t = v * (1.0 - float(g.curvature) * offset) + rng.normal(0.0, speed_noise)
        est.predict(v_t, offset, T)
        s = float(path.sample(s + v * T).s)
    return np.arange(len(errors)) * T, np.array(errors), est


@pytest.mark.parametrize('name', ['circle', 'circle_cw', 'sinusoid', 'figure_eight',
                                  'waypoints_closed', 'waypoints_open'])
@pytest.mark.parametrize('start_error', [-0.02, 0.02])
def test_the_estimate_finds_the_platform_on_curves_and_does_not_drift(name, start_error):
    path = PATHS[name]()
    t, err, est = follow(path, 0.2, 0.2 + start_error, 60.0)
    assert abs(err[0]) >= 0.015  # it starts off
    late = t >= 20.0
    assert np.abs(err[late]).max() <= 4e-3, name  # found within 4 mm by 20 s, and kept
    assert est.rejected == 0


def test_on_a_straight_line_the_heading_says_nothing_and_odometry_carries_it():
    path = PATHS['line']()
    t, err, est = follow(path, 0.1, 0.12, 30.0, speed_noise=0.0)
    assert np.allclose(err, 0.02, atol=1e-5)  # the start's offset, kept: the heading is flat
    assert est.P == pytest.approx(PARAMS.P0 + PARAMS.q * len(t) * T)


def test_the_estimate_wraps_round_a_closed_path():
    path = PATHS['circle']()
    t, err, _ = follow(path, path.length - 0.05, path.length - 0.05, 10.0, v=0.05)
    assert np.abs(err).max() <= 2e-3  # through s = 0 without a jump of a lap


def test_headings_that_fit_nowhere_are_refused_then_it_starts_over():
    path = PATHS['circle']()
    est = ArcLengthEstimator(path, 0.5, PARAMS)
    for _ in range(20):  # settle where it is
        est.correct(float(path.sample(0.5).heading))
    settled = est.P
    for k in range(PARAMS.resets - 1):
        est.correct(float(path.sample(0.5).heading) + 1.0)  # a heading 57 deg off
        assert est.s == pytest.approx(0.5) and est.rejected == k + 1
    est.correct(float(path.sample(0.5).heading) + 1.0)  # one more: lost its way
    assert est.P == PARAMS.P0 > settled
    truth = 0.5 + 0.03  # the platform really was 3 cm on: the heading takes it back
    for _ in range(20):
        est.correct(float(path.sample(truth).heading))
    assert est.s == pytest.approx(truth, abs=1e-3)


def camera_lap(name: str):
    """Return (config, run) of the camera loop on one track configuration (in a worker)."""
    extra = [] if name == 'circle' else [PAPER.parent / f'track_{name}.yaml']
    cfg = load_config([PAPER, EXPERIMENT, *extra])
    return cfg, simulate_components(cfg)


@pytest.fixture(scope='module')
def tracks():
    """Return the camera loop's run on each track configuration (75 ms, camera and compass)."""
    return dict(zip(TRACKS, run_map(camera_lap, TRACKS, jobs=2)))


@pytest.mark.parametrize('name', TRACKS)
def test_the_camera_loop_on_every_track_holds_the_band_from_10_s(tracks, name):
    """The curvature fed forward at the estimate: within 1 mm, 1 mm and 1 deg from 10 s."""
    cfg, r = tracks[name]
    after = r.t >= 10.0
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[after]).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0), err
    assert r.columns['line_found'].min() == 1.0


@pytest.mark.parametrize('name, bound', [
    ('circle', 4e-3), ('sinusoid', 8e-3), ('figure_eight', 5e-3), ('waypoints', 8e-3)])
def test_the_along_track_estimate_follows_the_truth_on_curved_tracks(tracks, name, bound):
    cfg, r = tracks[name]
    truth = closest_along(cfg.path, r.columns['x'], r.columns['y'], r.columns['theta'])
    err = np.array([wrapped(cfg.path, d) for d in r.columns['s_est'] - truth])
    assert np.abs(err[r.t >= 10.0]).max() <= bound


def test_the_summary_reports_how_far_the_estimate_strays(tracks):
    from omp_sim.ideal import simulate
    from omp_sim.metrics import trajectory_summary

    cfg, r = tracks['figure_eight']
    s = trajectory_summary(r, cfg.params)
    assert s['along_track_error_from_s'] == 10.0 and 1e-4 < s['along_track_error_max_m'] <= 5e-3
    ideal = load_config([PAPER])
    s = trajectory_summary(simulate(ideal.with_overrides(duration=2.0)), ideal.params)
    assert s['along_track_error_max_m'] is None  # the ground truth: no estimate


class ReferenceEstimator(ArcLengthEstimator):
    """The filter written on the path's array samples, as plainly as it reads (the oracle)."""

    def predict(self, v_t, offset, period):
        kappa = float(self.path.sample(self.s).curvature)
        self._offset = offset if math.isfinite(offset) else 0.0
        shrink = 1.0 - kappa * offset
        if shrink > 0.1 and math.isfinite(v_t):
            self.s = float(self.path.sample(self.s + period * v_t / shrink).s)
        self.P += self.params.q * period

    def correct(self, theta_r):
        g = self.path.sample(self.s)
        H = float(g.curvature)
        nu = float(wrap_angle(theta_r - float(g.heading)))
        S = H * H * self.P + self.params.R + (H * self._offset)**2
        if not math.isfinite(nu) or nu * nu > self.params.gate**2 * S:
            self.rejected += 1
            self._in_a_row += 1
            if self._in_a_row >= self.params.resets:
                self.P, self._in_a_row = self.params.P0, 0
            return
        self._in_a_row = 0
        K = self.P * H / S
        self.s = float(self.path.sample(self.s + K * nu).s)
        self.P = (1.0 - K * H) * self.P


@pytest.mark.parametrize('name', sorted(PATHS))
@pytest.mark.parametrize('s0, heading_noise', [(0.0, 0.005), (0.3, 0.5), (-0.05, 0.0)])
def test_the_filter_is_its_plain_form_to_the_last_bit(name, s0, heading_noise):
    """
    Estimates, variances and rejections as the filter on array samples has them, bit for bit.

    From off the path's start, with headings noisy enough to be rejected, past an open end.
    """
    path = PATHS[name]()
    rng = np.random.default_rng(3)
    fast, plain = ArcLengthEstimator(path, s0, PARAMS), ReferenceEstimator(path, s0, PARAMS)
    s = s0
    for _ in range(300):
        g = path.sample(s)
        theta_r = float(g.heading) + rng.normal(0.0, heading_noise)
        v_t, offset = 0.05 + rng.normal(0.0, 0.01), rng.normal(0.0, 0.01)
        for est in (fast, plain):
            est.correct(theta_r)
            est.predict(v_t, offset, T)
        assert (fast.s, fast.P, fast.rejected) == (plain.s, plain.P, plain.rejected)
        s = float(path.sample(s + 0.05 * T).s)


def test_no_along_track_error_without_an_estimate_from_10_s_on():
    """Estimates only before LATE_FROM (the camera lost after it): no figure, not a crash."""
    cfg = load_config([PAPER, EXPERIMENT])
    t = np.arange(0.0, 12.0, cfg.period)
    s_est = np.where(t < 9.0, 0.0127 * t, np.nan)
    columns = {'t': t, 'x': np.zeros_like(t), 'y': np.zeros_like(t),
               'theta': np.zeros_like(t), 's_est': s_est}
    assert along_track_error(Trajectory(columns, cfg.platform), cfg.path) is None
