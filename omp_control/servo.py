"""
A slave unit (paper Sec. 5): one wheel's servo, its encoder speed and the voltage it applies.

In ``voltage`` mode the servo applies the master's u_i of eq 20; in ``velocity`` mode it runs
a PI loop from the master's wheel-speed setpoint to the speed it measures from its encoder.
Either way the voltage is clipped to the supply. Readings and commands carry their stamps
[ns]; a repeated stamp returns the result already computed for it (so a re-sent message
changes nothing), an older one is ignored.

Watchdog: on its first tick (``tick(now)``: each encoder reading, and a timer in realtime)
after the last valid command is older than ``stale_after``, the servo applies exactly 0 V.
A command already that old when it arrives is dropped, and so is a NaN or infinite one,
which does not refresh the watchdog: a stream of fresh NaN commands still stops the wheel.
The ticks are the servo's clock: a command before the first tick, or stamped more than
``stale_after`` ahead of the latest, is dropped too. A command answers a period whose encoder
reading the servo has had; one from the future would never grow old.

Periods: a command answers the period of an encoder reading (its stamp); one that comes after
its period, the servo's clock more than ``period`` past its stamp, is late: dropped (a motor
never gets a command after its period) and counted in ``late``. ``missed`` counts the periods,
from the first command on, that got no command in time (late or never).

A clock that jumps (``restart``): what the servo knew is of another time base, so it applies
0 V and starts over as at power-up, taking commands again from its next tick on.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

SERVO_MODES = ('voltage', 'velocity')


@dataclass(frozen=True)
class ServoParams:
    mode: str  # "voltage" or "velocity"
    kp: float  # [V s/rad] proportional gain of the velocity loop
    ki: float  # [V/rad] integral gain of the velocity loop
    u_max: float  # [V] supply
    stale_after: float = math.inf  # [s] watchdog: command age that cuts the motor to 0 V
    period: float = math.inf  # [s] a command this much older than the servo's clock is late

    @classmethod
    def from_params(cls, p: dict) -> 'ServoParams':
        return cls(p['servo.mode'], p['servo.kp'], p['servo.ki'], p['plant.u_max'],
                   p['servo.stale_periods'] * p['controller.period'], p['controller.period'])


def clip_voltage(u: float, u_max: float) -> float:
    """Clip u to [-u_max, u_max] [V]; NaN is no command and gives 0 V."""
    if u != u:
        return 0.0
    return u_max if u > u_max else (-u_max if u < -u_max else u)


class WheelServo:
    """One slave unit: its encoder speed, its watchdog and the voltage it applies."""

    def __init__(self, params: ServoParams):
        self.params = params
        # (stamp, angle) of the latest encoder reading
        self._reading: tuple[int, float] | None = None
        self.speed = 0.0  # [rad/s] measured wheel speed
        self._command_stamp: int | None = None
        self.voltage = 0.0  # [V] applied voltage
        self._integral = 0.0  # [rad] integral of the speed error (velocity mode)
        self._now: int | None = None  # [ns] the latest tick
        self._stale_ns = params.stale_after * 1e9
        self.dropped = 0  # commands refused
        self.refused = ''  # why the latest refused command was
        self._period_ns = params.period * 1e9
        self.periods = 0  # encoder periods since the first command
        self.missed = 0  # of them, without a command in time
        self.late = 0  # commands that came after their period

    def measure(self, stamp: int, angle: float) -> float:
        """Wheel speed [rad/s] from this encoder angle [rad] and the previous reading."""
        if self._reading is not None:
            last_stamp, last_angle = self._reading
            if stamp <= last_stamp:
                return self.speed
            if self._command_stamp is not None:  # the period of the last reading is over
                self.periods += 1
                self.missed += self._command_stamp < last_stamp
            speed = (angle - last_angle) / ((stamp - last_stamp) * 1e-9)
            if not math.isfinite(speed):
                return self.speed  # an absurd jump (angles near the float limit): no reading
            self.speed = speed
        self._reading = (stamp, angle)
        return self.speed

    @property
    def now(self) -> int | None:
        """Return the servo's clock [ns]: its latest tick (None before the first)."""
        return self._now

    def apply(self, stamp: int, command: float) -> float | None:
        """
        Return the voltage [V] for the master's command (u_i [V] or a speed setpoint [rad/s]).

        None for a command refused (``refused`` says why).
        """
        if not math.isfinite(command):
            return self._refuse(f'non-finite command {command}')
        if self._now is None:
            return self._refuse('no clock yet (no encoder reading)')
        if self._now - stamp > self._stale_ns:
            return self._refuse('stale on arrival')
        if stamp - self._now > self._stale_ns:
            return self._refuse("stamped ahead of the servo's clock")
        if self._now - stamp > self._period_ns:
            self.late += 1
            return self._refuse('late: after its period')
        if self._command_stamp is not None and stamp <= self._command_stamp:
            return self.voltage
        p = self.params
        if p.mode == 'voltage':
            self.voltage = clip_voltage(command, p.u_max)
        else:
            dt = 0.0 if self._command_stamp is None else (stamp - self._command_stamp) * 1e-9
            error = command - self.speed
            integral = self._integral + error * dt
            raw = p.kp * error + p.ki * integral
            self.voltage = clip_voltage(raw, p.u_max)
            if self.voltage == raw or math.copysign(1.0, raw) != math.copysign(1.0, error):
                self._integral = integral  # anti-windup: hold the integral while pushing a rail
        self._command_stamp = stamp
        return self.voltage

    def _refuse(self, reason: str) -> None:
        self.dropped += 1
        self.refused = reason
        return None

    def restart(self) -> None:
        """Forget every reading, command and tick (the clock jumped), and apply 0 V."""
        self._reading = self._command_stamp = self._now = None
        self.speed = self.voltage = self._integral = 0.0

    def tick(self, now: int) -> bool:
        """Run the watchdog at time ``now`` [ns]; True when it has just cut the motor to 0 V."""
        self._now = now if self._now is None else max(self._now, now)
        age = math.inf if self._command_stamp is None else self._now - self._command_stamp
        if self.voltage != 0.0 and age > self._stale_ns:
            self.voltage, self._integral = 0.0, 0.0
            return True
        return False
