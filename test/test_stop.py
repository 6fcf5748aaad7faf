"""
The controlled stop: braking to rest within the supply by eq 9, 0 V at rest, runs that fail.

The brake alone against the plant, from the paper's speed and from 0.3 m/s, straight and
turning, with exact and with stale wheel speeds and on a heavier plant than its model; then the
whole camera loop running off the end of a line; then the unstable loop of a 0.5 s period,
which used to coast on at 0 V and now ends at rest, its run marked failed.
"""

import json
import math

from helpers import EXPERIMENT, PAPER
import numpy as np
from numpy.testing import assert_allclose
from omp_cli import sim
from omp_control.config import config_from_parameters, load_config
from omp_control.dynamics import Plant
from omp_control.model import wheel_rates
from omp_control.stop import Brake, BrakeParams, deadbeat_gain, stopping_limit
from omp_sim.components import simulate_components
from omp_sim.metrics import failure, stop_events, trajectory_summary
import pytest

pytestmark = pytest.mark.forks  # omp-sim's figure worker forks

CFG = load_config([PAPER, EXPERIMENT])  # 75 ms, 12 V
REST_SPEED, REST_RATE = CFG.params['master.rest_speed'], CFG.params['master.rest_rate']
PAPER_SPEED = 0.0127  # [m/s] v_R (Table 1)


def tail(v_left: float, gain: float) -> tuple[float, int]:
    """
    Return what the feedback phase adds to a plan that left v_left [m/s]: distance [m], periods.

    It takes g of the speed off each period, so it goes on about v_left T (1 - g / 2) / g
    further, for the periods until the speed is under rest_speed.
    """
    periods = 1 if gain == 1.0 else math.ceil(math.log(REST_SPEED / v_left) / math.log(1 - gain))
    return v_left * CFG.period * (1 - gain / 2) / gain, max(1, periods)


def brake_to_rest(v0: float, direction: float, w0: float, plant_scale: float = 1.0,
                  measured_every: int = 1, theta0: float = 0.4, gain: float = 1.0):
    """
    Brake the plant from v0 [m/s] along direction [rad] (body frame) turning at w0 [rad/s].

    Return (path length [m], periods until 0 V, largest |u| [V], final state). The brake gets
    the exact wheel speeds every ``measured_every`` periods (else nothing: it predicts);
    the plant's mass and inertia are ``plant_scale`` times the model's.
    """
    P = CFG.platform
    plant_params = type(P)(P.L, P.r, P.m * plant_scale, P.I * plant_scale, P.delta, P.beta,
                           P.b_row3)
    brake = Brake(BrakeParams(P, CFG.period, CFG.u_max, REST_SPEED, REST_RATE, averaged=False,
                              gain=gain))
    heading = theta0 + direction
    plant = Plant(plant_params, (0.0, 0.0, theta0, v0 * math.cos(heading),
                                 v0 * math.sin(heading), w0), CFG.dt)
    path, peak = 0.0, 0.0
    for k in range(200):
        x = plant.x
        speeds = wheel_rates(x[2], x[3], x[4], x[5], P) if k % measured_every == 0 else None
        u = brake.command(speeds)
        if u == (0.0, 0.0, 0.0):
            return path, k, peak, plant.x
        peak = max(peak, *map(abs, u))
        for _ in range(CFG.substeps):
            before = plant.x
            plant.advance(u, 1)
            path += math.hypot(plant.x[0] - before[0], plant.x[1] - before[1])
    raise AssertionError('the brake never came to rest')


@pytest.mark.parametrize('a', [0.0, CFG.platform.a_lin, CFG.platform.a_rot, -5.0])
def test_the_deadbeat_gain_stops_the_model_in_one_period(a):
    k, T, x0 = deadbeat_gain(a, CFG.period), CFG.period, 0.3
    b = -k * x0
    x_T = x0 * math.exp(a * T) + (b * T if a == 0.0 else b * (math.exp(a * T) - 1.0) / a)
    assert_allclose(x_T, 0.0, atol=1e-15)


