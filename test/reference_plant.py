"""The plants' periods the plain way: references for the fast forms' tests and their bench."""

import math

from omp_control.dynamics import rk4_hold
from omp_control.model import DRIVE_COS, DRIVE_SIN, wheel_rates
from omp_sim.floor import COULOMB_SPEED, dead_zone, G


def plain_hold_wheels(x, fx, fy, tau, a, c, h, steps, wheels, angles):
    """Return rk4_hold_wheels' result the plain way: rk4_hold's single steps, eq 4 between."""
    w0 = wheel_rates(x[2], x[3], x[4], x[5], wheels)
    a1, a2, a3 = angles
    for _ in range(steps):
        x = rk4_hold(x, fx, fy, tau, a, c, h, 1)
        w1 = wheel_rates(x[2], x[3], x[4], x[5], wheels)
        a1 += 0.5 * (w0[0] + w1[0]) * h  # [rad] the trapezoid on eq 4's wheel rates
        a2 += 0.5 * (w0[1] + w1[1]) * h
        a3 += 0.5 * (w0[2] + w1[2]) * h
        w0 = w1
    return tuple(x), (a1, a2, a3)


def plain_rough_advance(plant, u, steps):
    """
    Return RoughPlant.advance's pose and twist the plain way, advancing ``plant`` as it does.

    The module's equations with each constant read where it is used, the gears' play checked
    every step, and RK4's stages as tuples.
    """
    p, fl, h = plant.p, plant.floor, plant.dt

    def f(x, push):
        X, Y, th, vx, vy, w = x[:6]
        c, s = math.cos(th), math.sin(th)
        Fx = Fy = torque = 0.0
        rates = []
        for i, (dx, dy) in enumerate(zip(DRIVE_COS, DRIVE_SIN)):
            ex, ey = c * dx - s * dy, s * dx + c * dy
            rim = ex * vx + ey * vy + p.L * w
            radius = p.r * (1.0 + fl.ripple * math.cos(fl.rollers * x[6 + i]))
            force = push[i] * p.r / radius
            if fl.coulomb:
                force -= fl.coulomb * math.tanh(rim / COULOMB_SPEED)
            if plant.traction:
                force = max(-plant.traction, min(plant.traction, force))
            Fx += force * ex
            Fy += force * ey
            torque += force
            rates.append(rim / radius)
        ax = Fx / p.m + p.a_lin * vx
        ay = Fy / p.m + p.a_lin * vy
        if plant.field is not None:
            gx, gy = plant.field.gradient(X, Y)
            ax -= G * gx
            ay -= G * gy
        return (vx, vy, w, ax, ay, p.L * torque / p.rot_inertia + p.a_rot * w, *rates)

    drive = [dead_zone(v, fl.dead_zone) for v in u]
    half = 0.5 * fl.backlash
    for _ in range(steps):
        push = []
        for i in range(3):
            closed = fl.backlash == 0.0 or (
                plant.gap[i] >= half if drive[i] > 0.0 else plant.gap[i] <= -half)
            push.append(p.delta * drive[i] if closed else 0.0)
            if not closed:
                plant.gap[i] = max(-half, min(half, plant.gap[i]
                                              + fl.backlash_speed * drive[i] * h))
        x = plant.state
        k1 = f(x, push)
        k2 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k1)), push)
        k3 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k2)), push)
        k4 = f(tuple(a + h * b for a, b in zip(x, k3)), push)
        plant.state = tuple(a + h / 6.0 * (b + 2.0 * (c + d) + e)
                            for a, b, c, d, e in zip(x, k1, k2, k3, k4))
    plant.steps += steps
    return plant.x
