"""
The platform on a real floor (omp_sim.floor): each disturbance does what its physics says.

With every disturbance off the rough plant is eq 9 (and the simulators use eq 9's own plant,
so that the paper's figures are unchanged); each disturbance alone is held to its law: the
dead-zone swallows small voltages, Coulomb friction decelerates at a constant rate, a wheel's
traction stays within mu m g / 3, the rollers ripple the force with the wheel's angle, the
floor pulls the platform downhill and tilts its compass, the gears' play delays a reversal.
"""

import math

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import config_from_parameters, load_config
from omp_control.dynamics import Plant
from omp_sim.components import simulate_components
from omp_sim.floor import dead_zone, Floor, G, HeightField, make_plant, RoughPlant
from omp_sim.lowpass import CUTOFF
from omp_sim.metrics import experiment_figures, paper_experiment_figures
from omp_sim.sensors import magnetic_field
import pytest
from reference_plant import plain_rough_advance

CFG = load_config(PAPER)
P = CFG.platform
X0 = (0.1, -0.2, 0.7, 0.01, -0.02, 0.05)


def rough(**kw) -> RoughPlant:
    return RoughPlant(P, Floor(**kw), X0, 1e-3, seed=1)


EVERY = {'dead_zone': 0.05, 'coulomb': 0.02, 'ripple': 0.04, 'rollers': 12, 'mu': 0.3,
         'floor_slope': 0.002, 'floor_wavelength': 0.4, 'backlash': 0.03, 'backlash_speed': 3.0}


@pytest.mark.parametrize('floor', [
    EVERY, {'dead_zone': 0.3}, {'coulomb': 0.02}, {'ripple': 0.05, 'rollers': 7},
    {'mu': 0.01}, {'floor_slope': 0.01}, {'backlash': 0.05, 'backlash_speed': 2.0}])
def test_each_period_is_the_plain_equations_to_the_bit(floor):
    """The rough plant's period is its equations written out plainly, operation for operation."""
    fast, plain = rough(**floor), rough(**floor)
    rng = np.random.default_rng(3)
    for k in range(60):  # voltages of either sign, through the dead-zone and the gears' play
        u = (0.0, -0.0, 0.01) if k % 9 == 0 else tuple(rng.uniform(-6.0, 6.0, 3).tolist())
        assert fast.advance(u, 75) == plain_rough_advance(plain, u, 75)
        assert fast.state == plain.state and fast.gap == plain.gap
        assert fast.encoder_angles == plain.encoder_angles


@pytest.mark.parametrize('u', [(0.3, -0.2, 0.5), (0.0, 0.0, 0.0), (-2.0, 1.0, 1.5)])
def test_with_nothing_on_it_is_eq_9(u):
    smooth, bumpy = Plant(P, X0, 1e-3), rough()
    assert_allclose(bumpy.advance(u, 500), smooth.advance(u, 500), rtol=0, atol=1e-12)
    assert not Floor().rough and Floor(coulomb=0.1).rough


def test_the_simulators_keep_eq_9s_plant_unless_a_disturbance_is_on():
    assert isinstance(make_plant(CFG), Plant)
    cfg = config_from_parameters({**CFG.params, 'plant.ripple': 0.01})
    assert isinstance(make_plant(cfg), RoughPlant)


@pytest.mark.parametrize('u, width, out', [(0.3, 0.5, 0.0), (-0.4, 0.5, 0.0), (1.5, 0.5, 1.0),
                                           (-2.0, 0.5, -1.5), (0.2, 0.0, 0.2)])
def test_the_dead_zone_takes_its_width_off(u, width, out):
    assert dead_zone(u, width) == pytest.approx(out)


def test_below_the_dead_zone_a_platform_at_rest_stays_at_rest():
    plant = RoughPlant(P, Floor(dead_zone=0.4), (0, 0, 0, 0, 0, 0), 1e-3, 1)
    assert plant.advance((0.39, -0.3, 0.2), 1000) == (0.0,) * 6
    assert any(plant.advance((0.6, 0.0, 0.0), 100))  # above it, it moves


