"""Servo, master and plant-simulator cores, and their composition in one process."""

import math

import helpers
from helpers import PAPER as PAPER_CONFIG
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import config_from_parameters, load_config
from omp_control.master import BacksteppingMaster
from omp_control.model import drive_acceleration, platform_rates, wheel_rates
from omp_control.servo import clip_voltage, ServoParams, WheelServo
from omp_sim.components import Components, simulate_components, TIMED
from omp_sim.ideal import simulate
from omp_sim.metrics import trajectory_summary
from omp_sim.plant import PlantSimulator
import pytest

EXPERIMENT = PAPER_CONFIG.parent / 'paper_experiment.yaml'
MS = 1_000_000  # [ns]


def config(*overrides, files=(PAPER_CONFIG,)):
    cfg = load_config(list(files))
    params = dict(cfg.params)
    for name, value in overrides:
        params[name] = value
    return config_from_parameters(params)


@pytest.mark.parametrize(
    'u, clipped', [(3.0, 3.0), (13.0, 12.0), (-99.0, -12.0), (float('nan'), 0.0)])
def test_clip_voltage(u, clipped):
    assert clip_voltage(u, 12.0) == clipped


def test_servo_speed_from_encoder_and_repeats_change_nothing():
    servo = WheelServo(ServoParams('voltage', 0.0, 0.0, 12.0))
    assert servo.measure(0, 1.0) == 0.0
    assert servo.measure(75 * MS, 1.15) == pytest.approx(2.0)
    assert servo.measure(75 * MS, 9.0) == pytest.approx(2.0)  # same stamp again: ignored
    assert servo.measure(10 * MS, 9.0) == pytest.approx(2.0)  # older: ignored
    servo.tick(75 * MS)
    assert servo.apply(75 * MS, 20.0) == 12.0
    assert servo.apply(75 * MS, 1.0) == 12.0  # a repeated command is the same command
    assert servo.apply(150 * MS, 1.0) == 1.0


T = 75 * MS  # [ns] control period


def watched_servo():
    return WheelServo(ServoParams('voltage', 0.0, 0.0, 12.0, stale_after=4 * T * 1e-9))


def test_watchdog_cuts_to_0V_on_the_first_tick_after_4_periods():
    servo = watched_servo()
    servo.tick(0)
    assert servo.apply(0, 5.0) == 5.0
    for k in range(1, 5):  # up to 4 periods old: still driving
        assert not servo.tick(k * T) and servo.voltage == 5.0
    assert servo.tick(5 * T) and servo.voltage == 0.0  # older than 4 periods: exactly 0 V
    assert not servo.tick(6 * T)  # already cut


def test_a_command_stale_on_arrival_is_dropped():
    servo = watched_servo()
    servo.tick(10 * T)
    assert servo.apply(5 * T, 5.0) is None and servo.voltage == 0.0  # 5 periods old when it came
    assert servo.apply(7 * T, 5.0) == 5.0  # 3 periods old: applied
    assert servo.dropped == 1


def test_fresh_nan_commands_do_not_refresh_the_watchdog():
    servo = watched_servo()
    servo.tick(0)
    servo.apply(0, 5.0)
    cut_at = None
    for k in range(1, 10):
        servo.tick(k * T)
        assert servo.apply(k * T, float('nan')) is None
        if servo.voltage == 0.0 and cut_at is None:
            cut_at = k
    assert cut_at == 5


def test_commands_before_the_first_tick_or_from_the_future_are_dropped():
    servo = watched_servo()
    # no encoder reading yet
    assert servo.apply(0, 5.0) is None and servo.refused.startswith('no clock')
    servo.tick(10 * T)
    assert servo.apply(15 * T, 5.0) is None and 'ahead' in servo.refused  # would never grow old
    assert servo.voltage == 0.0
    assert servo.apply(14 * T, 5.0) == 5.0  # 4 periods ahead: still the servo's time
    assert servo.dropped == 2


def test_an_absurd_encoder_jump_is_no_reading():
    servo = watched_servo()
    servo.measure(0, -1e308)
    servo.measure(T, 1e308)  # the difference overflows
    assert servo.speed == 0.0
    # against the last good one
    assert servo.measure(2 * T, -1e308 + 1e293) == pytest.approx(1e293 / (2 * T * 1e-9), rel=0.01)


def test_velocity_servo_pi_and_anti_windup():
    servo = WheelServo(ServoParams('velocity', kp=2.0, ki=10.0, u_max=12.0))
    servo.measure(0, 0.0)
    servo.tick(0)
    assert servo.apply(0, 1.0) == pytest.approx(2.0)  # kp * error, no integral yet
    assert servo.apply(100 * MS, 1.0) == pytest.approx(2.0 + 10.0 * 0.1)
    for k in range(2, 50):  # a huge setpoint saturates; the integral must not run away
        servo.apply(k * 100 * MS, 100.0)
    assert servo.voltage == 12.0
    assert servo.apply(50 * 100 * MS, 0.0) < 12.0  # back off at once when the setpoint drops


