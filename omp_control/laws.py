"""
Control laws: the paper's backstepping and the laws people would pick instead, one interface.

Every law maps the posture x1 [m, m, rad], the velocity x2 [m/s, m/s, rad/s] and the
reference x_r with its first two time derivatives to a ControlStep (omp_control.controller):
the motor voltages u [V] before saturation, the posture error e_p, the law's velocity error
``e_b`` [m/s, m/s, rad/s], the velocity ``alpha`` it asks for (what a servo in velocity mode
tracks), and V1 = |e_p|^2 / 2, V2 = V1 + |e_b|^2 / 2 (for backstepping the Lyapunov functions
of eqs 14 and 16; for the others a measure of the errors). ``controller.law`` picks one:

* ``backstepping``: eq 20 with K1, K2 (omp_control.controller; the default, Table 1).
* ``computed_torque``: feedback linearisation of the model x2' = A x2 + B(theta) u (eq 9),
  u = B^-1 (x_r'' - Kd e_v - Kp e_p - A x2) with e_v = x2 - x_r', so that
  e_p'' + Kd e_p' + Kp e_p = 0 (Spong, Hutchinson and Vidyasagar, Robot Modeling and
  Control, 2006, Sec. 8.3); alpha = x_r' - Kd^-1 Kp e_p.
* ``sliding_mode``: the surface s = e_v + Lambda e_p, reached by
  u = B^-1 (x_r'' - Lambda e_v - K sat(s / phi) - A x2), sat(z) = clip(z, -1, 1): a boundary
  layer phi against chattering (Slotine and Li, Applied Nonlinear Control, 1991, Sec. 7.2);
  e_b is s, alpha = x_r' - Lambda e_p.
* ``kinematic_p``: the reference velocity fed forward plus P on x, y and heading,
  alpha = x_r' - Kp e_p, the shape of WPILib's HolonomicDriveController (the wheel speeds of
  alpha are what servos in velocity mode track); in voltage mode the voltages bring the
  velocity to alpha at the rate Kv, u = B^-1 (Kv (alpha - x2) - A x2); e_b = x2 - alpha.

* ``mppi``: model-predictive path integral control in the manner of Nav2's MPPI (Williams
  et al., Information theoretic MPC for model-based reinforcement learning, ICRA 2017): each
  period K sequences of voltages, the last period's plan plus Gaussian noise, are rolled out
  through eq 9 (semi-implicit Euler, ``mppi_dt``) over the horizon, against the reference
  carried ahead by its first two derivatives; each scores q |e_p|^2 + r |e_v|^2 summed over
  the horizon, and the new plan is their average weighted by exp(-cost / temperature). The
  plan's first voltages are sent and the plan shifted (warm start). The noise is seeded by
  run.seed, so that a run is repeatable. e_b = e_v, alpha = x_r' - e_p / (the horizon).

All gains are diagonals, per axis x, y, theta. A law of one's own is one class with
``compute``, made by a factory ``f(platform, params)`` (the model's PlatformParams and the
flat parameter table) and registered under the entry-point group ENTRY_POINTS in its
package's metadata, e.g. in setup.py::

    entry_points={'omp_backstepping.laws': ['my_law = my_package.my_law:make']}

and selected by ``controller.law: my_law``.
"""

from __future__ import annotations

from importlib.metadata import entry_points
import math
from typing import Callable, Protocol, Sequence

import numpy as np
from omp_control.controller import BacksteppingController, ControlStep, gain_matrix
from omp_control.errors import ConfigError
from omp_control.model import B_matrix, drive_voltage, PlatformParams

ENTRY_POINTS = 'omp_backstepping.laws'


class ControlLaw(Protocol):
    """What the master and the simulators call, once a control period."""

    def compute(self, x1: Sequence[float], x2: Sequence[float], x_r: Sequence[float],
                x_r_dot: Sequence[float], x_r_ddot: Sequence[float]) -> ControlStep:
        """Return the law's step for posture x1, velocity x2 and the reference."""


