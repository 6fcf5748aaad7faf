"""
The master unit (paper Sec. 5): builds e_p and x2 from its sensors, runs the control law.

Error sources:

* ``ground_truth`` (the paper's simulation): x1 and x2 are the true pose and velocity, the
  reference moves along the path at v_R in time (trajectory tracking, as omp-sim);
* ``camera`` (the paper's experiment): e_p comes from the camera's auxiliary errors and the
  compass heading by eq 25, x2 from the measured wheel speeds by eq 6. The camera sees the
  line's point nearest the platform, so the reference is that point (path following): its
  heading is theta_C - e3 and its curvature is, by ``master.curvature_source``, the path's at
  the arc length the master estimates for it (``path``; omp_control.along_track: odometry
  corrected by the line's heading), the camera's measurement of the line's curvature
  (``camera``), or the two weighted by their variances (``fused``: the path's is as
  uncertain as its slope dkappa/ds times the arc length's standard deviation, the camera's
  has ``master.camera_curvature_std``). Where the camera has no curvature (too few rows
  see the line) the path's is used; the curvature's change along the arc always comes from
  the path.

Line lost (camera): for up to ``master.line_lost_frames`` frames without the line the master
holds the last line seen; then it stops the platform, and drives again only after
``master.line_resume_frames`` frames with the line in a row (hysteresis). Errors so large
that V2 (eq 16) is not finite stop it too, and so does a stale input (the node's check).
A clock that jumps restarts what depends on the periods gone by (``restart``).
A stop is a controlled stop (omp_control.stop): in voltage mode the master brakes the
platform to rest within the supply by the model of eq 9, from the measured wheel speeds (or
the model's prediction of them when they are stale), then commands 0 V; in velocity mode it
sets every wheel speed to 0, which the servos' PI loops hold within their supply. The
servos' watchdog, 0 V once commands stop coming, stays the last resort.

Latency (camera, ``master.latency_periods`` = d > 0): sensors that report d periods late
make the loop see an old platform; the master then runs the law on a prediction, the
platform d periods on from what it measured by the model of eq 9 under the voltages it sent
since, and the reference d periods on along its arc (a Smith-predictor-like compensation;
the paper has none).

In ``voltage`` servo mode the commands are eq 20's u, scaled down as a whole where a wheel
would pass the supply (the direction of B u is kept); in ``velocity`` mode they are the wheel
speeds of the stabilising function alpha (eq 12) by eq 4, scaled the same way to
servo.max_speed, which the servos' PI loops track.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

from omp_control.along_track import AlongTrackParams, ArcLengthEstimator
from omp_control.config import ControlConfig
from omp_control.controller import ControlStep, scale_to_limit
from omp_control.dynamics import Plant
from omp_control.errors import ConfigError, PlanRefused
from omp_control.laws import make_law
from omp_control.model import platform_rates, wheel_rates, world_to_body
from omp_control.paths import ReferenceGenerator
from omp_control.plan import BlendedReference, plan_path
from omp_control.stop import Brake, BrakeParams

ERROR_SOURCES = ('camera', 'ground_truth', 'odometry')
ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class MasterOutput:
    """Commands for the three servos and what the law computed (None when it did not run)."""

    command: tuple[float, float, float]  # [V] (voltage mode) or [rad/s] (velocity mode)
    step: ControlStep | None
    reason: str = ''  # why the platform is stopped, if it is
    # [m/s, m/s, rad/s] the body velocity for /cmd_vel (master.cmd_vel; 0 when stopped)
    twist: tuple[float, float, float] = (0.0, 0.0, 0.0)


class LineWatch:
    """
    Stop after ``stop_after`` frames without the line.

    Drive again after ``resume_after`` with it.
    """

    def __init__(self, stop_after: int, resume_after: int):
        self.stop_after, self.resume_after = stop_after, resume_after
        self.missing = self.seen = 0
        self.stopped = False

    def update(self, found: bool) -> bool:
        """Count this frame; True while the platform may drive."""
        if found:
            self.seen, self.missing = self.seen + 1, 0
            if self.stopped and self.seen >= self.resume_after:
                self.stopped = False
        else:
            self.missing, self.seen = self.missing + 1, 0
            if self.missing >= self.stop_after:
                self.stopped = True
        return not self.stopped


def stale_input(now: int, stamps: dict[str, int | None], limit: int) -> str | None:
    """Return the first input (by name) whose latest stamp is over ``limit`` [ns] old at now."""
    for name, stamp in stamps.items():
        if stamp is None or now - stamp > limit:
            return name
    return None


class BacksteppingMaster:
    """The master unit: from the error source to the servos' commands, period by period."""

    def __init__(self, cfg: ControlConfig):
        self.cfg = cfg
        self.error_source = cfg.params['master.error_source']
        self.servo_mode = cfg.params['servo.mode']
        self.cmd_vel = cfg.params['master.cmd_vel']
        self.controller = make_law(cfg.platform, cfg.params)  # controller.law
        self.reference = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0)
        p = cfg.params
        self.along_params = AlongTrackParams(
            q=p['master.along_track_q'], R=p['master.along_track_heading_std']**2,
            P0=p['master.along_track_s0_std']**2)
        self.curvature_source = p['master.curvature_source']
        self.camera_curvature_var = p['master.camera_curvature_std']**2  # [1/m^2]
        # [periods] sensor latency it compensates
        self.latency = cfg.params['master.latency_periods']
        if self.latency and self.servo_mode != 'voltage':
            raise ConfigError(
                'master.latency_periods',
                'compensation needs servo.mode voltage (it replays the voltages sent)')
        self.brake_params = BrakeParams(
            cfg.platform, cfg.period, cfg.u_max, p['master.rest_speed'], p['master.rest_rate'],
            averaged=self.error_source == 'camera', gain=p['master.brake_gain'],
            latency=self.latency, dt=cfg.dt)
        self.restart(back=True)

    def restart(self, back: bool) -> None:
        """
        Start over what depends on the periods gone by (at the start, and when the clock jumps).

        The line watch (no line until one is seen), the commands remembered for the latency
        compensation and the brake; the along-track estimate starts again from s0 when the clock
        went back (``back``: a replay or run restarted), and keeps its arc length with its
        variance opened to P0 when the clock jumped ahead (the platform moved unseen).
        """
        p = self.cfg.params
        self.line_watch = LineWatch(p['master.line_lost_frames'], p['master.line_resume_frames'])
        self.last_line: tuple[float, float, float] | None = None
        self.last_kappa = math.nan  # [1/m] the camera's curvature of the last line seen
        # the commands of the last periods [V]
        self.sent = deque([ZERO] * self.latency, maxlen=self.latency)
        self.brake = Brake(self.brake_params)
        if back:
            self.along = ArcLengthEstimator(self.cfg.path, self.cfg.s0, self.along_params)
        else:
            self.along.P = max(self.along.P, self.along_params.P0)

    def replan(self, t: float, points, frame_id: str, frame: str):
        """
        Follow the path through ``points`` [(x, y) m] from t [s] on, blending over plan_blend.

        Returns the new path; raises PlanRefused (and keeps the old path) if it cannot be
        followed (omp_control.plan.plan_path), or in camera mode, which follows the line on
        the floor.
        """
        if self.error_source == 'camera':
            raise PlanRefused('error_source camera follows the line on the floor, not /plan')
        p = self.cfg.params
        path = plan_path(points, frame_id, frame, p['master.plan_crossings'])
        self.reference = BlendedReference(self.reference, path, t, p['master.plan_blend'])
        return path

    def from_pose(self, t: float, pose, twist) -> MasterOutput:
        """
        Run the law on a pose [m, m, rad] and velocity [m/s, m/s, rad/s] at t [s].

        The ground truth, or the odometry's estimate of them (error_source odometry).
        """
        ref = self.reference.at(t)
        step = self.controller.compute(
            pose, twist, ref.x_r.tolist(), ref.x_r_dot.tolist(), ref.x_r_ddot.tolist())
        return self._output(step, pose[2], wheel_rates(pose[2], *twist, self.cfg.platform))

    def from_sensors(
        self, e1: float, e2: float, e3: float, theta_c: float, wheel_speeds,
        kappa_c: float = math.nan
    ) -> MasterOutput:
        """
        Run the law on the camera's auxiliary errors, the compass and the wheel speeds.

        e1, e2, e3 [m, m, rad], the compass heading theta_c [rad], the measured wheel speeds
        [rad/s] and the line's curvature the camera measured kappa_c [1/m] (NaN: none); the
        reference advances by one period.
        """
        c, s = math.cos(theta_c), math.sin(theta_c)
        e_x, e_y = e1 * c - e2 * s, e1 * s + e2 * c  # eq 25
        P = self.cfg.platform
        x2 = platform_rates(theta_c, *wheel_speeds, P)  # eq 6
        theta_r = theta_c - e3
        self.along.correct(theta_r)
        g = self.cfg.path.sample_at(self.along.s)
        dkappa, v = g.dcurvature, self.cfg.v_R
        kappa = self._curvature(g.curvature, dkappa, kappa_c)
        cr, sr = math.cos(theta_r), math.sin(theta_r)
        # x1 - x_r must be e_p: place the reference at the origin and the platform at e_p
        x1, x_r = (e_x, e_y, theta_c), (0.0, 0.0, theta_r)
        if self.latency:
            x1, x2, x_r = self._predict(x1, x2, theta_r, v, kappa)
        c_r, s_r = math.cos(x_r[2]), math.sin(x_r[2])
        x_r_dot = (v * c_r, v * s_r, v * kappa)
        x_r_ddot = (-v * v * kappa * s_r, v * v * kappa * c_r, v * v * dkappa)
        step = self.controller.compute(x1, x2, x_r, x_r_dot, x_r_ddot)
        # odometry for the next period: the speed along the line, the offset to its left
        self.along.predict(x2[0] * cr + x2[1] * sr, -e_x * sr + e_y * cr, self.cfg.period)
        return self._output(step, theta_c, wheel_speeds)

    def _curvature(self, kappa_p: float, dkappa: float, kappa_c: float) -> float:
        """
        Return the reference's curvature [1/m] by ``master.curvature_source``.

        kappa_p is the path's at the estimated arc length, dkappa its slope [1/m^2], kappa_c
        the camera's (NaN: none).
        """
        if self.curvature_source == 'path' or not math.isfinite(kappa_c):
            return kappa_p
        if self.curvature_source == 'camera':
            return kappa_c
        var_p = (dkappa * self.along.std)**2  # [1/m^2]
        var_c = self.camera_curvature_var
        return (kappa_p * var_c + kappa_c * var_p) / (var_c + var_p)

    def _predict(self, x1, x2, theta_r: float, v: float, kappa: float):
        """
        Latency compensation.

        The platform and the reference ``latency`` periods on from what the sensors saw, by the
        model (eq 9) under the voltages sent since (each held a period) and by the reference's arc
        of curvature kappa [1/m] at v [m/s].
        """
        model = Plant(self.cfg.platform, (*x1, *x2), self.cfg.dt)
        for u in self.sent:
            model.advance(u, self.cfg.substeps)
        x = model.x
        tau = self.latency * self.cfg.period  # [s]
        turn = v * kappa * tau  # [rad]
        if abs(turn) > 1e-12:
            dx = (math.sin(theta_r + turn) - math.sin(theta_r)) / kappa
            dy = (math.cos(theta_r) - math.cos(theta_r + turn)) / kappa
        else:
            dx, dy = v * tau * math.cos(theta_r), v * tau * math.sin(theta_r)
        return x[:3], x[3:], (dx, dy, theta_r + turn)

    def from_camera(self, line, theta_c: float, wheel_speeds,
                    kappa_c: float = math.nan) -> MasterOutput:
        """
        Run the camera-mode period.

        ``line`` is (e1, e2, e3) or None when the frame had no line; kappa_c [1/m] the line's
        curvature the camera measured in it (NaN: none).
        """
        drive = self.line_watch.update(line is not None)
        if line is not None:
            self.last_line = tuple(line)
            self.last_kappa = kappa_c
        if not drive or self.last_line is None:
            out = self.stopped('line lost', wheel_speeds)
        else:
            out = self.from_sensors(*self.last_line, theta_c, wheel_speeds, self.last_kappa)
        if self.latency:
            self.sent.append(out.command)
        return out

    def stopped(self, reason: str, wheel_speeds=None) -> MasterOutput:
        """
        Return the controlled stop's commands for one period, the stop's reason with them.

        Voltage mode: the brake's voltages from the wheel speeds [rad/s] (None: stale, the
        model's prediction), 0 V at rest; velocity mode: a zero speed setpoint.
        """
        if self.servo_mode != 'voltage':
            return MasterOutput(ZERO, None, reason)
        return MasterOutput(self.brake.command(wheel_speeds), None, reason)

    def _output(self, step: ControlStep, theta: float, wheel_speeds) -> MasterOutput:
        if not math.isfinite(step.V2):  # errors past the float range (V2 sums their squares)
            return self.stopped('errors out of range', wheel_speeds)
        u = scale_to_limit(step.u, self.cfg.u_max)
        twist = self._twist(step, u, theta, wheel_speeds)
        if self.servo_mode == 'voltage':
            self.brake.observe(wheel_speeds, u)
            return MasterOutput(u, step, twist=twist)
        w = wheel_rates(theta, *step.alpha, self.cfg.platform)  # eq 4 on alpha
        return MasterOutput(scale_to_limit(w, self.cfg.params['servo.max_speed']), step,
                            twist=twist)

    def _twist(self, step: ControlStep, u, theta: float, wheel_speeds):
        """
        Return the body velocity [m/s, m/s, rad/s] for /cmd_vel by ``master.cmd_vel``.

        alpha: eq 12's alpha turned into the body frame at theta [rad]; reached: the velocity
        the voltages u [V] (within the supply) bring the model (eq 9) to over one period from
        the velocity of the wheel speeds [rad/s] (eq 6), in the body frame of the period's end.
        """
        if self.cmd_vel == 'off':
            return ZERO
        if self.cmd_vel == 'alpha':
            return (*world_to_body(theta, step.alpha[0], step.alpha[1]), step.alpha[2])
        model = Plant(self.cfg.platform,
                      (0.0, 0.0, theta, *platform_rates(theta, *wheel_speeds, self.cfg.platform)),
                      self.cfg.dt)
        x = model.advance(u, self.cfg.substeps)
        return (*world_to_body(x[2], x[3], x[4]), float(x[5]))
