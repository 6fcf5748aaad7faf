"""
The control laws behind one interface: each does what its equations say, and follows the path.

On the model (eq 9) each law's voltages give the acceleration its error dynamics ask for;
each converges on the paper's circle in its simulation and with the camera at 75 ms; bad
gains and unknown names are refused naming the field; a law of one's own registers by entry
point.
"""

import math
import sys

from helpers import EXPERIMENT, in_process, PAPER
import numpy as np
from numpy.testing import assert_allclose
from omp_control import laws
from omp_control.config import config_from_parameters, load_config, write_parameters
from omp_control.controller import ControlStep
from omp_control.dynamics import f
from omp_control.errors import ConfigError
from omp_nodes.backstepping_master import MasterNode
from omp_sim.components import simulate_components
from omp_sim.ideal import simulate
from omp_sim.metrics import trajectory_summary
from omp_studies import arena, tuning
import pytest
from rclpy.parameter import Parameter

# the studies' pools fork; the master node built in this process last starts DDS threads
pytestmark = pytest.mark.forks(then_dds=True)

BASE = load_config(PAPER).params
CFG = config_from_parameters(BASE)
STATES = [((0.31, 0.02, 1.7), (0.001, 0.012, 0.05)), ((-0.2, 0.25, 3.9), (-0.01, 0.0, -0.02))]
REFERENCE = ((0.3, 0.0, math.pi / 2), (0.0, 0.0127, 0.0423), (-0.00054, 0.0, 0.0))


def params_of(name: str, **gains) -> dict:
    """Return the paper's parameters with law ``name`` (its own at their defaults) and gains."""
    return config_from_parameters({**BASE, 'controller.law': name, **gains}).params


def law(name: str, **gains):
    return laws.make_law(CFG.platform, params_of(name, **gains))


def step_at(name: str, x1, x2) -> ControlStep:
    """Return law ``name``'s step at posture x1, velocity x2 and REFERENCE."""
    return law(name).compute(x1, x2, *REFERENCE)


def gains(name: str, *keys: str) -> list[np.ndarray]:
    """Return the defaults of law ``name``'s own gains controller.<name>.<key>."""
    params = params_of(name)
    return [np.array(params[f'controller.{name}.{key}']) for key in keys]


def acceleration(step: ControlStep, x1, x2) -> np.ndarray:
    """Return the model's x2' (eq 9) under the step's voltages."""
    return np.array(f(0.0, (*x1, *x2), step.u, CFG.platform)[3:])


@pytest.mark.parametrize('x1, x2', STATES)
def test_computed_torque_gives_the_pd_error_dynamics_on_the_model(x1, x2):
    step, (_, x_r_dot, x_r_ddot) = step_at('computed_torque', x1, x2), REFERENCE
    ep, ev = np.array(step.e_p), np.array(x2) - np.array(x_r_dot)
    kp, kd = gains('computed_torque', 'kp', 'kd')
    # e_p'' = x2' - x_r'' = -Kd e_p' - Kp e_p
    assert_allclose(acceleration(step, x1, x2) - x_r_ddot, -kd * ev - kp * ep, atol=1e-12)


@pytest.mark.parametrize('x1, x2', STATES)
def test_sliding_mode_reaches_its_surface_at_its_gain(x1, x2):
    step, (_, x_r_dot, x_r_ddot) = step_at('sliding_mode', x1, x2), REFERENCE
    lam, K, phi = gains('sliding_mode', 'lambda', 'gain', 'boundary')
    ev = np.array(x2) - np.array(x_r_dot)
    s = np.array(step.e_b)
    assert_allclose(s, ev + lam * np.array(step.e_p), atol=1e-15)
    # s' = e_v' + Lambda e_p' = -K sat(s / phi)
    s_dot = acceleration(step, x1, x2) - x_r_ddot + lam * ev
    assert_allclose(s_dot, -K * np.clip(s / phi, -1.0, 1.0), atol=1e-12)


