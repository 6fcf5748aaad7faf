"""
The simulated platform with its sensors: what the plant_sim node publishes, period by period.

``PlantSimulator`` holds the plant, integrates it over one control period from the applied
voltages (1 ms RK4 steps), accumulates the wheel angles for the encoders (trapezoid rule on
the wheel speeds of eq 4 at each step) and produces one ``SensorFrame`` per period: camera
image, magnetic field, encoder angles, the wheel odometry (omp_control.odometry: dead reckoning
on the encoders from the initial pose) and the ground truth. The stamp of plant time
t is clock_start + t in integer nanoseconds. With sensors.delay_periods = d, the camera,
the field and the encoders of period k show what they read at period k - d (period 0 before
that), stamped k: a sensor latency the controller does not know of. The ground truth is never
delayed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omp_control.config import PlantConfig
from omp_control.dynamics import rk4_hold_wheels, saturate
from omp_control.odometry import WheelOdometry
from omp_control.registry import MissingExtra
from omp_perception.noise import CAMERA_STREAM, seed_for
from omp_sim.floor import make_plant, RoughPlant
from omp_sim.sensors import camera_model, encoder_angle, magnetic_field


@dataclass(frozen=True)
class SensorFrame:
    k: int  # period index
    stamp: int  # [ns]
    image: np.ndarray  # mono8 (height, width)
    field: tuple[float, float, float]  # [T] platform frame
    encoder_angles: tuple[float, float, float]  # [rad] whole encoder counts
    pose: tuple[float, float, float]  # [m, m, rad] ground truth
    twist: tuple[float, float, float]  # [m/s, m/s, rad/s] ground truth, global frame
    odom_pose: tuple[float, float, float]  # [m, m, rad] wheel odometry from the encoders
    odom_twist: tuple[float, float, float]  # [m/s, m/s, rad/s] the same, global frame


def clock_start(p: dict) -> int:
    """Return the stamp [ns] of plant time 0 (run.clock_start)."""
    return round(p['run.clock_start'] * 1e9)


def stamp_at(clock_start: int, steps: int, dt: float) -> int:
    """Return the stamp [ns] of plant time ``steps`` steps of ``dt`` [s] after ``clock_start``."""
    return clock_start + round(steps * dt * 1e9)


def compiled_kernel():
    """
    Return the plant's period (omp_control.dynamics.rk4_hold_wheels) compiled, if numba is here.

    From omp_sim.batch, of the extra [studies]; without it the function as it is. A node
    process leaves it (it imports no extra): its plant runs the same function interpreted.
    """
    try:
        from omp_sim.batch import rk4_hold_wheels as compiled
    except MissingExtra:
        return rk4_hold_wheels
    return compiled


class PlantSimulator:
    """
    The plant and its sensors, advanced one control period (or a step) at a time.

    ``kernel``: the plant's period, ``rk4_hold_wheels`` or the same function compiled
    (``compiled_kernel``); alike to the last bit.
    """

    def __init__(self, cfg: PlantConfig, kernel=rk4_hold_wheels):
        self.cfg, self._kernel = cfg, kernel
        self.plant = make_plant(cfg)  # eq 9, or with the floor's disturbances (omp_sim.floor)
        self.rough = isinstance(self.plant, RoughPlant)
        p = cfg.params
        self.camera = camera_model(p, cfg.path)  # the ideal camera's, or through the model
        self.steps = 0  # plant steps since t = 0
        self.wheel_angles = [0.0, 0.0, 0.0]  # [rad]
        p = cfg.params
        self._seed, self._cpr = p['run.seed'], p['encoder.counts_per_rev']
        self._field = (p['magnetometer.horizontal'], p['magnetometer.vertical'])
        self._hard_iron = tuple(p['magnetometer.hard_iron'])  # [T]
        self._delay = p['sensors.delay_periods']  # [periods]
        self._clock_start = clock_start(p)  # [ns] the stamp of t = 0
        # period -> (pose, wheel angles) the sensors read then
        self._history: dict[int, tuple] = {}
        # dead reckoning on the controller's model from the encoders, from the initial pose
        self.odometry = WheelOdometry(cfg.platform, p['initial.pose'])
        self._odom_k = 0  # the period the odometry has reached

    @property
    def k(self) -> int:
        """Index of the current (or last begun) control period."""
        return self.steps // self.cfg.substeps

    @property
    def t(self) -> float:
        """Sim time of the plant [s]."""
        return self.steps * self.cfg.dt

    @property
    def stamp(self) -> int:
        """Sim time of the plant as a stamp [ns]."""
        return stamp_at(self._clock_start, self.steps, self.cfg.dt)

    def frame(self, mark=None, noise: np.ndarray | None = None) -> SensorFrame:
        """
        Return the sensor readings now (at a period boundary in the lockstep order).

        ``mark``: omp_sim.components.marker's, told of the plant's part and the camera's;
        ``noise``: the camera's pixel noise of this stamp drawn already (omp_sim.noise_ahead),
        else drawn here.
        """
        x = self.plant.x
        pose, twist = x[:3], x[3:]
        stamp, k = self.stamp, self.k
        self._history[k] = (pose, twist, tuple(self.wheel_angles))
        for old in [j for j in self._history if j < k - self._delay]:
            del self._history[old]
        # period k - delay (or the first)
        seen, moving, angles = self._history[min(self._history)]
        if mark is not None:
            mark('plant')
        if noise is None:
            image = self.camera.render(seen, seed_for(self._seed, CAMERA_STREAM, stamp), moving)
        else:
            image = self.camera.render(seen, None, moving, noise)
        if mark is not None:
            mark('render')
        encoders = tuple(encoder_angle(a, self._cpr) for a in angles)
        if k > self._odom_k:  # a frame sent again leaves the odometry where it is
            self.odometry.update(encoders, (k - self._odom_k) * self.cfg.period)
            self._odom_k = k
        frame = SensorFrame(
            k=k,
            stamp=stamp,
            image=image,
            field=magnetic_field(seen[2], *self._field, self._slope(seen), self._hard_iron),
            encoder_angles=encoders,
            pose=pose,
            twist=twist,
            odom_pose=self.odometry.pose,
            odom_twist=self.odometry.twist,
        )
        if mark is not None:
            mark('plant')
        return frame

    def _slope(self, pose) -> tuple[float, float]:
        """Return the floor's gradient under the platform at ``pose`` (0, 0 on a flat floor)."""
        field = getattr(self.plant, 'field', None)
        return (0.0, 0.0) if field is None else field.gradient(pose[0], pose[1])

    def advance(self, voltages, steps: int | None = None) -> None:
        """
        Integrate with these motor voltages [V], clipped to the supply.

        For ``steps`` plant steps, by default one control period.
        """
        u = saturate(voltages, self.cfg.u_max)
        steps = self.cfg.substeps if steps is None else steps
        if self.rough:  # its wheels' angles are its own, with the ripple and the gears' play
            self.plant.advance(u, steps)
            self.wheel_angles[:] = self.plant.encoder_angles
        else:
            self.wheel_angles[:] = self.plant.advance_wheels(
                u, steps, tuple(self.wheel_angles), self._kernel)
        self.steps += steps
