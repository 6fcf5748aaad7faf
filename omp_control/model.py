"""
Kinematic and dynamic model of the three-omni-wheel platform (paper Sec. 2).

Frames and symbols follow the paper: the posture is q_C = [x_C, y_C, theta_C] in the global
frame OXY, the wheels sit at distance L from the centre C at 0, 120 and 240 deg of the moving
frame CX0Y0 (eq 2), and wheel i drives along d_Wi, perpendicular to its spoke (eq 3, eq 5).

Two forms of every map live here:

* matrix functions (``H_inv``, ``H``, ``A_matrix``, ``B_matrix``...) that accept a scalar or an
  array of headings and return numpy arrays, for analysis, vectorised post-processing and tests;
* scalar functions (``drive_acceleration``, ``drive_voltage``) on plain floats, which the
  controller and the plant call in their inner loops, where numpy's per-call overhead on 3x3
  arrays would cost more than the arithmetic. The tests hold both forms equal. Their kernels
  (``b_times``, ``b_inv_times``) take plain floats only, so that omp_sim.batch compiles the
  same functions with numba.

Units: lengths [m], angles [rad], time [s], voltages [V].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math

import numpy as np
from omp_control.validation import choice, non_negative, positive

#: Options for the third row of B: eq 7 divides the rotational equation by I (delta*L/I);
#: eqs 8 and 9b print delta*L (docs/paper.md).
B_ROW3_OPTIONS = ('eq7', 'eq9b')

# Angle of wheel i's drive direction d_Wi from the platform's x axis: 90, 210, 330 deg (eq 5).
_DRIVE_ANGLES = tuple(math.pi / 2 + i * 2 * math.pi / 3 for i in range(3))  # [rad]
#: x and y components of the body-frame drive directions d_Wi [1] (eq 5 at theta = 0)
DRIVE_COS = tuple(math.cos(a) for a in _DRIVE_ANGLES)
DRIVE_SIN = tuple(math.sin(a) for a in _DRIVE_ANGLES)
#: the parameters plant.scale_* multiply (the plant over the controller's model)
SCALED = ('m', 'I', 'delta', 'beta', 'r')


@dataclass(frozen=True)
class PlatformParams:
    """
    Geometry and dynamics of the platform (Table 1); the values come from the configuration.

    The table's defaults (platform.*) are the paper's: L 0.18 m, m 4.5 kg, I 0.12 kg m^2, delta
    0.8 N/V, beta 0.01 N s/m, and r 0.0364 m, which the paper omits (inferred: docs/paper.md).
    """

    L: float  # [m] wheel centre to platform centre C
    r: float  # [m] wheel radius
    m: float  # [kg] mass
    I: float  # [kg m^2] moment of inertia about C  # noqa: E741 (the paper's symbol)
    delta: float  # [N/V] motor force per volt at the wheel rim
    beta: float  # [N s/m] viscous friction coefficient of a wheel
    b_row3: str  # third row of B: "eq7" (delta*L/I) or "eq9b" (delta*L, as printed)

    def __post_init__(self):
        for name in ('L', 'r', 'm', 'I', 'delta'):
            positive(name, getattr(self, name))
        non_negative('beta', self.beta)
        choice('b_row3', self.b_row3, B_ROW3_OPTIONS)

    @property
    def rot_inertia(self) -> float:
        """Return the divisor of B's third row: I [kg m^2] for eq 7, 1 [1] for eq 9b as printed."""
        return self.I if self.b_row3 == 'eq7' else 1.0

    @property
    def a_lin(self) -> float:
        """A[0,0] = A[1,1] = -3 beta / (2 m) (eq 9a). [1/s]."""
        return -3.0 * self.beta / (2.0 * self.m)

    @property
    def a_rot(self) -> float:
        """A[2,2] = -3 beta L^2 / I (eq 9a). [1/s]."""
        return -3.0 * self.beta * self.L**2 / self.I

    @property
    def k_lin(self) -> float:
        """Return delta / m, the linear rows' factor of B (eq 7). [m/(s^2 V)]."""
        return self.delta / self.m

    @property
    def k_rot(self) -> float:
        """Return delta L / I (eq 7; delta L for eq 9b), B's third row. [rad/(s^2 V)]."""
        return self.delta * self.L / self.rot_inertia


def scaled_plant(platform: PlatformParams, params: dict) -> PlatformParams:
    """
    Return the true plant: ``platform`` with each of SCALED times plant.scale_<name> [1].

    ``params`` holds the factors under their parameter names; each must be a finite number
    > 0 (ConfigError naming it).
    """
    return dataclasses.replace(platform, **{
        k: getattr(platform, k) * positive(f'plant.scale_{k}', params[f'plant.scale_{k}'])
        for k in SCALED})