@pytest.mark.parametrize('x1, x2', STATES)
def test_kinematic_p_commands_feed_forward_plus_p_and_tracks_it_at_its_rate(x1, x2):
    step, (_, x_r_dot, _) = step_at('kinematic_p', x1, x2), REFERENCE
    kp, kv = gains('kinematic_p', 'kp', 'kv')
    assert_allclose(step.alpha, np.array(x_r_dot) - kp * np.array(step.e_p), atol=1e-15)
    assert_allclose(acceleration(step, x1, x2), -kv * (np.array(x2) - step.alpha), atol=1e-12)


def test_kinematic_p_drives_velocity_servos_with_its_wheel_speeds():
    """The shape of WPILib's holonomic controller: the servos' PI loops track alpha."""
    camera = load_config([PAPER, EXPERIMENT]).params
    cfg = config_from_parameters({**camera, 'controller.law': 'kinematic_p',
                                  'servo.mode': 'velocity', 'simulation.duration': 25.0})
    r = simulate_components(cfg)
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= 10.0]).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0), err


@pytest.mark.parametrize('name', ['backstepping', 'computed_torque', 'sliding_mode',
                                  'kinematic_p'])
def test_each_law_follows_the_papers_circle(name):
    """The paper's simulation (1 ms, ground truth) and the camera and compass at 75 ms."""
    cfg = config_from_parameters({**BASE, 'controller.law': name, 'simulation.duration': 20.0})
    s = trajectory_summary(simulate(cfg), cfg.params)
    assert s['convergence_time_s'] <= 5.0
    control = s['control']  # the arena's figures for the run
    assert control['converged'] and control['convergence_time_s'] == s['convergence_time_s']
    assert 0.0 < control['iae']['x'] < 0.05 * 5.0 and control['energy_v2_s'] > 0.0
    camera = load_config([PAPER, EXPERIMENT]).params
    cfg = config_from_parameters({**camera, 'controller.law': name, 'simulation.duration': 25.0})
    r = simulate_components(cfg)
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= 10.0]).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0), err


def test_mppi_is_repeatable_for_a_seed_and_warm_started():
    x1, x2 = STATES[0]
    a, b, c = law('mppi'), law('mppi'), law('mppi', **{'run.seed': 7})
    ua = [a.compute(x1, x2, *REFERENCE).u for _ in range(3)]
    assert ua == [b.compute(x1, x2, *REFERENCE).u for _ in range(3)]
    assert ua != [c.compute(x1, x2, *REFERENCE).u for _ in range(3)]
    assert ua[0] != ua[1]  # the plan carries over and is refined
    assert np.abs(np.array(ua)).max() <= BASE['plant.u_max']


def test_mpc_on_the_reference_sends_the_feed_forward():
    """Without an error the plan is the reference's own voltages: acceleration x_r''."""
    x_r, x_r_dot, x_r_ddot = REFERENCE
    step = law('mpc').compute(x_r, x_r_dot, *REFERENCE)
    assert_allclose(acceleration(step, x_r, x_r_dot), x_r_ddot, atol=1e-7)
    assert step.V2 == 0.0


def test_mpc_is_linear_in_small_errors_and_keeps_its_limits_for_large_ones():
    x_r, x_r_dot, x_r_ddot = REFERENCE
    u_ff = np.array(law('mpc').compute(x_r, x_r_dot, *REFERENCE).u)
    dz = np.array([0.001, -0.0005, 0.002])  # [m, m, rad]

    def du(k):
        x1 = np.array(x_r) + k * dz
        return np.array(law('mpc').compute(x1, x_r_dot, *REFERENCE).u) - u_ff
    assert_allclose(du(2.0), 2.0 * du(1.0), rtol=1e-4)
    assert_allclose(du(-1.0), -du(1.0), rtol=1e-4)
    # far off, the voltages ride the supply's limit, and the whole plan keeps within it
    mpc = law('mpc')
    step = mpc.compute(np.array(x_r) + (0.3, -0.2, 1.0), x_r_dot, *REFERENCE)
    u_max = BASE['plant.u_max']
    assert np.abs(step.u).max() == pytest.approx(u_max, rel=1e-3)
    assert np.abs(mpc.plan).max() <= u_max * (1.0 + 1e-4)  # the solver's tolerance
    assert np.abs(mpc.plan).max() >= u_max * (1.0 - 1e-3)