def _diagonal(params: dict, name: str) -> tuple[float, float, float]:
    """Return a positive diagonal gain (3 numbers) of the parameter table, checked."""
    K = gain_matrix(params[name], name)
    if any(abs(K[i, j]) > 0.0 for i in range(3) for j in range(3) if i != j):
        raise ConfigError(name, 'must be a diagonal (3 numbers)')
    return float(K[0, 0]), float(K[1, 1]), float(K[2, 2])


def _step(p: PlatformParams, x1, x2, ep, accel, alpha, e_b) -> ControlStep:
    """Return the step: the voltages B^-1 (accel - A x2) and the errors."""
    A = (p.a_lin, p.a_lin, p.a_rot)  # diagonal of A (eq 9a) [1/s]
    return _result(drive_voltage(x1[2], *(accel[i] - A[i] * x2[i] for i in range(3)), p),
                   ep, e_b, alpha)


def _result(u, ep, e_b, alpha) -> ControlStep:
    """Return the step of voltages u with V1 = |e_p|^2 / 2 and V2 = V1 + |e_b|^2 / 2."""
    V1 = 0.5 * sum(e * e for e in ep)
    return ControlStep(u, ep, e_b, alpha, V1, V1 + 0.5 * sum(e * e for e in e_b))


def _errors(x1, x2, x_r, x_r_dot):
    """Return e_p (heading wrapped) and e_v = x2 - x_r'."""
    ep = (x1[0] - x_r[0], x1[1] - x_r[1], math.remainder(x1[2] - x_r[2], 2.0 * math.pi))
    return ep, tuple(x2[i] - x_r_dot[i] for i in range(3))


class ComputedTorque:
    """Feedback linearisation of eq 9 with PD on e_p: gains Kp [1/s^2] and Kd [1/s]."""

    def __init__(self, platform: PlatformParams, kp, kd):
        self.platform, self.kp, self.kd = platform, kp, kd

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = _errors(x1, x2, x_r, x_r_dot)
        accel = tuple(x_r_ddot[i] - self.kd[i] * ev[i] - self.kp[i] * ep[i] for i in range(3))
        alpha = tuple(x_r_dot[i] - self.kp[i] / self.kd[i] * ep[i] for i in range(3))
        return _step(self.platform, x1, x2, ep, accel, alpha, ev)


class SlidingMode:
    """Sliding surface on e_p with a boundary layer: Lambda [1/s], K [m/s^2], phi [m/s]."""

    def __init__(self, platform: PlatformParams, lam, gain, boundary):
        self.platform, self.lam, self.gain, self.boundary = platform, lam, gain, boundary

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = _errors(x1, x2, x_r, x_r_dot)
        s = tuple(ev[i] + self.lam[i] * ep[i] for i in range(3))
        accel = tuple(
            x_r_ddot[i] - self.lam[i] * ev[i]
            - self.gain[i] * max(-1.0, min(1.0, s[i] / self.boundary[i])) for i in range(3))
        alpha = tuple(x_r_dot[i] - self.lam[i] * ep[i] for i in range(3))
        return _step(self.platform, x1, x2, ep, accel, alpha, s)


class KinematicP:
    """Feed-forward plus P on the posture (gain Kp [1/s]), a velocity loop Kv [1/s] in volts."""

    def __init__(self, platform: PlatformParams, kp, kv):
        self.platform, self.kp, self.kv = platform, kp, kv

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, _ = _errors(x1, x2, x_r, x_r_dot)
        alpha = tuple(x_r_dot[i] - self.kp[i] * ep[i] for i in range(3))
        e_b = tuple(x2[i] - alpha[i] for i in range(3))
        accel = tuple(-self.kv[i] * e_b[i] for i in range(3))
        return _step(self.platform, x1, x2, ep, accel, alpha, e_b)