@pytest.mark.parametrize('v0', [PAPER_SPEED, 0.1, 0.3, 1.0])
@pytest.mark.parametrize('direction', [0.0, 0.7, math.pi / 2, 2.5, -1.2])
@pytest.mark.parametrize('gain', [1.0, CFG.params['master.brake_gain']])
def test_the_stopping_distance_is_the_models_limit_plus_at_most_half_a_period(v0, direction,
                                                                              gain):
    """On the model it brakes by the plan alone: the feedback's gain does not matter."""
    path, periods, peak, x = brake_to_rest(v0, direction, 0.0, gain=gain)
    d_min, t_min = stopping_limit(CFG.platform, CFG.u_max, v0, direction)
    # no faster than the supply allows, no slower than that and the hold of its last period
    assert d_min * 0.999 <= path <= d_min + v0 * CFG.period / 2
    assert periods <= math.ceil(t_min / CFG.period) + 1
    assert peak <= CFG.u_max and math.hypot(x[3], x[4]) < REST_SPEED and abs(x[5]) < REST_RATE


@pytest.mark.parametrize('v0, w0', [(PAPER_SPEED, 0.0423), (0.3, 3.0), (0.0, 2.0)])
def test_a_turning_platform_is_stopped_turning_too(v0, w0):
    _, periods, peak, x = brake_to_rest(v0, 0.3, w0)
    assert periods <= 4 and peak <= CFG.u_max
    assert math.hypot(x[3], x[4]) < REST_SPEED and abs(x[5]) < REST_RATE


