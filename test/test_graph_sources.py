"""
The graph on the other error sources and a wrong model: each lockstep run equals the components.

Ground truth, the plant's wheel odometry with /cmd_vel, and a plant heavier than the model with
late sensors, each its own graph run, composed (its nodes in one process: test_composed.py
checks it equals the graph of a process a node).
"""

from helpers import EXPERIMENT, PAPER
from numpy.testing import assert_allclose
from omp_bag.reader import BagReader
from omp_ros import topics
from omp_ros.msgs import decode, stamp_ns
from omp_sim.components import simulate_components
from omp_sim.metrics import trajectory_summary
import pytest
from test_graph import assert_like_the_components, run_graph

pytestmark = pytest.mark.nodes  # node processes over DDS


@pytest.mark.slow
def test_ground_truth_lockstep_equals_the_offline_simulation(tmp_path):
    cfg, codes, graph, _ = run_graph(
        tmp_path, PAPER, EXPERIMENT, composed=True, **{'master.error_source': 'ground_truth'})
    assert all(c == 0 for c in codes.values())
    assert_like_the_components(cfg, graph)
    assert 2.0 <= trajectory_summary(graph, cfg.params)['convergence_time_s'] <= 5.0


@pytest.mark.slow
def test_wheel_odometry_and_cmd_vel_through_the_graph(tmp_path):
    """plant_sim's /odom feeds the master, which also sends /cmd_vel: as the components do."""
    cfg, codes, graph, bag = run_graph(
        tmp_path, PAPER, EXPERIMENT, composed=True, **{
            'master.error_source': 'odometry', 'master.cmd_vel': 'reached',
            'simulation.duration': 8.0})
    assert all(c == 0 for c in codes.values())
    assert_like_the_components(cfg, graph)
    n = round(cfg.duration / cfg.period)
    odom, twists = {}, {}
    for m in BagReader(bag).messages([topics.WHEEL_ODOM, topics.CMD_VEL]):
        msg = decode(m)
        (odom if m.topic == topics.WHEEL_ODOM else twists)[stamp_ns(msg.header.stamp)] = msg
    assert len(odom) >= n and len(twists) >= n
    first = odom[min(odom)]
    assert (first.header.frame_id, first.child_frame_id) == (topics.ODOM_FRAME, topics.BASE_FRAME)
    assert {m.header.frame_id for m in twists.values()} == {topics.BASE_FRAME}
    assert any(m.twist.linear.x != 0.0 for m in twists.values())


@pytest.mark.slow
def test_graph_runs_a_wrong_model_and_late_sensors_as_the_components_do(tmp_path):
    """
    Robustness cases reach the nodes.

    Plant mass +30 %, wheel radius -5 % and one period of sensor latency; the lockstep graph still
    equals the offline components, in the band.
    """
    from omp_studies.robustness import BOUND, case_metrics

    overrides = {
        'plant.scale_m': 1.3, 'plant.scale_r': 0.95, 'sensors.delay_periods': 1,
        'simulation.duration': 15.0}
    cfg, codes, graph, _ = run_graph(tmp_path, PAPER, EXPERIMENT, composed=True, **overrides)
    assert all(code == 0 for code in codes.values()), codes
    offline = simulate_components(cfg)
    n = min(len(graph.t), len(offline.t))
    assert n >= len(offline.t) - 1  # the last frame may race the shutdown
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 'cmd1', 'cmd3'):
        assert_allclose(
            graph.columns[name][:n], offline.columns[name][:n], rtol=0, atol=1e-9, err_msg=name)
    f = case_metrics(graph)
    assert f.within(BOUND) and f.max_command <= cfg.u_max
