"""
The platform on a real floor: the disturbances eq 9 leaves out, each off by default.

State x (9):  [x_C, y_C, theta_C, x_C', y_C', theta_C', phi_1, phi_2, phi_3]
              [m, m, rad, m/s, m/s, rad/s, rad, rad, rad] (phi_i: wheel i's angle)
Input u (3):  motor voltages [u1, u2, u3] [V]
Parameters:   the plant's PlatformParams and ``Floor`` (plant.* of the parameter table):

* ``dead_zone`` [V]: a motor gives no force below it, u_eff = sign(u) max(0, |u| - dead_zone);
* ``coulomb`` [N]: a friction force of constant size against each wheel's rim speed v_i,
  -coulomb tanh(v_i / COULOMB_SPEED) (the tanh stands for stiction's sign change);
* ``ripple`` [1] and ``rollers`` [1]: the rollers make the effective radius vary with the
  wheel's angle, r_i = r (1 + ripple cos(rollers phi_i)), so that the motor's force on the
  floor is delta u (r / r_i) and the wheel turns at v_i / r_i;
* ``mu`` [1]: a wheel's traction force cannot pass mu N, N = m G / 3 (it slides; 0: no limit);
* ``floor_slope`` [rad] and ``floor_wavelength`` [m]: floor unevenness, a seeded height field
  h(x, y) of WAVES plane waves of wavelengths around ``floor_wavelength`` with an RMS slope
  of ``floor_slope``; gravity pulls the platform down it with -m G grad h;
* ``backlash`` [rad] and ``backlash_speed`` [rad/(s V)]: the gears' play at the wheel. The
  motor drives its wheel only while the gap between them is closed on the side it pushes;
  after a reversal it turns across the gap at ``backlash_speed`` per volt, driving nothing.
  The encoders sit on the motors (the 10:1 gear's input), so they read the wheel's angle plus
  the gap.

With the motor forces F_i (along each wheel's drive direction d_i, eqs 3 and 5) the platform
moves by Newton's law as in eq 7,

    m [x'', y''] = sum_i F_i d_i - (3 beta / 2) [x', y'] - m G grad h,
    I theta'' = L sum_i F_i - 3 beta L^2 theta',

which with every disturbance off is eq 9 itself. ``RoughPlant`` integrates it with the
classical RK4 at the plant step, the voltages and the gears' state held over a step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np
from omp_control.config import PlantConfig
from omp_control.dynamics import Plant, rk4_step
from omp_control.model import DRIVE_COS, DRIVE_SIN, PlatformParams
from omp_control.parameters import default_of

G = 9.81  # [m/s^2]
COULOMB_SPEED = 1e-3  # [m/s] the rim speed over which the friction's sign turns
WAVES = 24  # [1] plane waves in the floor's height field
FLOOR_STREAM = 3  # the floor's seed stream (omp_perception.noise numbers the sensors')
# each wheel's drive direction in the body frame (eq 5 at theta = 0)
_D = tuple(zip(DRIVE_COS, DRIVE_SIN))


@dataclass(frozen=True)
class Floor:
    """The disturbances' parameters (plant.* of the table, its defaults: eq 9 as it stands)."""

    dead_zone: float = default_of('plant.dead_zone')  # [V]
    coulomb: float = default_of('plant.coulomb')  # [N] per wheel
    ripple: float = default_of('plant.ripple')  # [1] relative change of the effective radius
    rollers: int = default_of('plant.rollers')  # [1] rollers a row round a wheel
    mu: float = default_of('plant.mu')  # [1] traction coefficient (0: no limit)
    floor_slope: float = default_of('plant.floor_slope')  # [rad] RMS slope
    floor_wavelength: float = default_of('plant.floor_wavelength')  # [m]
    backlash: float = default_of('plant.backlash')  # [rad] at the wheel
    backlash_speed: float = default_of('plant.backlash_speed')  # [rad/(s V)]

    @classmethod
    def from_params(cls, p: dict) -> Floor:
        return cls(**{f.name: p[f'plant.{f.name}'] for f in fields(cls)})

    @property
    def rough(self) -> bool:
        """Return whether any disturbance is on (else the plant is eq 9's own)."""
        return any((self.dead_zone, self.coulomb, self.ripple, self.mu, self.floor_slope,
                    self.backlash))