def test_stamps_are_clock_start_plus_sim_time_in_whole_ns():
    sim = PlantSimulator(load_config([PAPER_CONFIG, EXPERIMENT]))
    assert sim.frame().stamp == 1_000_000_000
    for _ in range(3):
        sim.advance((0.0, 0.0, 0.0))
    assert (sim.k, sim.stamp, sim.frame().stamp) == (3, 1_225_000_000, 1_225_000_000)
    sim.advance((0.0, 0.0, 0.0), steps=1)  # realtime: one 1 ms step
    assert sim.stamp == 1_226_000_000 and sim.k == 3


def test_plant_simulator_encoders_integrate_the_wheel_speeds():
    cfg = config(('controller.period', 0.075), ('initial.velocity', [0.01, 0.02, 0.1]))
    sim = PlantSimulator(cfg)
    w0 = wheel_rates(sim.plant.x[2], *sim.plant.x[3:], cfg.platform)
    for _ in range(4):
        sim.advance((0.0, 0.0, 0.0))  # coasting: speeds decay slowly
    w1 = wheel_rates(sim.plant.x[2], *sim.plant.x[3:], cfg.platform)
    expected = 0.5 * (np.array(w0) + w1) * 0.3  # nearly linear decay over 0.3 s
    assert_allclose(sim.wheel_angles, expected, rtol=1e-3)
    frame = sim.frame()
    assert frame.k == 4 and frame.stamp == 1_300_000_000
    assert_allclose(frame.encoder_angles, sim.wheel_angles, atol=2 * math.pi / 20000)


def test_ground_truth_components_equal_the_ideal_simulator():
    cfg = load_config(PAPER_CONFIG).with_overrides(duration=10.0, period=0.075)
    ideal, comps = simulate(cfg), simulate_components(cfg)
    for name in ('x', 'y', 'theta', 'e_x', 'e_theta', 'u1', 'u3', 'V2'):
        assert_allclose(comps.columns[name], ideal.columns[name], rtol=1e-9, atol=1e-12)


@pytest.fixture(scope='module', name='camera_run')
def camera_run_fixture():
    return helpers.camera_run(**{'simulation.duration': 30.0})


def test_camera_experiment_converges(camera_run):
    cfg, r = camera_run
    s = trajectory_summary(r, cfg.params)
    assert s['convergence_time_s'] is not None and s['convergence_time_s'] < 5.0
    assert r.columns['line_found'].min() == 1.0
    assert np.abs(r.array('u1', 'u2', 'u3')).max() <= cfg.u_max


def test_camera_e_p_against_the_true_e_p_after_convergence(camera_run):
    _, r = camera_run
    after = r.t >= 5.0
    diff = np.abs(
        r.array('e_x_meas', 'e_y_meas', 'e_theta_meas') - r.array('e_x', 'e_y', 'e_theta'))[after]
    assert diff[:, :2].max() <= 1e-3
    assert diff[:, 2].max() <= math.radians(1.0)


def test_the_same_seed_gives_the_same_run_and_another_seed_does_not():
    base = load_config([PAPER_CONFIG, EXPERIMENT]).with_overrides(duration=3.0)
    other = config_from_parameters({**base.params, 'run.seed': 2})
    a, b, c = simulate_components(base), simulate_components(base), simulate_components(other)
    assert np.array_equal(a.array('u1', 'u2', 'u3'), b.array('u1', 'u2', 'u3'))
    assert not np.array_equal(a.array('u1', 'u2', 'u3'), c.array('u1', 'u2', 'u3'))


@pytest.mark.parametrize('source', ['camera', 'ground_truth'])
def test_a_timed_run_times_each_part_and_runs_as_an_untimed_one(source):
    cfg = config(('master.error_source', source), files=(PAPER_CONFIG, EXPERIMENT))
    cfg = cfg.with_overrides(duration=1.5)
    timings = {}
    timed, plain = simulate_components(cfg, timings=timings), simulate_components(cfg)
    parts = set(TIMED) - ({'detector'} if source == 'ground_truth' else set())
    assert set(timings) == parts and all(v > 0.0 for v in timings.values())
    for name, column in plain.columns.items():
        assert np.array_equal(timed.columns[name], column, equal_nan=True), name