def wrap_angle(angle):
    """Wrap an angle (scalar or array) [rad] into (-pi, pi]."""
    if isinstance(angle, float) or np.ndim(angle) == 0:  # a float's test first: the cheaper
        wrapped = math.remainder(float(angle), 2.0 * math.pi)  # in [-pi, pi]
        return math.pi if wrapped == -math.pi else wrapped
    wrapped = np.asarray(angle, dtype=float)
    wrapped = np.remainder(wrapped + np.pi, 2.0 * np.pi) - np.pi  # in [-pi, pi)
    return np.where(wrapped == -np.pi, np.pi, wrapped)


# --- kinematics, matrix form -------------------------------------------------------------


def rotation(theta):
    """R(theta), moving frame to global frame (eq 1); shape (..., 2, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def wheel_positions(L: float) -> np.ndarray:
    """p_W1, p_W2, p_W3 in the moving frame (eq 2); shape (3, 2) [m]."""
    return np.stack([rotation(i * 2 * np.pi / 3) @ np.array([L, 0.0]) for i in range(3)])


def drive_directions(theta) -> np.ndarray:
    """
    Return the unit drive directions d_W1..d_W3 in the global frame; shape (..., 3, 2).

    Wheel i drives perpendicular to its spoke: d_Wi = R(theta + pi/2) p_Wi / L. At theta = 0
    these are (0, 1), -(sqrt3, 1)/2, (sqrt3, -1)/2, the values printed in eq 3 (whose
    d_Wi = R(theta) p_Wi / L omits the quarter turn). They are the first two columns of eq 5.
    """
    return H_inv(theta, 1.0)[..., :2]


def H_inv(theta, L: float):
    """H^-1(theta) of eq 5; z = H^-1 q_C' / r (eq 4). Shape (..., 3, 3)."""
    theta = np.asarray(theta, dtype=float)
    a, b = np.pi / 3 - theta, np.pi / 3 + theta
    col_L = np.full_like(theta, L)
    return np.stack(
        [
            np.stack([-np.sin(theta), np.cos(theta), col_L], -1),
            np.stack([-np.sin(a), -np.cos(a), col_L], -1),
            np.stack([np.sin(b), -np.cos(b), col_L], -1),
        ],
        -2,
    )


def H(theta, L: float):
    """
    Return the inverse of eq 5's H^-1 in closed form; q_C' = r H z (eq 6). Shape (..., 3, 3).

    The rows of H^-1 are [d_Wi^T, L] with unit d_Wi 120 deg apart, so sum d_Wi d_Wi^T = 3/2 I
    and sum d_Wi = 0; hence H = [2/3 d_W1, 2/3 d_W2, 2/3 d_W3; 1/(3L), 1/(3L), 1/(3L)].
    """
    d = drive_directions(theta)  # (..., 3, 2)
    top = (2.0 / 3.0) * np.swapaxes(d, -1, -2)  # (..., 2, 3)
    bottom = np.full(top.shape[:-2] + (1, 3), 1.0 / (3.0 * L))
    return np.concatenate([top, bottom], -2)


def wheel_speeds(q_dot, theta, params: PlatformParams):
    """Return z = [w1, w2, w3] = H^-1(theta) q_C' / r (eq 4) [rad/s]; q_dot shape (..., 3)."""
    return (
        np.einsum('...ij,...j->...i', H_inv(theta, params.L), np.asarray(q_dot, float)) / params.r
    )


def platform_velocity(z, theta, params: PlatformParams):
    """q_C' = r H(theta) z (eq 6) [m/s, m/s, rad/s]; z shape (..., 3)."""
    return params.r * np.einsum('...ij,...j->...i', H(theta, params.L), np.asarray(z, float))


# --- dynamics, matrix form ---------------------------------------------------------------


def A_matrix(params: PlatformParams) -> np.ndarray:
    """Return A = diag(-3 beta/(2m), -3 beta/(2m), -3 beta L^2 / I) (eq 9a) [1/s]."""
    return np.diag([params.a_lin, params.a_lin, params.a_rot])


def B_matrix(theta, params: PlatformParams):
    """
    B(theta) with x2' = A x2 + B u (eq 9); shape (..., 3, 3) [m/(s^2 V), rad/(s^2 V)].

    Eq 7 gives B = delta M^-1 H^-T with M = diag(m, m, I); with ``b_row3="eq9b"`` the third row
    is delta*L as printed in eqs 8 and 9b (M = diag(m, m, 1)).
    """
    M_inv = np.array([1.0 / params.m, 1.0 / params.m, 1.0 / params.rot_inertia])
    return params.delta * M_inv[:, None] * np.swapaxes(H_inv(theta, params.L), -1, -2)