class HeightField:
    """A seeded floor: h(x, y) = A sum_j cos(k_j . p + phase_j), RMS slope ``slope`` [rad]."""

    def __init__(self, slope: float, wavelength: float, seed: int):
        rng = np.random.default_rng((seed, FLOOR_STREAM))
        direction = rng.uniform(0.0, 2.0 * math.pi, WAVES)
        k = 2.0 * math.pi / wavelength * rng.uniform(0.5, 1.5, WAVES)  # [rad/m]
        self.kx, self.ky = k * np.cos(direction), k * np.sin(direction)
        self.phase = rng.uniform(0.0, 2.0 * math.pi, WAVES)
        # E|grad h|^2 = A^2 sum k_j^2 / 2
        self.A = slope * math.sqrt(2.0 / float(np.sum(k * k)))  # [m]
        self._waves = list(zip(self.kx.tolist(), self.ky.tolist(), self.phase.tolist()))

    def height(self, x, y):
        """Return h [m] at x, y [m] (arrays welcome)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        return self.A * np.cos(np.multiply.outer(x, self.kx) + np.multiply.outer(y, self.ky)
                               + self.phase).sum(axis=-1)

    def gradient(self, x: float, y: float) -> tuple[float, float]:
        """Return grad h [1] at x, y [m]."""
        gx = gy = 0.0
        sin = math.sin
        for kx, ky, phase in self._waves:
            s = sin(kx * x + ky * y + phase)
            gx -= kx * s
            gy -= ky * s
        return self.A * gx, self.A * gy


def dead_zone(u: float, width: float) -> float:
    """Return the voltage a motor turns into force: u with ``width`` [V] taken off, or 0."""
    return math.copysign(max(0.0, abs(u) - width), u)


class RoughPlant:
    """The plant of this module, integrated with fixed RK4 steps of ``dt`` [s]."""

    def __init__(self, platform: PlatformParams, floor: Floor, x0, dt: float, seed: int):
        self.p, self.floor, self.dt = platform, floor, float(dt)
        self.state = tuple(float(v) for v in x0) + (0.0, 0.0, 0.0)  # wheels start at 0 rad
        self.gap = [0.0, 0.0, 0.0]  # [rad] motor minus wheel angle, within +-backlash / 2
        self.field = (HeightField(floor.floor_slope, floor.floor_wavelength, seed)
                      if floor.floor_slope else None)
        self.traction = floor.mu * platform.m * G / 3.0  # [N] per wheel
        self.steps = 0
        self.f = self._derivative()

    @property
    def encoder_angles(self) -> tuple[float, float, float]:
        """Return the motor shafts' angles at the wheel [rad]: the wheels' plus the gaps."""
        return tuple(self.state[6 + i] + self.gap[i] for i in range(3))

    def _derivative(self):
        """
        Return f(x, push): x' for the state x and the motors' forces at nominal radius [N].

        The plant's constants bound once (the platform's, the floor's), each term computed as
        the module's equations write it, in their order.
        """
        p, fl, traction = self.p, self.floor, self.traction
        L, r, m, inertia, a_lin, a_rot = p.L, p.r, p.m, p.rot_inertia, p.a_lin, p.a_rot
        ripple, rollers, coulomb = fl.ripple, fl.rollers, fl.coulomb
        gradient = None if self.field is None else self.field.gradient
        cos, sin, tanh = math.cos, math.sin, math.tanh

        def f(x, push) -> tuple:
            X, Y, th, vx, vy, w = x[:6]
            c, s = cos(th), sin(th)
            Lw = L * w
            Fx = Fy = torque = 0.0
            rates = []
            for (dx, dy), phi, pushed in zip(_D, x[6:], push):
                ex, ey = c * dx - s * dy, s * dx + c * dy  # drive direction, world frame
                rim = ex * vx + ey * vy + Lw  # [m/s] eq 4 times r
                radius = r * (1.0 + ripple * cos(rollers * phi))
                force = pushed * r / radius
                if coulomb:
                    force -= coulomb * tanh(rim / COULOMB_SPEED)
                if traction:  # within +-traction (a NaN force: +traction)
                    force = force if force < traction else traction
                    force = force if force > -traction else -traction
                Fx += force * ex
                Fy += force * ey
                torque += force
                rates.append(rim / radius)
            ax = Fx / m + a_lin * vx
            ay = Fy / m + a_lin * vy
            if gradient is not None:
                gx, gy = gradient(X, Y)
                ax -= G * gx
                ay -= G * gy
            return (vx, vy, w, ax, ay, L * torque / inertia + a_rot * w, *rates)

        return f

    def advance(self, u, steps: int):
        """Apply voltages u [V] for ``steps`` RK4 steps; returns the pose and twist."""
        f, h = self.f, self.dt
        drive = [dead_zone(v, self.floor.dead_zone) for v in u]  # [V]
        state, push, closed = self.state, None, False
        for _ in range(steps):
            if not closed:  # once every gear is closed, the forces stay for the period
                push, closed = self._gears(drive, h)
            state = rk4_step(f, state, h, push)
        self.state = state
        self.steps += steps
        return self.x

    def _gears(self, drive: list[float], h: float) -> tuple[list[float], bool]:
        """
        Return the motors' forces [N] over the next step and whether every gear is closed.

        A motor drives its wheel while the gap is closed on the side it pushes (always without
        backlash); else it turns across the gap by a step of ``h`` [s], driving nothing.
        """
        fl, gap, delta = self.floor, self.gap, self.p.delta
        half = 0.5 * fl.backlash
        push, every = [], True
        for i in range(3):
            closed = fl.backlash == 0.0 or (gap[i] >= half if drive[i] > 0.0 else gap[i] <= -half)
            push.append(delta * drive[i] if closed else 0.0)
            if not closed:  # the motor turns across the gap, driving nothing
                gap[i] = max(-half, min(half, gap[i] + fl.backlash_speed * drive[i] * h))
                every = False
        return push, every

    @property
    def x(self) -> tuple:
        """Return the pose and twist (the state of omp_control.dynamics.Plant)."""
        return self.state[:6]

    @property
    def t(self) -> float:
        """Plant time [s]: the number of steps taken times dt."""
        return self.steps * self.dt


def make_plant(cfg: PlantConfig):
    """Return the plant of ``cfg``: eq 9's (omp_control.dynamics.Plant) or, rough, this one."""
    floor = Floor.from_params(cfg.params)
    x0 = cfg.pose0 + cfg.velocity0
    if not floor.rough:
        return Plant(cfg.plant_platform, x0, cfg.dt)
    return RoughPlant(cfg.plant_platform, floor, x0, cfg.dt, cfg.params['run.seed'])
