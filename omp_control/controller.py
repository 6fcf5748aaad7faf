"""
Backstepping path-following controller (paper Sec. 3, eqs 10-23).

Step 1 takes the posture x1 = q_C to the reference x_r through the virtual control alpha;
step 2 takes the velocity x2 = q_C' to alpha through the motor voltages u. With the law of
eq 20 the errors obey the linear system of eq 23,

    e_p' = e_b - K1 e_p,      e_b' = -e_p - K2 e_b,

and V2 = (e_p^T e_p + e_b^T e_b) / 2 has V2' = -e_p^T K1 e_p - e_b^T K2 e_b <= 0.

The arithmetic runs on plain floats (one step is about thirty multiply-adds and one
sine/cosine pair), which is several times faster than numpy on 3-vectors; the model's matrix
functions are the reference the tests hold it to.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np
from omp_control.errors import ConfigError
from omp_control.model import b_inv_times, PlatformParams

Vec3 = tuple[float, float, float]


class ControlStep(NamedTuple):
    """One evaluation of the control law; every vector is a 3-tuple in (x, y, theta) order."""

    u: Vec3  # [V] motor voltages (eq 20), before any saturation
    e_p: Vec3  # [m, m, rad] posture error (eq 10), heading wrapped to (-pi, pi]
    e_b: Vec3  # [m/s, m/s, rad/s] backstepping error (eq 11)
    alpha: Vec3  # [m/s, m/s, rad/s] stabilising function (eq 12)
    V1: float  # first Lyapunov function (eq 14), mixed units as in the paper
    V2: float  # second Lyapunov function (eq 16)


def gain_matrix(value, field: str) -> np.ndarray:
    """
    Return a 3x3 symmetric positive definite gain [1/s].

    From 3 numbers (its diagonal), 9 (row by row) or a 3x3.

    Raises ConfigError naming ``field`` if the value is not finite, not symmetric or not
    positive definite.
    """
    try:
        K = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            field, f'must be 3 numbers (a diagonal), 9 or a 3x3 matrix, got {value!r}') from None
    if K.shape == (3,):
        K = np.diag(K)
    elif K.shape == (9,):
        K = K.reshape(3, 3)
    if K.shape != (3, 3):
        raise ConfigError(
            field, f'must be 3 numbers (a diagonal), 9 or a 3x3 matrix, got shape {K.shape}')
    if not np.all(np.isfinite(K)):
        raise ConfigError(field, 'must be finite (no NaN or inf)')
    if not np.allclose(K, K.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(K).max())):
        raise ConfigError(field, 'must be symmetric')
    if np.linalg.eigvalsh(K).min() <= 0.0:
        raise ConfigError(field, 'must be positive definite')
    return K


def scale_to_limit(u: Sequence[float], u_max: float) -> Vec3:
    """
    Scale u by one factor so that no |u_i| passes u_max (voltages [V], or wheel speeds [rad/s]).

    A NaN or inf anywhere gives zeros.

    Clipping each wheel on its own would turn the platform's acceleration B u; one common
    factor keeps its direction (only its size shrinks), so the platform still heads where
    the control law asks.
    """
    u1, u2, u3 = u
    if not (math.isfinite(u1) and math.isfinite(u2) and math.isfinite(u3)):
        return 0.0, 0.0, 0.0
    peak = max(abs(u1), abs(u2), abs(u3))
    if peak <= u_max:
        return u1, u2, u3
    k = u_max / peak
    # the clamp only takes off rounding: the peak wheel times k can land one ulp past u_max
    lo = -u_max
    return max(lo, min(u_max, u1 * k)), max(lo, min(u_max, u2 * k)), max(lo, min(u_max, u3 * k))


def backstepping_law(x1, x2, x_r, x_r_dot, x_r_ddot, k, p, q, A, model):
    """
    Return eq 20's (u, e_p, e_b, alpha, V1, V2), the fields of ControlStep, as tuples.

    x1, x2, x_r, x_r_dot, x_r_ddot as in BacksteppingController.compute; k = K1, p = K1^2 - I,
    q = K1 + K2 [1/s], each flattened row by row; A the diagonal of A (eq 9a) [1/s]; model
    (m, delta, rot_inertia, L) of the controller's platform. Plain floats and tuples only:
    omp_sim.batch compiles this same function with numba.
    """
    # eq 10, heading error wrapped so that a full turn is no error
    ep0, ep1 = x1[0] - x_r[0], x1[1] - x_r[1]
    ep2 = math.remainder(x1[2] - x_r[2], 2.0 * math.pi)
    alpha = (  # eq 12: alpha = -K1 e_p + x_r'
        x_r_dot[0] - (k[0] * ep0 + k[1] * ep1 + k[2] * ep2),
        x_r_dot[1] - (k[3] * ep0 + k[4] * ep1 + k[5] * ep2),
        x_r_dot[2] - (k[6] * ep0 + k[7] * ep1 + k[8] * ep2),
    )
    eb0, eb1, eb2 = x2[0] - alpha[0], x2[1] - alpha[1], x2[2] - alpha[2]  # eq 11
    # eq 20: u = B^-1 (K1 x_r' + x_r'' - e_p - A x2 - K1 e_b - K1 alpha - K2 e_b)
    #          = B^-1 (x_r'' + (K1^2 - I) e_p - A x2 - (K1 + K2) e_b)
    a0 = x_r_ddot[0] + p[0] * ep0 + p[1] * ep1 + p[2] * ep2 - A[0] * x2[0] \
        - (q[0] * eb0 + q[1] * eb1 + q[2] * eb2)
    a1 = x_r_ddot[1] + p[3] * ep0 + p[4] * ep1 + p[5] * ep2 - A[1] * x2[1] \
        - (q[3] * eb0 + q[4] * eb1 + q[5] * eb2)
    a2 = x_r_ddot[2] + p[6] * ep0 + p[7] * ep1 + p[8] * ep2 - A[2] * x2[2] \
        - (q[6] * eb0 + q[7] * eb1 + q[8] * eb2)
    u = b_inv_times(x1[2], a0, a1, a2, model[0], model[1], model[2], model[3])
    V1 = 0.5 * (ep0 * ep0 + ep1 * ep1 + ep2 * ep2)  # eq 14
    V2 = V1 + 0.5 * (eb0 * eb0 + eb1 * eb1 + eb2 * eb2)  # eq 16
    return u, (ep0, ep1, ep2), (eb0, eb1, eb2), alpha, V1, V2


class BacksteppingController:
    """
    The control law of eq 20 for a platform model and gains K1, K2 (Table 1).

    K1 and K2 are given as 3-vectors (diagonals) or 3x3 matrices and must be symmetric
    positive definite; ``compute`` is the one method a control loop calls.
    """

    def __init__(self, params: PlatformParams, K1, K2):
        self.params = params
        self.K1 = gain_matrix(K1, 'K1')  # [1/s]
        self.K2 = gain_matrix(K2, 'K2')  # [1/s]
        # eq 20 with alpha of eq 12 substituted (K1 x_r' - K1 alpha = K1^2 e_p) reads
        #   u = B^-1 (x_r'' + (K1^2 - I) e_p - A x2 - (K1 + K2) e_b)
        # the three matrices, flattened row by row, for the inner loop (backstepping_law)
        self.constants = (
            tuple(self.K1.ravel().tolist()),
            tuple((self.K1 @ self.K1 - np.eye(3)).ravel().tolist()),
            tuple((self.K1 + self.K2).ravel().tolist()),
            (params.a_lin, params.a_lin, params.a_rot),  # diagonal of A (eq 9a) [1/s]
            (params.m, params.delta, params.rot_inertia, params.L),  # B^-1's (eq 20)
        )

    def compute(
        self,
        x1: Sequence[float],
        x2: Sequence[float],
        x_r: Sequence[float],
        x_r_dot: Sequence[float],
        x_r_ddot: Sequence[float],
    ) -> ControlStep:
        """
        Motor voltages for posture x1 [m, m, rad] and velocity x2 [m/s, m/s, rad/s].

        x_r, x_r_dot, x_r_ddot: reference posture and its first two time derivatives.
        """
        return ControlStep._make(
            backstepping_law(x1, x2, x_r, x_r_dot, x_r_ddot, *self.constants))

    def error_dynamics(self) -> np.ndarray:
        """Return the closed-loop matrix of eq 23, [[-K1, I], [-I, -K2]] (6x6) [1/s]."""
        eye = np.eye(3)
        return np.block([[-self.K1, eye], [-eye, -self.K2]])