@pytest.mark.parametrize('heading', [0.0, 0.4, 2.0])
def test_coulomb_friction_decelerates_at_a_constant_rate(heading):
    """Coasting along +x: each wheel brakes with F_c against its rim's sign (beta off)."""
    p = P.__class__(**{**P.__dict__, 'beta': 0.0})
    F = 0.05  # [N]
    plant = RoughPlant(p, Floor(coulomb=F), (0, 0, heading, 0.05, 0.0, 0.0), 1e-3, 1)
    v0 = plant.x[3]
    plant.advance((0, 0, 0), 100)
    # the wheels' drive directions in the world; their sign against the motion
    d = [(-math.sin(heading + a), math.cos(heading + a)) for a in (0, 2 * math.pi / 3,
                                                                   4 * math.pi / 3)]
    force = -F * np.sum([np.sign(dx) * np.array([dx, dy]) for dx, dy in d], axis=0)
    assert_allclose((plant.x[3] - v0) / 0.1, force[0] / p.m, rtol=1e-3)


def test_traction_never_passes_mu_m_g_over_three_a_wheel():
    plant = RoughPlant(P, Floor(mu=0.1), (0, 0, 0, 0, 0, 0), 1e-3, 1)
    plant.advance((12.0, -12.0, 12.0), 1)
    free = Plant(P, (0, 0, 0, 0, 0, 0), 1e-3)
    free.advance((12.0, -12.0, 12.0), 1)
    a = np.hypot(plant.x[3], plant.x[4]) / 1e-3
    assert a <= 3 * 0.1 * G * (1 + 1e-6)  # three wheels at most
    assert a < np.hypot(free.x[3], free.x[4]) / 1e-3  # the motors could do more


def test_the_rollers_ripple_the_force_with_the_wheels_angle():
    """A wheel turns by rim / r_i and pushes delta u r / r_i: n ripples a turn."""
    n, eps = 8, 0.05
    plant = RoughPlant(P, Floor(ripple=eps, rollers=n), (0, 0, 0, 0, 0, 0), 1e-3, 1)
    for phi in (0.0, math.pi / n):  # a roller's top, then between two
        plant.state = (0, 0, 0, 0, 0, 0, phi, 0.0, 0.0)
        dx = plant.f(plant.state, (1.0, 0.0, 0.0))
        expected = 1.0 / (1 + eps * math.cos(n * phi)) / P.rot_inertia * P.L
        assert dx[5] == pytest.approx(expected)


def test_the_floor_field_has_its_slope_and_pulls_the_platform_downhill():
    field = HeightField(0.01, 0.5, seed=3)
    x, y = np.meshgrid(np.linspace(0, 5, 120), np.linspace(0, 5, 120))
    h = field.height(x, y)
    gy, gx = np.gradient(h, y[:, 0], x[0])
    assert np.sqrt(np.mean(gx**2 + gy**2)) == pytest.approx(0.01, rel=0.15)
    assert field.gradient(1.3, 2.1) == pytest.approx(
        ((field.height(1.3 + 1e-6, 2.1) - field.height(1.3 - 1e-6, 2.1)) / 2e-6,
         (field.height(1.3, 2.1 + 1e-6) - field.height(1.3, 2.1 - 1e-6)) / 2e-6), rel=1e-5)
    plant = RoughPlant(P, Floor(floor_slope=0.01), (1.3, 2.1, 0, 0, 0, 0), 1e-3, 3)
    plant.advance((0, 0, 0), 1)
    g = plant.field.gradient(1.3, 2.1)
    assert_allclose(np.array(plant.x[3:5]) / 1e-3, -G * np.array(g), rtol=1e-3)


@pytest.mark.parametrize('theta', [0.0, 1.0, -2.5])
def test_a_tilted_compass_reads_the_vertical_field(theta):
    flat = magnetic_field(theta, 2e-5, -4e-5)
    assert flat == magnetic_field(theta, 2e-5, -4e-5, (0.0, 0.0), (0.0, 0.0))
    slope = (0.01 * math.cos(theta), 0.01 * math.sin(theta))  # uphill along its x axis
    tilted = magnetic_field(theta, 2e-5, -4e-5, slope)
    assert tilted[0] - flat[0] == pytest.approx(-4e-5 * 0.01, rel=1e-2)
    heading_error = math.atan2(tilted[0], tilted[1]) - math.atan2(flat[0], flat[1])
    assert abs(heading_error) > math.radians(0.5)  # 2 deg a degree of slope, roughly