def B_inv(theta, params: PlatformParams):
    """B^-1(theta) = H^T M / delta in closed form; shape (..., 3, 3) [V s^2/m, V s^2/rad]."""
    M = np.array([params.m, params.m, params.rot_inertia])
    return np.swapaxes(H(theta, params.L), -1, -2) * M / params.delta


# --- dynamics, scalar form for inner loops -----------------------------------------------


def drive_acceleration(theta: float, u1: float, u2: float, u3: float, params: PlatformParams):
    """B(theta) u (eq 9) on floats: the acceleration the voltages u produce [m/s^2, rad/s^2]."""
    return b_times(theta, u1, u2, u3, params.k_lin, params.k_rot)


def b_times(theta: float, u1: float, u2: float, u3: float, k_lin: float, k_rot: float):
    """B(theta) u (eq 9) for B's factors k_lin [m/(s^2 V)] and k_rot [rad/(s^2 V)]."""
    c, s = math.cos(theta), math.sin(theta)
    (c1, c2, c3), (s1, s2, s3) = DRIVE_COS, DRIVE_SIN
    # body-frame sum of u_i times drive direction, then rotate to the global frame
    fx = u1 * c1 + u2 * c2 + u3 * c3
    fy = u1 * s1 + u2 * s2 + u3 * s3
    return k_lin * (c * fx - s * fy), k_lin * (s * fx + c * fy), k_rot * (u1 + u2 + u3)


def drive_voltage(theta: float, a1: float, a2: float, a3: float, params: PlatformParams):
    """B^-1(theta) a on floats: the voltages that produce acceleration a [V]."""
    return b_inv_times(theta, a1, a2, a3, params.m, params.delta, params.rot_inertia, params.L)


def b_inv_times(theta: float, a1: float, a2: float, a3: float, m: float, delta: float,
                inertia: float, L: float):
    """
    B^-1(theta) a (eq 20's B^-1) for m [kg], delta [N/V], L [m] and B's third-row divisor.

    ``inertia`` is PlatformParams.rot_inertia [kg m^2] or [1]; the result is in [V].
    """
    c, s = math.cos(theta), math.sin(theta)
    k = 2.0 * m / (3.0 * delta)
    k_rot = inertia / (3.0 * L * delta) * a3
    # body-frame components of the requested linear acceleration
    bx = c * a1 + s * a2
    by = -s * a1 + c * a2
    (c1, c2, c3), (s1, s2, s3) = DRIVE_COS, DRIVE_SIN
    return (
        k * (c1 * bx + s1 * by) + k_rot,
        k * (c2 * bx + s2 * by) + k_rot,
        k * (c3 * bx + s3 * by) + k_rot,
    )


def wheel_rates(theta: float, vx: float, vy: float, omega: float, params: PlatformParams):
    """Return z = H^-1(theta) q_C' / r (eq 4) on floats [rad/s]."""
    c, s = math.cos(theta), math.sin(theta)
    bx, by = c * vx + s * vy, -s * vx + c * vy  # body-frame velocity
    (c1, c2, c3), (s1, s2, s3) = DRIVE_COS, DRIVE_SIN
    Lw, r = params.L * omega, params.r
    return (
        (c1 * bx + s1 * by + Lw) / r,
        (c2 * bx + s2 * by + Lw) / r,
        (c3 * bx + s3 * by + Lw) / r,
    )


def body_to_world(theta: float, vx: float, vy: float) -> tuple[float, float]:
    """Turn a platform-frame (body) velocity [m/s] into the global frame by R(theta) (eq 1)."""
    c, s = math.cos(theta), math.sin(theta)
    return c * vx - s * vy, s * vx + c * vy


def world_to_body(theta: float, vx: float, vy: float) -> tuple[float, float]:
    """Turn a global-frame velocity [m/s] into the platform frame: R(theta)^T times it (eq 1)."""
    c, s = math.cos(theta), math.sin(theta)
    return c * vx + s * vy, -s * vx + c * vy


def platform_rates(theta: float, z1: float, z2: float, z3: float, params: PlatformParams):
    """q_C' = r H(theta) z (eq 6) on floats [m/s, m/s, rad/s]."""
    (c1, c2, c3), (s1, s2, s3) = DRIVE_COS, DRIVE_SIN
    k = 2.0 * params.r / 3.0
    bx, by = k * (c1 * z1 + c2 * z2 + c3 * z3), k * (s1 * z1 + s2 * z2 + s3 * z3)  # body frame
    c, s = math.cos(theta), math.sin(theta)
    return c * bx - s * by, s * bx + c * by, params.r * (z1 + z2 + z3) / (3.0 * params.L)
