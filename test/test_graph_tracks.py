"""
The graph on other laws, tracks and camera features: each lockstep run equals the components.

A feedback law and the predictive ones, a way-point oval with the curvature fed forward, the
figure-eight's crossing, and the camera's features with a spur, each its own graph run,
composed (its nodes in one process: test_composed.py checks it equals the graph of a process
a node).
"""

import math

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_bag.reader import BagReader
from omp_control.config import config_from_parameters, read_parameters
from omp_ros import topics
from omp_ros.msgs import decode
from omp_sim.components import simulate_components
from omp_sim.metrics import trajectory_summary
import pytest
from test_graph import run_graph

pytestmark = pytest.mark.nodes  # node processes over DDS


@pytest.mark.slow
def test_a_track_of_its_own_through_the_graph(tmp_path):
    """
    A way-point oval layered on the paper's experiment, the curvature fed forward fused.

    The nodes take the later path, the master the camera's curvature, and the lockstep graph
    equals the offline components and converges.
    """
    cfg, codes, graph, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, REPO / 'config' / 'track_waypoints.yaml',
        composed=True, **{'master.curvature_source': 'fused'})
    assert all(code == 0 for code in codes.values()), codes
    assert cfg.params['path.type'] == 'waypoints'
    kappa = [decode(m).vector.x for m in BagReader(bag).messages([topics.LINE_CURVATURE])]
    assert len(kappa) >= cfg.periods and all(math.isfinite(k) for k in kappa)
    offline = simulate_components(cfg)
    n = len(offline.t)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name], rtol=0, atol=1e-9, err_msg=name)
    assert trajectory_summary(graph, cfg.params)['convergence_time_s'] <= 5.0


@pytest.mark.slow
def test_the_figure_eights_crossing_through_the_graph(tmp_path):
    """Started 1 cm before the crossing, both branches in view: straight through, as offline."""
    track = REPO / 'config' / 'track_figure_eight.yaml'
    base = config_from_parameters(read_parameters([PAPER, EXPERIMENT, track]))
    s0 = base.path.length - 0.01
    g = base.path.sample(s0)
    cfg, codes, graph, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, track, composed=True, **{
            'simulation.duration': 8.0, 'reference.s0': s0,
            'initial.pose': [float(g.x), float(g.y), float(g.heading)]})
    assert all(code == 0 for code in codes.values()), codes
    lines = [decode(m).vector for m in BagReader(bag).messages([topics.LINE])]
    assert len(lines) >= cfg.periods and all(math.isfinite(v.x) for v in lines)  # never lost
    offline = simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 's_est'):
        assert_allclose(graph.columns[name], offline.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)
    assert np.hypot(graph.columns['x'][-1], graph.columns['y'][-1]) > 0.05  # past it


@pytest.mark.slow
@pytest.mark.parametrize('law', ['computed_torque', 'mpc', 'mppi'])
def test_another_law_through_the_graph(tmp_path, law):
    """
    controller.law: the master node runs the law the components run, to 1e-9.

    A feedback law and the two predictive ones, which carry their plans from period to
    period; sliding mode and kinematic P go through the same plumbing as computed torque.
    """
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, composed=True,
        **{'simulation.duration': 6.0, 'controller.law': law})
    assert all(code == 0 for code in codes.values()), codes
    offline = simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3'):
        assert_allclose(graph.columns[name], offline.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)


@pytest.mark.slow
def test_every_camera_feature_through_the_graph(tmp_path):
    """config/camera_features.yaml and a spur: the nodes render and see what offline does."""
    features = REPO / 'config' / 'camera_features.yaml'
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, features, composed=True, **{
            'simulation.duration': 6.0, 'track.branch_at': 0.0, 'track.branch_length': 0.15})
    assert all(code == 0 for code in codes.values()), codes
    assert cfg.params['line_detector.contrast'] > 0 and cfg.params['camera.exposure'] > 0
    offline = simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 's_est'):
        assert_allclose(graph.columns[name], offline.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)
