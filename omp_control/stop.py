"""
The controlled stop: brake the platform to rest within the supply by eq 9, then 0 V.

A stop category 1 (IEC 60204-1, 9.2.2): the drives stay powered to decelerate the platform,
and the power is removed once it is at rest. Cutting the voltage at once (category 0) would
let the platform coast on, slowed only by its wheels' friction beta: the paper's platform
(beta 0.01 N s/m, m 4.5 kg; a = -3 beta / (2 m) = -0.0033 1/s) would roll for minutes.

Each period T the brake asks for the acceleration that brings each of the platform's
body-frame velocities x2_b = (v_x, v_y, omega) to zero at the end of the period under eq 9
(x2' = A x2 + B u with A = diag(a, a, c), eq 9a; A commutes with the body frame's rotation):

    b_i = -a_i e^(a_i T) x2_i / (e^(a_i T) - 1)      (b_i = -x2_i / T where a_i = 0)

and the voltages u = B^-1 b (eq 9b, B's inverse), scaled as a whole to the supply u_max so
that the direction of B u is kept (omp_control.controller.scale_to_limit). Fast, that is full
braking against the velocity, the most the supply gives; slow, the voltage that stops the
platform at the end of the period. At rest (|v| below ``rest_speed`` and |omega| below
``rest_rate``) it commands 0 V, and keeps to 0 V until the speed passes twice those (so that
an encoder count more or less does not wake it).

The stop runs in two phases. Planned: from the velocity measured when the stop begins, the
brake runs on the model's prediction alone, deadbeat, so that it brakes as hard as the supply
allows and no delay in the measurements can make it oscillate; the plan ends when the model
says the platform is at rest. Feedback: then, on the measurements, it takes off only a share
g (``gain``) of what speed is left each period, which the model's errors leave; g < 1 keeps
it stable when the wheel speeds come later than it knows (x_k+1 = x_k - g x_k-d is stable for
g < 2 sin(pi / (4 d + 2)): 1 for d = 1, 0.62 for d = 2).

The velocities come from the wheel speeds (eq 6 at heading 0: the body frame). Encoder speeds
are means over the last period, half a period behind the platform: the brake carries them to
the present by the model, x2 = mean + (A mean + B u) T / 2 under the voltages u held over that
period (exact to first order in T); speeds ``latency`` periods old it carries on by the model
under the commands sent since (as the master's latency compensation does). When no fresh
wheel speeds come (a stale encoder), it runs on the model's prediction: the last estimate
carried one period on per command under the voltages it sent.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Sequence

from omp_control.controller import scale_to_limit
from omp_control.dynamics import Plant
from omp_control.model import (
    drive_acceleration, drive_voltage, platform_rates, PlatformParams, world_to_body)

ZERO = (0.0, 0.0, 0.0)
DRIVING, PLANNED, FEEDBACK = 'driving', 'planned', 'feedback'  # a brake's phases


@dataclass(frozen=True)
class BrakeParams:
    """What the brake needs: the model, its period and supply, and what counts as at rest."""

    platform: PlatformParams  # the model the brake inverts (eq 9)
    period: float  # [s] T, each command held that long
    u_max: float  # [V] supply
    rest_speed: float  # [m/s] below it (and below rest_rate) the platform is at rest
    rest_rate: float  # [rad/s]
    averaged: bool = True  # the wheel speeds are means over the last period (encoders)
    gain: float = 1.0  # [1] g: the share of the speed taken off each period (1: deadbeat)
    latency: int = 0  # [periods] d: how old the wheel speeds are when they come
    dt: float = 1e-3  # [s] step of the model's prediction without fresh wheel speeds


def deadbeat_gain(a: float, period: float) -> float:
    """Return k with b = -k x2: the acceleration that stops x2' = a x2 + b in one period [1/s]."""
    if a == 0.0:
        return 1.0 / period
    g = math.exp(a * period)
    return a * g / (g - 1.0)


