"""
The platform as a continuous-time plant, x' = f(t, x, u, params) (eqs 6-9).

State x (6):  [x_C, y_C, theta_C, x_C', y_C', theta_C']   [m, m, rad, m/s, m/s, rad/s]
              i.e. [x1; x2] of eq 9
Input u (3):  motor voltages [u1, u2, u3]                  [V]
Output:       the state (the sensors are modelled elsewhere)
Parameters:   omp_control.model.PlatformParams (L, r, m, I, delta, beta, b_row3)

    x1' = x2                       (eq 9, first line)
    x2' = A x2 + B(theta_C) u      (eq 9, second line; A of eq 9a, B of eq 7 or 9b)

``Plant`` integrates f with the classical fourth-order Runge-Kutta method and a fixed step
(1 ms by default), the input held constant over each step (zero-order hold from the
controller): ``rk4_hold``, the scheme written out for eq 9; ``rk4_step`` is the same scheme
for any x' = f(x) (omp_sim.floor's plant). ``rk4_hold_wheels`` takes rk4_hold's steps one at a
time and integrates the wheel angles on the way (the encoders' shafts, omp_sim.plant): plain
floats only, so that omp_sim.batch compiles both with numba where it is installed.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

from omp_control.errors import ConfigError
from omp_control.model import drive_acceleration, DRIVE_COS, DRIVE_SIN, PlatformParams
from omp_control.servo import clip_voltage

State = tuple[float, float, float, float, float, float]


class Wheels(NamedTuple):
    """What eq 4's wheel speeds need of a platform (model.wheel_rates), for compiled code."""

    L: float  # [m] wheel centre to platform centre C
    r: float  # [m] wheel radius


def f(t: float, x: Sequence[float], u: Sequence[float], params: PlatformParams) -> State:
    """Return x', the time derivative of the state (autonomous: t is accepted, not used)."""
    ax, ay, atheta = drive_acceleration(x[2], u[0], u[1], u[2], params)
    return (
        x[3],
        x[4],
        x[5],
        params.a_lin * x[3] + ax,
        params.a_lin * x[4] + ay,
        params.a_rot * x[5] + atheta,
    )


def saturate(u: Sequence[float], u_max: float) -> tuple[float, float, float]:
    """
    Clip each motor voltage to [-u_max, u_max] [V], as a driver on a supply of u_max does.

    A NaN voltage is no command at all: it becomes 0 V (stop safe), never a rail.
    """
    return clip_voltage(u[0], u_max), clip_voltage(u[1], u_max), clip_voltage(u[2], u_max)


def rk4_step(f, x: Sequence[float], h: float, *args) -> tuple:
    """
    Return x after one classical RK4 step of ``h`` [s] of x' = f(x, *args), any state's length.

    The stages' states are lists (f reads them as sequences): cheaper to build than tuples.
    """
    h2, h6 = 0.5 * h, h / 6.0
    k1 = f(x, *args)
    k2 = f([a + h2 * b for a, b in zip(x, k1)], *args)
    k3 = f([a + h2 * b for a, b in zip(x, k2)], *args)
    k4 = f([a + h * b for a, b in zip(x, k3)], *args)
    return tuple([a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)])


def rk4_hold(x, fx: float, fy: float, tau: float, a: float, c: float, h: float, steps: int):
    """
    Return the state x (6) after ``steps`` classical RK4 steps of ``h`` [s] of f, u held.

    This is the RK4 scheme on f written out with the input held: the body-frame drive force
    (fx, fy) [m/s^2] and the torque term tau [rad/s^2] of B u do not change during the hold,
    so they are given once, and each stage only rotates the force by its own stage heading;
    a, c: the diagonal of A (eq 9a) [1/s]. Plain floats only: omp_sim.batch compiles this
    same function with numba.
    """
    h2, h6 = 0.5 * h, h / 6.0
    cos, sin = math.cos, math.sin
    X, Y, th, vx, vy, w = x
    for _ in range(steps):
        ct, st = cos(th), sin(th)
        ax1, ay1, aw1 = a * vx + ct * fx - st * fy, a * vy + st * fx + ct * fy, c * w + tau
        vx2, vy2, w2, th2 = vx + h2 * ax1, vy + h2 * ay1, w + h2 * aw1, th + h2 * w
        ct, st = cos(th2), sin(th2)
        ax2, ay2, aw2 = a * vx2 + ct * fx - st * fy, a * vy2 + st * fx + ct * fy, c * w2 + tau
        vx3, vy3, w3, th3 = vx + h2 * ax2, vy + h2 * ay2, w + h2 * aw2, th + h2 * w2
        ct, st = cos(th3), sin(th3)
        ax3, ay3, aw3 = a * vx3 + ct * fx - st * fy, a * vy3 + st * fx + ct * fy, c * w3 + tau
        vx4, vy4, w4, th4 = vx + h * ax3, vy + h * ay3, w + h * aw3, th + h * w3
        ct, st = cos(th4), sin(th4)
        ax4, ay4, aw4 = a * vx4 + ct * fx - st * fy, a * vy4 + st * fx + ct * fy, c * w4 + tau
        X += h6 * (vx + 2.0 * (vx2 + vx3) + vx4)
        Y += h6 * (vy + 2.0 * (vy2 + vy3) + vy4)
        th += h6 * (w + 2.0 * (w2 + w3) + w4)
        vx += h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
        vy += h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
        w += h6 * (aw1 + 2.0 * (aw2 + aw3) + aw4)
    return X, Y, th, vx, vy, w