def test_mpc_warm_starts_from_its_last_plan():
    """A period on, where its plan said: its shifted plan solves in fewer iterations."""
    r0, r1, r2 = (np.array(v) for v in REFERENCE)
    mpc = law('mpc')
    mpc.compute(r0 + (0.01, -0.005, 0.05), r1, r0, r1, r2)
    dt = params_of('mpc')['controller.mpc.dt']  # [s]
    ahead = (r0 + r1 * dt + 0.5 * r2 * dt * dt, r1 + r2 * dt, r2)  # the reference a step on
    z1 = mpc.x[:6]  # the plan's first state: the errors a step on
    state = (ahead[0] + z1[:3], ahead[1] + z1[3:])
    mpc.compute(*state, *ahead)
    cold = law('mpc')
    cold.compute(*state, *ahead)
    assert 0 < mpc.iterations < cold.iterations


def test_mppi_at_a_period_shorter_than_its_step_shifts_its_plan_by_the_period():
    """At 10 ms with 75 ms steps: a plan shifted a whole step each period would run ahead."""
    over = {'controller.law': 'mppi', 'controller.period': 0.01, 'simulation.duration': 3.0}
    camera = load_config([PAPER, EXPERIMENT]).params
    r = simulate_components(config_from_parameters({**camera, **over}))
    late = r.t >= 2.0
    assert np.hypot(r.columns['e_x'], r.columns['e_y'])[late].max() <= 1e-3


@pytest.mark.parametrize('name', ['mpc', 'mppi'])
def test_the_predictive_laws_follow_the_papers_circle(name):
    """At 75 ms, in the simulation on the true state and with the camera and compass."""
    over = {'controller.law': name, 'controller.period': 0.075, 'simulation.duration': 20.0}
    cfg = config_from_parameters({**BASE, **over})
    s = trajectory_summary(simulate(cfg), cfg.params)
    assert s['convergence_time_s'] <= 10.0
    camera = load_config([PAPER, EXPERIMENT]).params
    cfg = config_from_parameters({**camera, **over, 'simulation.duration': 25.0})
    r = simulate_components(cfg)
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= 10.0]).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0), err


def test_the_laws_differ():
    """The same state: each law its own answer (the selection is not a no-op)."""
    x1, x2 = STATES[0]
    u = {name: step_at(name, x1, x2).u for name in laws.BUILT_IN}
    assert len({tuple(np.round(v, 9)) for v in u.values()}) == len(laws.BUILT_IN) == 6


@pytest.mark.parametrize('law, name, value', [
    ('lqr', 'controller.law', 'lqr'),
    ('computed_torque', 'controller.computed_torque.kp', [1.0, -1.0, 1.0]),
    ('sliding_mode', 'controller.sliding_mode.boundary', [0.01, 0.0, 0.05]),
    ('kinematic_p', 'controller.kinematic_p.kv', [1.0, 1.0]),
    ('mpc', 'controller.mpc.r', [1.0, 0.0, 1.0]),
    ('mpc', 'controller.mpc.horizon', 0),
    ('mpc', 'controller.mpc.dt', -0.075),
    ('mppi', 'controller.mppi.q', [1.0, 1.0, float('nan')]),
    ('mppi', 'controller.mppi.samples', 0),
])
def test_an_unknown_law_or_a_bad_gain_is_refused_naming_the_field(law, name, value):
    with pytest.raises(ConfigError) as err:
        config_from_parameters({**BASE, 'controller.law': law, name: value})
    assert err.value.field == name


