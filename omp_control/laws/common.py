"""
What the control laws share: gains from the parameter table, the errors, and the step.

A law of one's own may use these too (see omp_control.laws).
"""

from __future__ import annotations

import math

from omp_control.controller import ControlStep, gain_matrix
from omp_control.errors import ConfigError
from omp_control.model import drive_voltage, PlatformParams


def diagonal(params: dict, name: str) -> tuple[float, float, float]:
    """Return a positive diagonal gain (3 numbers) of the parameter table, checked."""
    K = gain_matrix(params[name], name)
    if any(abs(K[i, j]) > 0.0 for i in range(3) for j in range(3) if i != j):
        raise ConfigError(name, 'must be a diagonal (3 numbers)')
    return float(K[0, 0]), float(K[1, 1]), float(K[2, 2])


def errors(x1, x2, x_r, x_r_dot):
    """Return e_p (eq 10, heading wrapped) and the velocity error e_v = x2 - x_r'."""
    ep = (x1[0] - x_r[0], x1[1] - x_r[1], math.remainder(x1[2] - x_r[2], 2.0 * math.pi))
    return ep, tuple(x2[i] - x_r_dot[i] for i in range(3))


def accelerating(p: PlatformParams, x1, x2, ep, accel, alpha, e_b) -> ControlStep:
    """Return the step whose voltages B^-1 (accel - A x2) give acceleration ``accel`` (eq 9)."""
    A = (p.a_lin, p.a_lin, p.a_rot)  # diagonal of A (eq 9a) [1/s]
    return result(drive_voltage(x1[2], *(accel[i] - A[i] * x2[i] for i in range(3)), p),
                  ep, e_b, alpha)


def result(u, ep, e_b, alpha) -> ControlStep:
    """Return the step of voltages u with V1 = |e_p|^2 / 2 and V2 = V1 + |e_b|^2 / 2."""
    V1 = 0.5 * sum(e * e for e in ep)
    return ControlStep(u, ep, e_b, alpha, V1, V1 + 0.5 * sum(e * e for e in e_b))