def test_hard_iron_is_a_field_fixed_to_the_platform():
    a = magnetic_field(0.3, 2e-5, -4e-5, hard_iron=(1e-6, -2e-6))
    b = magnetic_field(0.3, 2e-5, -4e-5)
    assert_allclose(np.subtract(a, b), (1e-6, -2e-6, 0.0), atol=1e-18)


def test_backlash_delays_a_reversal_and_shows_on_the_encoders():
    b, speed = 0.02, 2.0  # [rad], [rad/(s V)]
    plant = RoughPlant(P, Floor(backlash=b, backlash_speed=speed), (0, 0, 0, 0, 0, 0),
                       1e-3, 1)
    plant.advance((1.0, 1.0, 1.0), 100)  # closes the gaps on the + side, then turns it
    assert plant.gap == pytest.approx([b / 2] * 3)
    w = plant.x[5]
    # reversed: the gap takes b / (speed 1 V) = 10 ms to cross, driving nothing meanwhile
    plant.advance((-1.0, -1.0, -1.0), 9)
    assert plant.x[5] == pytest.approx(w * math.exp(9e-3 * P.a_rot), rel=1e-6)
    assert all(-b / 2 < g < b / 2 for g in plant.gap)
    enc = plant.encoder_angles
    assert_allclose(np.subtract(enc, plant.state[6:]), plant.gap)
    plant.advance((-1.0, -1.0, -1.0), 20)
    assert plant.x[5] < w and plant.gap == pytest.approx([-b / 2] * 3)


def test_the_camera_loop_on_a_rough_floor_through_the_components():
    """Every disturbance on at once: the loop still follows, off the 1 mm band."""
    over = {'plant.dead_zone': 0.05, 'plant.coulomb': 0.005, 'plant.ripple': 0.02,
            'plant.mu': 0.6, 'plant.floor_slope': 0.0005, 'plant.backlash': 0.02,
            'simulation.duration': 20.0}
    cfg = config_from_parameters({**load_config([PAPER, EXPERIMENT]).params, **over})
    r = simulate_components(cfg)
    err = np.abs(r.array('e_x', 'e_y')[r.t >= 10.0]).max()
    assert 1e-3 < err < 1e-2


FLOOR_FILES = [PAPER, EXPERIMENT, REPO / 'config' / 'camera_features.yaml',
               REPO / 'config' / 'paper_floor.yaml']


@pytest.mark.slow
@pytest.mark.parametrize('seed', [1])
def test_the_calibrated_floor_reproduces_the_experiments_bands(seed):
    """
    The backstepping camera lap on config/paper_floor.yaml: Figs 13-15's bands within 1.5x.

    What the master measured, from 10 s to the end of the lap; on eq 9's floor the same lap
    stays two orders of magnitude inside them.
    """
    base = load_config(FLOOR_FILES[:3]).params
    lap = 2 * math.pi * base['path.radius'] / base['reference.v_R']  # [s]
    paper = paper_experiment_figures()
    result = simulate_components(config_from_parameters(
        {**load_config(FLOOR_FILES).params, 'simulation.duration': lap, 'run.seed': seed}))
    ours = experiment_figures(result)
    ratio = ours / paper
    assert np.all((ratio[:3] >= 1 / 1.5) & (ratio[:3] <= 1.5)), ratio
    assert ratio[3] < 2.5  # the speed's range: as wide as Fig 16's to 2.5x
    # filtered as the paper's were: the position errors stay within 1.5x, the speed's range
    # narrows; the angular speed's range over twice the heading error stays some 15 times
    # the paper's at any cut-off, which is why Figs 15 and 17 cannot both be had
    for cutoff in (2.0, CUTOFF, 0.1):
        filtered = experiment_figures(result, cutoff=cutoff) / paper
        assert np.all((filtered[:2] >= 1 / 1.5) & (filtered[:2] <= 1.5)), (cutoff, filtered)
        assert filtered[3] < ratio[3] and filtered[4] < ratio[4], (cutoff, filtered)
        coupling = filtered[4] / filtered[2]  # over the paper's
        assert coupling > 10.0, (cutoff, filtered)
    clean = experiment_figures(simulate_components(config_from_parameters(
        {**base, 'simulation.duration': 40.0, 'run.seed': seed,
         'track.section_width': base['camera.line_width']})))
    assert np.all(clean[:2] / paper[:2] < 0.2), clean / paper
