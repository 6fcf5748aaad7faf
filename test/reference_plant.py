"""The plant's period the plain way: a reference for the fused kernel's tests and its bench."""

from omp_control.dynamics import rk4_hold
from omp_control.model import wheel_rates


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