def rk4_hold_wheels(x, fx: float, fy: float, tau: float, a: float, c: float, h: float,
                    steps: int, wheels: Wheels, angles: tuple[float, float, float]):
    """
    Return ``rk4_hold``'s state after ``steps`` steps of ``h`` [s], and the wheel angles then.

    The steps one at a time, each wheel's angle [rad] advanced by the trapezoid rule on its
    speed (eq 4, model.wheel_rates of ``wheels``) at the step's two ends; ``angles`` those at
    the start. One loop: each step is rk4_hold's and the speeds are wheel_rates', operation
    for operation (the same bits), the heading's cosine and sine at a step's end the next
    step's first stage's.
    """
    h2, h6 = 0.5 * h, h / 6.0
    cos, sin = math.cos, math.sin
    (c1, c2, c3), (s1, s2, s3) = DRIVE_COS, DRIVE_SIN
    L, r = wheels.L, wheels.r
    X, Y, th, vx, vy, w = x
    a1, a2, a3 = angles
    ct, st = cos(th), sin(th)
    bx, by = ct * vx + st * vy, -st * vx + ct * vy  # body-frame velocity (eq 4)
    Lw = L * w
    z1, z2, z3 = (c1 * bx + s1 * by + Lw) / r, (c2 * bx + s2 * by + Lw) / r, \
        (c3 * bx + s3 * by + Lw) / r  # [rad/s] at the step's start
    for _ in range(steps):
        ax1, ay1, aw1 = a * vx + ct * fx - st * fy, a * vy + st * fx + ct * fy, c * w + tau
        vx2, vy2 = vx + h2 * ax1, vy + h2 * ay1
        w2, th2 = w + h2 * aw1, th + h2 * w
        ct, st = cos(th2), sin(th2)
        ax2, ay2, aw2 = a * vx2 + ct * fx - st * fy, a * vy2 + st * fx + ct * fy, c * w2 + tau
        vx3, vy3 = vx + h2 * ax2, vy + h2 * ay2
        w3, th3 = w + h2 * aw2, th + h2 * w2
        ct, st = cos(th3), sin(th3)
        ax3, ay3, aw3 = a * vx3 + ct * fx - st * fy, a * vy3 + st * fx + ct * fy, c * w3 + tau
        vx4, vy4 = vx + h * ax3, vy + h * ay3
        w4, th4 = w + h * aw3, th + h * w3
        ct, st = cos(th4), sin(th4)
        ax4, ay4, aw4 = a * vx4 + ct * fx - st * fy, a * vy4 + st * fx + ct * fy, c * w4 + tau
        X += h6 * (vx + 2.0 * (vx2 + vx3) + vx4)
        Y += h6 * (vy + 2.0 * (vy2 + vy3) + vy4)
        th += h6 * (w + 2.0 * (w2 + w3) + w4)
        vx += h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
        vy += h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
        w += h6 * (aw1 + 2.0 * (aw2 + aw3) + aw4)
        ct, st = cos(th), sin(th)
        bx, by = ct * vx + st * vy, -st * vx + ct * vy
        Lw = L * w
        e1, e2, e3 = (c1 * bx + s1 * by + Lw) / r, (c2 * bx + s2 * by + Lw) / r, \
            (c3 * bx + s3 * by + Lw) / r  # [rad/s] at the step's end
        a1 += 0.5 * (z1 + e1) * h
        a2 += 0.5 * (z2 + e2) * h
        a3 += 0.5 * (z3 + e3) * h
        z1, z2, z3 = e1, e2, e3
    return (X, Y, th, vx, vy, w), (a1, a2, a3)


class Plant:
    """Holds the plant's state and integrates it with fixed RK4 steps of ``dt`` [s]."""

    def __init__(self, params: PlatformParams, x0: Sequence[float], dt: float = 1e-3):
        if not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
            raise ConfigError('dt', f'must be a finite number > 0, got {dt!r}')
        if len(x0) != 6 or not all(math.isfinite(v) for v in x0):
            raise ConfigError('x0', f'must be 6 finite numbers, got {x0!r}')
        self.params, self.dt = params, float(dt)
        self._a, self._c = params.a_lin, params.a_rot  # diagonal of A (eq 9a) [1/s]
        self.wheels = Wheels(params.L, params.r)
        self.steps = 0  # integration steps taken since t = 0
        self.x: State = tuple(float(v) for v in x0)

    def advance(self, u: Sequence[float], steps: int) -> State:
        """Apply voltages u [V] for ``steps`` RK4 steps of f (``rk4_hold``); returns the state."""
        self.x = rk4_hold(self.x, *self._drive(u), self._a, self._c, self.dt, steps)
        self.steps += steps
        return self.x

    def advance_wheels(self, u: Sequence[float], steps: int, angles: tuple[float, float, float],
                       kernel=rk4_hold_wheels) -> tuple[float, float, float]:
        """
        Apply voltages u [V] for ``steps`` RK4 steps; return the wheel angles [rad] then.

        ``angles``: those at the start. By ``kernel``: ``rk4_hold_wheels``, or the same function
        compiled (omp_sim.batch).
        """
        self.x, angles = kernel(self.x, *self._drive(u), self._a, self._c, self.dt, steps,
                                self.wheels, angles)
        self.steps += steps
        return angles

    def _drive(self, u: Sequence[float]) -> tuple[float, float, float]:
        """Return B u of eq 7 at theta = 0: the body-frame force (fx, fy) and the torque term."""
        # B u = [R(theta) (delta/m) F_body; (delta L / I) sum u] (eq 7): F_body at theta = 0
        return drive_acceleration(0.0, u[0], u[1], u[2], self.params)

    @property
    def t(self) -> float:
        """Plant time [s]: the number of steps taken times dt."""
        return self.steps * self.dt