MY_LAW = """
from omp_control.laws import make_law
from omp_control.parameters import Spec

PARAMETERS = (Spec('controller.my_share', 'double', '1',
                   'my_law: share of the backstepping voltages sent', 0.0, 1.0),)
TUNABLE = ('controller.my_share',)


class Shared:
    def __init__(self, platform, params):
        self.inner = make_law(platform, {**params, 'controller.law': 'backstepping'})
        self.share = params['controller.my_share']

    def compute(self, *args):
        step = self.inner.compute(*args)
        return step._replace(u=tuple(self.share * u for u in step.u))


def make(platform, params):
    return Shared(platform, params)
"""


@pytest.fixture
def my_law(tmp_path, monkeypatch):
    """Install a user's law as its package would: one file and an entry point."""
    site = tmp_path / 'site'
    (site / 'my_law-1.0.dist-info').mkdir(parents=True)
    (site / 'my_law.py').write_text(MY_LAW, encoding='utf-8')
    (site / 'my_law-1.0.dist-info' / 'METADATA').write_text(
        'Metadata-Version: 2.1\nName: my_law\nVersion: 1.0\n', encoding='utf-8')
    (site / 'my_law-1.0.dist-info' / 'entry_points.txt').write_text(
        f'[{laws.ENTRY_POINTS}]\nmine = my_law:make\n', encoding='utf-8')
    monkeypatch.syspath_prepend(str(site))
    yield site
    sys.modules.pop('my_law', None)


def test_a_law_of_ones_own_registers_by_entry_point_with_its_own_parameters(my_law):
    assert 'mine' in laws.available()
    assert laws.tunable('mine') == ('controller.my_share',)
    x1, x2 = STATES[0]
    u = law('mine', **{'controller.my_share': 0.25}).compute(x1, x2, *REFERENCE).u
    assert_allclose(u, 0.25 * np.array(law('backstepping').compute(x1, x2, *REFERENCE).u))
    over = {'controller.law': 'mine', 'controller.my_share': 0.5, 'simulation.duration': 1.0}
    cfg = config_from_parameters({**BASE, **over})
    assert cfg.params['controller.my_share'] == 0.5
    assert len(simulate(cfg).t) == cfg.periods


@pytest.mark.parametrize('share, what', [(None, 'missing value'), (1.5, 'must be in [0, 1]')])
def test_a_law_of_ones_own_has_its_parameters_checked_like_the_tables(my_law, share, what):
    over = {'controller.law': 'mine'}
    if share is not None:
        over['controller.my_share'] = share
    with pytest.raises(ConfigError) as err:
        config_from_parameters({**BASE, **over})
    assert err.value.field == 'controller.my_share' and what in str(err.value)


def test_a_law_of_ones_own_is_tuned_and_compared_like_the_others(my_law, tmp_path):
    """Its parameters stay in the file while another law runs: compared beside backstepping."""
    mine = tmp_path / 'mine.yaml'
    write_parameters(mine, {'controller.law': 'mine', 'controller.my_share': 0.5})
    files = [PAPER, EXPERIMENT, mine]
    tuned = tuning.tune(files, 'mine', budget=3, duration=3.0)
    assert tuned.evaluations == 3 and set(tuned.gains) == {'controller.my_share'}
    rows, _ = arena.compare(files, ['mine', 'backstepping'], ['circle'], duration=3.0)
    assert [r['law'] for r in rows] == ['mine', 'backstepping']
    assert rows[0]['iae_x'] != rows[1]['iae_x']


def test_the_master_node_declares_a_chosen_laws_own_parameters(my_law, tmp_path, domain):
    over = {'controller.law': 'mine', 'controller.my_share': 0.5}
    with in_process(MasterNode, tmp_path, domain, over) as (node, _):
        assert node.get_parameter('controller.my_share').value == 0.5
        described = node.describe_parameter('controller.my_share')
        assert '[1]' in described.description and described.floating_point_range
        refused = node.set_parameters([Parameter('controller.my_share', value=2.0)])
        assert not refused[0].successful