@pytest.mark.parametrize('source', ['path', 'camera', 'fused'])
def test_the_camera_loop_measures_the_lines_curvature_for_a_master_that_reads_it(source):
    """The detector fits kappa unless the master takes the path's (curvature_source path)."""
    cfg = config(('master.curvature_source', source), files=(PAPER_CONFIG, EXPERIMENT))
    comps = Components(cfg)
    detections = [comps.step()[2] for _ in range(5)]
    assert all(d.found for d in detections)
    kappa = np.array([d.kappa for d in detections])
    if source == 'path':
        assert np.isnan(kappa).all()
    else:
        assert np.isfinite(kappa).all()  # the noisy start's: not yet the circle's


def test_velocity_mode_tracks_alpha_with_the_servo_loops():
    cfg = config(('servo.mode', 'velocity'), files=(PAPER_CONFIG, EXPERIMENT)).with_overrides(
        duration=30.0)
    r = simulate_components(cfg)
    s = trajectory_summary(r, cfg.params)
    err = s['max_abs_error_after_convergence']
    assert s['convergence_time_s'] is not None, 'velocity mode did not converge'
    assert err['x_m'] <= 1e-3 and err['theta_rad'] <= math.radians(1.0)


def test_master_stops_safe():
    master = BacksteppingMaster(load_config([PAPER_CONFIG, EXPERIMENT]))
    out = master.stopped('line lost')
    assert out.command == (0.0, 0.0, 0.0) and out.step is None and out.reason == 'line lost'


def test_line_watch_stops_after_m_and_resumes_with_hysteresis():
    from omp_control.master import LineWatch

    watch = LineWatch(stop_after=3, resume_after=3)
    seen = [True, False, False, False, True, True, False, True, True, True, True]
    drive = [watch.update(s) for s in seen]
    assert drive == [True, True, True, False, False, False, False, False, False, True, True]


def test_master_holds_the_last_line_then_stops():
    cfg = load_config([PAPER_CONFIG, EXPERIMENT])  # line_lost_frames 3, line_resume_frames 3
    master = BacksteppingMaster(cfg)
    speeds = (0.2, -0.09, 0.51)
    first = master.from_camera((0.001, 0.002, 0.01), 1.6, speeds)
    held = [master.from_camera(None, 1.6, speeds) for _ in range(2)]
    # the last line, held
    assert all(h.step is not None and h.step.e_p == first.step.e_p for h in held)
    assert master.from_camera(None, 1.6, speeds).reason == 'line lost'  # the 3rd frame without it
    # not yet back
    assert master.from_camera((0.001, 0.002, 0.01), 1.6, speeds).reason == 'line lost'
    # stopped, the wheels still turning: braking against the motion; at rest: 0 V
    braking = master.from_camera((0.001, 0.002, 0.01), 1.6, speeds).command
    v = platform_rates(0.0, *speeds, cfg.platform)
    assert np.dot(drive_acceleration(0.0, *braking, cfg.platform), v) < 0
    # 3 frames in a row
    assert master.from_camera((0.001, 0.002, 0.01), 1.6, speeds).step is not None


def test_stale_input_names_the_first_old_one():
    from omp_control.master import stale_input

    assert stale_input(100, {'camera': 90, 'compass': 95}, limit=20) is None
    assert stale_input(100, {'camera': 70, 'compass': 95}, limit=20) == 'camera'
    assert stale_input(100, {'camera': 90, 'compass': None}, limit=20) == 'compass'


@pytest.mark.parametrize('before', [0.05, 0.01, 0.0])  # [m] from the crossing: 1 cm, on it
@pytest.mark.parametrize('branch', [0.0, 0.5])
def test_the_camera_loop_drives_straight_through_the_figure_eights_crossing(branch, before):
    """Started before the crossing or on it (two lines in view), to well past it: no loss."""
    base = load_config([PAPER_CONFIG, EXPERIMENT, PAPER_CONFIG.parent / 'track_figure_eight.yaml'])
    s0 = (branch * base.path.length - before) % base.path.length
    g = base.path.sample(s0)
    cfg = config_from_parameters({
        **base.params, 'reference.s0': s0, 'simulation.duration': 12.0,
        'initial.pose': [float(g.x), float(g.y), float(g.heading)]})
    r = simulate_components(cfg)
    assert r.columns['line_found'].min() == 1.0
    assert trajectory_summary(r, cfg.params)['stops'] == []
    off_centre = np.hypot(r.columns['x'], r.columns['y'])
    assert off_centre[-1] > 0.08  # past the crossing
    # the true errors, against the branch it is on (omp_control.paths.closest_along), through
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0)


def test_the_camera_loop_follows_a_dashed_circle():
    """Dashes 5 cm long, gaps of 2 cm: the line in every frame, within the band from 10 s."""
    cfg = config(('track.dash_length', 0.05), ('track.gap_length', 0.02),
                 files=(PAPER_CONFIG, EXPERIMENT))
    r = simulate_components(cfg)
    assert r.columns['line_found'].min() == 1.0
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= 10.0]).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0), err
