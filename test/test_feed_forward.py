"""
What the camera-mode master feeds forward on curved tracks.

The reference's curvature from the path at the along-track estimate, from the camera's own
measurement of the line, or the two fused; and on the sharpest curves at speed, the law
computed for where the platform will be at the end of the period its voltages are held.
"""

import math

from helpers import camera_run, EXPERIMENT, late_errors, PAPER
import numpy as np
from omp_control.config import config_from_parameters, load_config
from omp_control.master import BacksteppingMaster
from omp_sim.metrics import BAND, HEADING_TOLERANCE
import pytest


@pytest.mark.parametrize('source, kappa_c, expected', [
    ('path', 3.5, 3.0),  # the path's, whatever the camera says
    ('camera', 3.5, 3.5),
    ('camera', math.nan, 3.0),  # no curvature in the frame: the path's
    # weights: the path's variance (dkappa std_s)^2 = (20 * 0.005)^2 = 0.01, the camera's 0.07^2
    ('fused', 3.5, (3.0 * 0.0049 + 3.5 * 0.01) / (0.0049 + 0.01)),
    ('fused', math.nan, 3.0),
])
def test_the_curvature_fed_forward_comes_from_its_source(source, kappa_c, expected):
    cfg = config_from_parameters({**load_config([PAPER, EXPERIMENT]).params,
                                  'master.curvature_source': source})
    master = BacksteppingMaster(cfg)
    master.along.P = 0.005**2  # [m^2]
    assert master._curvature(3.0, 20.0, kappa_c) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize('source', ['camera', 'fused'])
@pytest.mark.parametrize('track', [None, 'figure_eight'])
def test_the_camera_loop_holds_the_band_on_the_cameras_curvature(track, source):
    """The line's curvature measured in the image is enough to follow the circle and lobes."""
    cfg, r = camera_run(track, **{'master.curvature_source': source,
                                  'simulation.duration': 25.0})
    err = late_errors(r)
    assert np.all(err <= BAND), err
    _, path_run = camera_run(track, **{'simulation.duration': 25.0})
    assert not np.array_equal(r.columns['u1'], path_run.columns['u1'])  # it did take the camera's


def test_a_period_of_prediction_holds_the_figure_eight_at_a_tenth_of_a_metre_a_second():
    """
    The lobes (0.084 m radius) at 0.1 m/s: the path turns 5 deg in a 75 ms period.

    The law run on where the platform will be when the period ends (master.latency_periods 1,
    the model and the voltages sent) holds 1 mm / 1 deg; on what the frame saw it does not.
    """
    cfg = load_config([PAPER, EXPERIMENT, PAPER.parent / 'track_figure_eight.yaml'])
    g = cfg.path.sample(0.0)
    h = float(g.heading)
    fast = {'reference.v_R': 0.1, 'simulation.duration': 20.0, 'initial.velocity': [0.0] * 3,
            'initial.pose': [float(g.x) + 0.002 * math.sin(h), float(g.y) - 0.002 * math.cos(h),
                             h]}
    _, late = camera_run('figure_eight', **fast)
    _, ahead = camera_run('figure_eight', **fast, **{'master.latency_periods': 1})
    assert late_errors(late)[2] > HEADING_TOLERANCE
    err = late_errors(ahead)
    assert np.all(err <= BAND), err
    assert ahead.columns['line_found'].min() == 1.0