def test_at_rest_it_commands_0_V_and_without_a_measurement_it_does_not_guess():
    brake = Brake(BrakeParams(CFG.platform, CFG.period, CFG.u_max, REST_SPEED, REST_RATE,
                              averaged=False))
    assert brake.command(None) == (0.0, 0.0, 0.0)  # never measured: no direction to brake in
    assert brake.command((0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    fast = brake.command((100.0, -100.0, 0.0))  # [rad/s]: 4 m/s, more than a period's braking
    assert max(map(abs, fast)) == pytest.approx(CFG.u_max)
    # a NaN reading: on the prediction, still braking, never a NaN voltage
    assert brake.command((math.nan, 0.0, 0.0)) == pytest.approx(fast)
    assert brake.command((0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    # at rest it stays at 0 V until the speed passes twice rest_speed: a count more or less
    for speed, braking in ((0.5, False), (1.9, False), (2.1, True), (0.9, False)):
        wheels = wheel_rates(0.0, speed * REST_SPEED, 0.0, 0.0, CFG.platform)
        assert (brake.command(wheels) != (0.0, 0.0, 0.0)) == braking, speed


@pytest.mark.parametrize('v0', [PAPER_SPEED, 0.3])
def test_with_stale_wheel_speeds_it_brakes_on_the_models_prediction(v0):
    measured = brake_to_rest(v0, 0.5, 0.2)
    predicted = brake_to_rest(v0, 0.5, 0.2, measured_every=1000)  # only the first reading
    assert_allclose(predicted[0], measured[0], rtol=1e-6)  # the model is the plant: same stop
    assert predicted[1] == measured[1]


@pytest.mark.parametrize('scale', [0.7, 1.3])
def test_a_plant_heavier_or_lighter_than_the_model_still_comes_to_rest(scale):
    """
    The plan leaves up to |1 - 1/scale| of the speed; the feedback takes it off.

    The plant answers a braking command with 1/scale of the deceleration the model expects, so
    the feedback's gain is g / scale on it.
    """
    gain = CFG.params['master.brake_gain']
    path, periods, peak, _ = brake_to_rest(0.3, 0.5, 0.0, plant_scale=scale, gain=gain)
    d_min, t_min = stopping_limit(CFG.platform, CFG.u_max / scale, 0.3, 0.5)
    more, slower = tail(0.3 * abs(1 - 1 / scale), gain / scale)
    assert peak <= CFG.u_max and path <= d_min + 0.3 * CFG.period / 2 + more
    assert periods <= math.ceil(t_min / CFG.period) + 1 + slower


@pytest.fixture(scope='module')
def off_the_end():
    """Return runs of the camera loop along a line 1 m long, past its end, at two speeds."""
    base = load_config([PAPER, EXPERIMENT, PAPER.parent / 'track_line.yaml'])
    runs = {}
    for v, scale in ((PAPER_SPEED, 1.0), (0.3, 1.0), (0.3, 1.3)):
        cfg = config_from_parameters({
            **base.params, 'simulation.duration': round(0.8 / v + 1.5, 1), 'reference.v_R': v,
            'reference.s0': 0.3, 'initial.pose': [0.3, 0.0, 0.0],
            'initial.velocity': [v, 0.0, 0.0], 'plant.scale_m': scale, 'plant.scale_I': scale})
        runs[v, scale] = (cfg, simulate_components(cfg))
    return runs


@pytest.mark.parametrize('v', [PAPER_SPEED, 0.3])
def test_the_camera_loop_stops_where_the_line_ends_within_the_models_limit(off_the_end, v):
    cfg, result = off_the_end[v, 1.0]
    summary = trajectory_summary(result, cfg.params)
    [stop] = summary['stops']
    assert stop['speed_m_s'] == pytest.approx(v, rel=0.01)
    assert result.columns['x'][result.t == stop['at_s']][0] > 0.95  # at the line's end
    d_min, t_min = stopping_limit(cfg.platform, cfg.u_max, stop['speed_m_s'], 0.0)
    assert d_min <= stop['distance_m'] <= d_min + v * cfg.period / 2
    assert stop['rest_s'] <= (math.ceil(t_min / cfg.period) + 1) * cfg.period + 1e-9
    assert stop['resumed_s'] is None
    # the end of the line is the goal reached, not a failure
    goal = summary['goal_reached']
    assert summary['failed'] is None and goal == {**stop, 'end_distance_m': goal['end_distance_m']}
    at_rest = result.t == stop['at_s'] + stop['rest_s']
    assert goal['end_distance_m'] == pytest.approx(
        math.hypot(1.0 - result.columns['x'][at_rest][0], result.columns['y'][at_rest][0]))
    # the same stop on a line that goes on (its end out of the camera's view) is a failure
    longer = trajectory_summary(result, {**cfg.params, 'path.end': [2.0, 0.0]})
    assert longer['goal_reached'] is None
    assert longer['failed'] == f"stopped at {stop['at_s']:.3f} s and never drove again"
    v_end = result.velocity()[-1]
    assert math.hypot(v_end[0], v_end[1]) < REST_SPEED and abs(v_end[2]) < REST_RATE
    assert np.abs(result.array('u1', 'u2', 'u3')).max() <= cfg.u_max
    after = result.t > stop['at_s'] + stop['rest_s']
    assert np.all(result.array('u1', 'u2', 'u3')[after] == 0.0)  # at rest: 0 V


def test_on_a_plant_30_percent_heavier_the_loop_still_comes_to_rest(off_the_end):
    cfg, result = off_the_end[0.3, 1.3]
    [stop] = trajectory_summary(result, cfg.params)['stops']
    d_min, _ = stopping_limit(cfg.plant_platform, cfg.u_max, stop['speed_m_s'], 0.0)
    more, _ = tail(0.3 * (1 - 1 / 1.3), cfg.params['master.brake_gain'] / 1.3)
    assert stop['rest_s'] is not None and stop['distance_m'] <= d_min + 0.3 * cfg.period + more


def test_the_unstable_loop_ends_at_rest_and_its_run_fails(tmp_path, capsys):
    """controller.period 0.5 s: the loop goes unstable and loses the line; it used to coast on."""
    slow = tmp_path / 'slow.yaml'
    slow.write_text('/**:\n  ros__parameters:\n    controller: {period: 0.5}\n'
                    '    simulation: {duration: 30.0}\n')
    code = sim.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--config', str(slow),
                     '--mode', 'components', '--out', str(tmp_path / 'run'), '--no-figures'])
    out = capsys.readouterr().out
    assert code == 1 and 'RUN FAILED: stopped at ' in out and 'controlled stop at ' in out
    cfg = load_config([PAPER, EXPERIMENT, slow])
    result = simulate_components(cfg)
    v_end = result.velocity()[-1]
    assert math.hypot(v_end[0], v_end[1]) < REST_SPEED and abs(v_end[2]) < REST_RATE
    stop = trajectory_summary(result, cfg.params)['stops'][-1]
    assert stop['rest_s'] is not None


def test_stop_events_from_the_periods_the_master_stopped_in():
    t = np.arange(10) * 0.1
    stopped = np.array([0, 1, 1, 1, 0, 0, 1, 1, 1, 1], dtype=bool)
    position = np.column_stack([np.minimum(t, 0.25), np.zeros(10)])
    velocity = np.zeros((10, 3))
    velocity[:3, 0] = 1.0
    velocity[6:8, 2] = 1.0  # turning at first in the second stop
    events = stop_events(t, stopped, position, velocity, REST_SPEED, REST_RATE)
    assert events == [
        {'at_s': 0.1, 'speed_m_s': 1.0, 'rest_s': pytest.approx(0.2),
         'distance_m': pytest.approx(0.15), 'resumed_s': 0.4},
        {'at_s': pytest.approx(0.6), 'speed_m_s': 0.0, 'rest_s': pytest.approx(0.2),
         'distance_m': 0.0, 'resumed_s': None}]
    assert failure(events) == 'stopped at 0.600 s and never drove again'
    assert failure(events[:1]) is None
    assert failure([{**events[1], 'rest_s': None, 'distance_m': None}]) == (
        'stopped at 0.600 s and never came to rest')
    assert failure(events, line_seen=False) == (
        'the line was never in view: the platform stayed stopped from the start')
    assert failure(events, line_seen=True) == failure(events)


def test_a_start_with_no_line_in_view_stays_stopped_and_says_so():
    """Started 20 cm off the circle: the camera sees floor only; the platform never moves."""
    cfg = config_from_parameters({**CFG.params, 'simulation.duration': 3.0,
                                  'initial.pose': [0.5, 0.0, 1.6]})
    result = simulate_components(cfg)
    summary = trajectory_summary(result, cfg.params)
    assert summary['failed'] == ('the line was never in view: the platform stayed stopped from '
                                 'the start')
    assert np.all(result.array('u1', 'u2', 'u3') == 0.0)
    assert np.allclose(result.array('x', 'y'), [0.5, 0.0])


def test_omp_sim_reports_the_end_of_an_open_path_as_the_goal_reached(tmp_path, capsys):
    """The camera loop along the 1 m line for longer than it lasts: exit 0, the goal named."""
    out = tmp_path / 'run'
    code = sim.main(['--config', str(PAPER), '--config', str(PAPER.parent / 'track_line.yaml'),
                     '--config', str(EXPERIMENT), '--mode', 'components', '--duration', '90',
                     '--no-figures', '--out', str(out)])
    printed = capsys.readouterr().out
    summary = json.loads((out / 'summary.json').read_text())
    assert code == 0 and summary['failed'] is None and 'RUN FAILED' not in printed
    goal = summary['goal_reached']
    assert goal['resumed_s'] is None and 0.0 < goal['end_distance_m'] < 0.1
    assert (f"goal reached: the end of the path, stopped at {goal['at_s']:.3f} s and at rest "
            f"{goal['end_distance_m'] * 1e3:.1f} mm from it") in printed