class Brake:
    """Voltages that bring the platform to rest, period by period, and 0 V once it is."""

    def __init__(self, params: BrakeParams):
        self.params = params
        P = params.platform
        self._k_lin = deadbeat_gain(P.a_lin, params.period)  # [1/s]
        self._k_rot = deadbeat_gain(P.a_rot, params.period)  # [1/s]
        # [m/s, m/s, rad/s] body-frame velocity now: measured or predicted
        self.velocity: tuple[float, float, float] | None = None
        # [V] the last d + 1 commands, oldest first: the one held over the period the newest
        # wheel speeds are the mean of, and the d sent since
        self._sent = deque([ZERO] * (params.latency + 1), maxlen=params.latency + 1)
        self._steps = max(1, round(params.period / params.dt))
        self.resting = False
        self.phase = DRIVING

    def _below(self, velocity, k: float) -> bool:
        vx, vy, w = velocity
        p = self.params
        return math.hypot(vx, vy) < k * p.rest_speed and abs(w) < k * p.rest_rate

    def at_rest(self) -> bool:
        """Whether the platform is at rest (twice the limits once it was: hysteresis)."""
        self.resting = self._below(self.velocity, 2.0 if self.resting else 1.0)
        return self.resting

    def _measured(self, wheel_speeds: Sequence[float]) -> tuple[float, float, float]:
        """Return the body-frame velocity now from wheel speeds [rad/s] (eq 6 at heading 0)."""
        P = self.params.platform
        v = platform_rates(0.0, *wheel_speeds, P)
        if self.params.averaged:
            bx, by, bw = drive_acceleration(0.0, *self._sent[0], P)  # B u of the period measured
            h = 0.5 * self.params.period
            v = (v[0] + h * (P.a_lin * v[0] + bx), v[1] + h * (P.a_lin * v[1] + by),
                 v[2] + h * (P.a_rot * v[2] + bw))
        for u in list(self._sent)[1:]:  # d periods old: on by the commands sent since
            v = self._carried(v, u)
        return v

    def command(self, wheel_speeds: Sequence[float] | None = None) -> tuple[float, float, float]:
        """
        Return this period's voltages [V] from the measured wheel speeds [rad/s].

        None when no fresh ones came: the model's prediction is used instead (0 V if the brake
        never had a measurement: it cannot know which way to brake).
        """
        carried = self.phase == PLANNED
        if carried:
            self.velocity = self._carried(self.velocity, self._sent[-1])  # on the plan
            if self._below(self.velocity, 1.0):
                self.phase = FEEDBACK  # at rest by the model: the measurements say the rest
        if self.phase != PLANNED:
            if wheel_speeds is not None and all(math.isfinite(z) for z in wheel_speeds):
                self.velocity = self._measured(wheel_speeds)
            elif self.velocity is not None and not carried:
                self.velocity = self._carried(self.velocity, self._sent[-1])
            if self.phase == DRIVING and self.velocity is not None:
                self.phase = PLANNED  # the stop begins: plan it on what was measured
        u = ZERO
        if self.velocity is not None and not self.at_rest():
            g = 1.0 if self.phase == PLANNED else self.params.gain
            vx, vy, w = self.velocity
            b = (-g * self._k_lin * vx, -g * self._k_lin * vy, -g * self._k_rot * w)
            u = scale_to_limit(drive_voltage(0.0, *b, self.params.platform), self.params.u_max)
        self._sent.append(u)
        return u

    def _carried(self, v, u) -> tuple[float, float, float]:
        """Return the body-frame velocity v one period on under the voltages u, by eq 9."""
        model = Plant(self.params.platform, (0.0, 0.0, 0.0, *v), self.params.period / self._steps)
        x = model.advance(u, self._steps)  # from heading 0: the body frame at the start
        return (*world_to_body(x[2], x[3], x[4]), x[5])

    def observe(self, wheel_speeds: Sequence[float], sent: Sequence[float]) -> None:
        """Keep a driving period's wheel speeds [rad/s] and command [V], to predict from."""
        if all(math.isfinite(z) for z in wheel_speeds):
            self.velocity = self._measured(wheel_speeds)
        self._sent.append(tuple(sent))
        self.resting, self.phase = False, DRIVING


def stopping_limit(platform: PlatformParams, u_max: float, speed: float,
                   direction: float) -> tuple[float, float]:
    """
    Return the least (distance [m], time [s]) in which the supply can stop the platform.

    From ``speed`` [m/s] along ``direction`` [rad] in its body frame, not turning, braking
    straight against the velocity with the most the supply gives along it (b_max: the largest
    b with B^-1 b within u_max) against friction: v' = a v - b_max (eq 9), continuous in time.
    """
    u = drive_voltage(0.0, math.cos(direction), math.sin(direction), 0.0, platform)  # per m/s^2
    b = u_max / max(abs(u[0]), abs(u[1]), abs(u[2]))  # [m/s^2]
    a = -platform.a_lin  # [1/s] >= 0
    if a == 0.0:
        return speed**2 / (2.0 * b), speed / b
    t = math.log1p(a * speed / b) / a
    return (speed - b * t) / a, t
