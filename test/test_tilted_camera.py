"""
The tilted USB camera (config/camera_usb_tilted.yaml): its line measured, and the loop on it.

640x480, 30 deg from the vertical, barrel distortion: the detector's e1, e2, e3 agree with
the pose's true errors within 1 mm and 0.5 deg over a grid of poses on the paper's circle and
the figure-eight (rendered through the camera model, detected on the floor); the camera loop
on it keeps within the paper's experimental bands on both, through the components and
through the lockstep graph (composed), which reproduces the components to 1e-9.
"""

import math

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import config_from_parameters, load_config
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_perception.noise import CAMERA_STREAM, seed_for
from omp_sim.components import simulate_components
from omp_sim.metrics import PAPER as PAPERS_FIGURES, trajectory_summary
from omp_sim.sensors import camera_model, ProjectedCamera
import pytest
from test_graph import assert_like_the_components, run_graph

TILTED = REPO / 'config' / 'camera_usb_tilted.yaml'
EIGHT = REPO / 'config' / 'track_figure_eight.yaml'
TRACKS = {'circle': (PAPER, EXPERIMENT, TILTED),
          'figure_eight': (PAPER, EXPERIMENT, EIGHT, TILTED)}
ALONG = 12  # poses along each path, evenly from its start (the figure-eight's crossing too)
#: offsets from the path within the paper's experimental band: [m] to the left, [rad] askew
OFFSETS = [(lateral, askew) for lateral in (-0.003, 0.0, 0.003)
           for askew in (-math.radians(2.0), 0.0, math.radians(2.0))]


@pytest.fixture(scope='module', name='seen')
def seen_fixture():
    """Return the path, the camera and the detector of each track (their maps built once)."""
    seen = {}
    for track, files in TRACKS.items():
        cfg = load_config(list(files))
        p = cfg.params
        seen[track] = (cfg.path, camera_model(p, cfg.path),
                       LineDetector(DetectorParams.from_params(p), CameraParams.from_params(p)))
    return seen


def true_line(path, pose, s: float) -> np.ndarray:
    """
    Return the true e1, e2 [m] and e3 [rad] of a pose near arc length s [m] of a path.

    (e1, e2): from the path's nearest point (on the branch at s) to the platform centre, in
    the platform frame; e3 = theta - the path's heading there.
    """
    x, y, theta = pose
    g = path.sample(path.closest(x, y, near=s))
    dx, dy = x - float(g.x), y - float(g.y)
    c, sn = math.cos(theta), math.sin(theta)
    e3 = (theta - float(g.heading) + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([c * dx + sn * dy, -sn * dx + c * dy, e3])


@pytest.mark.parametrize('k', range(ALONG))
@pytest.mark.parametrize('track', TRACKS)
def test_the_tilted_cameras_line_is_the_true_one_within_1mm_and_half_a_degree(seen, track, k):
    path, camera, detector = seen[track]
    assert isinstance(camera, ProjectedCamera) and camera.params.width == 640
    s = k * path.length / ALONG  # [m]
    g = path.sample(s)
    heading = float(g.heading)
    for n, (lateral, askew) in enumerate(OFFSETS):
        pose = (float(g.x) - math.sin(heading) * lateral,
                float(g.y) + math.cos(heading) * lateral, heading + askew)
        image = camera.render(pose, seed_for(k, CAMERA_STREAM, n))  # with the pixel noise
        d = detector.detect(image)
        assert d.found, (s, lateral, askew)
        error = np.array([d.e1, d.e2, d.e3]) - true_line(path, pose, s)
        assert_allclose(error[:2], 0.0, rtol=0, atol=1e-3, err_msg=f'{s}, {lateral}, {askew}')
        assert abs(error[2]) <= math.radians(0.5), (s, lateral, askew, math.degrees(error[2]))


def assert_within_the_papers_bands(cfg, result) -> None:
    """Converged by 5 s, its true errors after it within the experiment's, the line always seen."""
    s = trajectory_summary(result, cfg.params)
    assert s['convergence_time_s'] is not None and s['convergence_time_s'] <= 5.0
    assert s['stops'] == []
    band = PAPERS_FIGURES['error_band']
    err = s['max_abs_error_after_convergence']
    assert all(err[axis] <= band[axis] for axis in band), err
    assert result.columns['line_found'].min() == 1.0


@pytest.mark.slow
@pytest.mark.parametrize('track, duration', [('circle', 40.0), ('figure_eight', 120.0)])
def test_the_camera_loop_on_the_tilted_camera_keeps_within_the_papers_bands(track, duration):
    """The figure-eight for its whole 120 s: both lobes' tightest bends and the crossing."""
    cfg = config_from_parameters(
        {**load_config(list(TRACKS[track])).params, 'simulation.duration': duration})
    r = simulate_components(cfg)
    assert_within_the_papers_bands(cfg, r)
    after = r.t >= 5.0
    diff = np.abs(r.array('e_x_meas', 'e_y_meas', 'e_theta_meas')
                  - r.array('e_x', 'e_y', 'e_theta'))[after]
    assert diff[:, :2].max() <= 1e-3 and diff[:, 2].max() <= math.radians(1.0)


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize('track', ['circle', 'figure_eight'])
def test_the_lockstep_graph_on_the_tilted_camera_equals_the_components(track, tmp_path):
    """10 s: converged by 5 s, and 640x480 bgr8 frames a period (with a JPEG each)."""
    cfg, codes, graph, _ = run_graph(
        tmp_path, *TRACKS[track], composed=True, **{'simulation.duration': 10.0})
    assert all(c == 0 for c in codes.values()), codes
    assert_like_the_components(cfg, graph)
    assert_within_the_papers_bands(cfg, graph)