class MPPI:
    """Sampling-based MPC: batched rollouts of eq 9 in numpy, softmax-weighted (see above)."""

    def __init__(self, platform: PlatformParams, samples: int, horizon: int, dt: float,
                 noise: float, temperature: float, q, r, u_max: float, seed: int):
        self.platform, self.samples, self.horizon, self.dt = platform, samples, horizon, dt
        self.noise, self.temperature, self.u_max = noise, temperature, u_max
        self.q, self.r = np.array(q), np.array(r)
        self.A = np.array([platform.a_lin, platform.a_lin, platform.a_rot])  # [1/s]
        self.plan = np.zeros((horizon, 3))  # [V] the voltages planned over the horizon
        self.rng = np.random.default_rng([seed, 0x4D505049])
        self.tau = dt * np.arange(1, horizon + 1)[:, None]  # [s] the horizon's steps

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = _errors(x1, x2, x_r, x_r_dot)
        r0, r1, r2 = np.array(x_r), np.array(x_r_dot), np.array(x_r_ddot)
        ref = r0 + r1 * self.tau + 0.5 * r2 * self.tau**2  # the reference ahead
        ref_v = r1 + r2 * self.tau
        noise = self.rng.normal(0.0, self.noise, (self.samples, self.horizon, 3))
        v = np.clip(self.plan + noise, -self.u_max, self.u_max)  # [V] (K, H, 3)
        pos = np.tile(np.array(x1, dtype=float), (self.samples, 1))
        vel = np.tile(np.array(x2, dtype=float), (self.samples, 1))
        cost = np.zeros(self.samples)
        for k in range(self.horizon):
            accel = self.A * vel + np.einsum('kij,kj->ki', B_matrix(pos[:, 2], self.platform),
                                             v[:, k])
            vel = vel + self.dt * accel  # eq 9, semi-implicit Euler
            pos = pos + self.dt * vel
            e = pos - ref[k]
            e[:, 2] = np.remainder(e[:, 2] + np.pi, 2.0 * np.pi) - np.pi
            cost += (self.q * e * e).sum(axis=1) + (self.r * (vel - ref_v[k])**2).sum(axis=1)
        w = np.exp(-(cost - cost.min()) / self.temperature)
        self.plan = np.einsum('k,khj->hj', w / w.sum(), v)
        u = tuple(float(c) for c in self.plan[0])
        self.plan = np.vstack([self.plan[1:], self.plan[-1:]])  # warm start, shifted a step
        alpha = tuple(x_r_dot[i] - ep[i] / (self.horizon * self.dt) for i in range(3))
        return _result(u, ep, ev, alpha)


BUILT_IN: dict[str, Callable[[PlatformParams, dict], ControlLaw]] = {
    'backstepping': lambda platform, p: BacksteppingController(
        platform, p['controller.K1'], p['controller.K2']),
    'computed_torque': lambda platform, p: ComputedTorque(
        platform, _diagonal(p, 'controller.kp'), _diagonal(p, 'controller.kd')),
    'mppi': lambda platform, p: MPPI(
        platform, p['controller.mppi_samples'], p['controller.mppi_horizon'],
        p['controller.mppi_dt'], p['controller.mppi_noise'], p['controller.mppi_temperature'],
        _diagonal(p, 'controller.mppi_q'), _diagonal(p, 'controller.mppi_r'), p['plant.u_max'],
        p['run.seed']),
    'kinematic_p': lambda platform, p: KinematicP(
        platform, _diagonal(p, 'controller.kin_kp'), _diagonal(p, 'controller.kin_kv')),
    'sliding_mode': lambda platform, p: SlidingMode(
        platform, _diagonal(p, 'controller.smc_lambda'), _diagonal(p, 'controller.smc_gain'),
        _diagonal(p, 'controller.smc_boundary')),
}


def available() -> list[str]:
    """Return the names of every law: the built-in ones and those registered as entry points."""
    return sorted(set(BUILT_IN) | {ep.name for ep in entry_points(group=ENTRY_POINTS)})


def make_law(platform: PlatformParams, params: dict) -> ControlLaw:
    """Return the law ``controller.law`` names, its gains from the table (ConfigError if bad)."""
    name = params['controller.law']
    factory = BUILT_IN.get(name)
    if factory is None:
        found = [ep for ep in entry_points(group=ENTRY_POINTS) if ep.name == name]
        if not found:
            raise ConfigError('controller.law',
                              f'no law {name!r} (known: {", ".join(available())})')
        factory = found[0].load()
    return factory(platform, params)
