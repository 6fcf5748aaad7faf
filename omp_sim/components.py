"""
The node graph's components composed in one process, in the graph's lockstep order.

Period k: the plant's sensor frame; each servo's encoder speed; the camera line detector and
the compass; the master's commands; each servo's applied voltage; the plant advances one
period. These are the same core objects the nodes wrap, with the same seeds, so the lockstep
graph reproduces this trajectory (to rounding: messages carry float64 and mono8 exactly).

Given a ``timings`` dict, a step adds the seconds (time.perf_counter) each part of the period
took to its entry of TIMED: the plant (its sensors and its integration), the camera's
rendering, the line detector, the master, and the rest (the servos, the compass); without one
nothing is timed.

Besides the columns of omp_sim.trajectory.CSV_COLUMNS (the errors there are the true ones,
against the reference the master uses: omp_sim.trajectory.true_errors), the result has the
MEASURED_COLUMNS: what the master measured, whether the camera saw the line, and the
master's commands before the servos.
"""

from __future__ import annotations

from array import array
import sys
import time
from typing import Callable

import numpy as np
from omp_control.config import config_from_parameters, SimConfig
from omp_control.dynamics import rk4_hold_wheels
from omp_control.master import BacksteppingMaster
from omp_control.servo import ServoParams, WheelServo
from omp_perception.camera import CameraParams
from omp_perception.compass import CompassParams, heading
from omp_perception.line_detector import detector_rows, DetectorParams, LineDetector
from omp_perception.noise import COMPASS_STREAM, rng_for
from omp_sim.noise_ahead import noise_ahead, NoiseAhead
from omp_sim.plant import compiled_kernel, PlantSimulator
from omp_sim.sensors import check_encoding
from omp_sim.trajectory import (
    MEASURED_COLUMNS, periods, Progress, Trajectory, trajectory, true_errors)

ROW = 21  # numbers recorded per period: state (6), measured e_p (3), e_b (3), applied u (3), V2,
#           line found, commands (3), the master's arc length estimate
#: the parts of a period a step times, in a ``timings`` dict
TIMED = ('plant', 'render', 'detector', 'master', 'rest')


def graph_config(flat: dict) -> SimConfig:
    """
    Return the node graph's configuration, checked as its nodes check it, before any starts.

    The detector's rows (line_detector), the camera's encoding for its width (plant_sim).
    """
    cfg = config_from_parameters(flat)
    p = cfg.params
    detector_rows(p['line_detector.rows'], p['camera.height'], p['line_detector.curvature_rows'])
    check_encoding(p['camera.encoding'], p['camera.width'])
    return cfg


def marker(timings: dict | None) -> Callable[[str], None]:
    """
    Return mark(part): adds the seconds since the last mark (or since now) to timings[part].

    Without ``timings``, a mark that does nothing.
    """
    if timings is None:
        return _no_mark
    last = [time.perf_counter()]

    def mark(part: str) -> None:
        now = time.perf_counter()
        timings[part] = timings.get(part, 0.0) + now - last[0]
        last[0] = now

    return mark


def _no_mark(part: str) -> None:
    """Time nothing."""


class Components:
    """Every core object of the graph, one step of the lockstep order at a time."""

    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        # the plant's period compiled where numba runs already (a study's batches): its start
        # (the import, its target, the cache) costs more than one lap's interpreted plant
        kernel = compiled_kernel() if 'numba' in sys.modules else rk4_hold_wheels
        self.plant = PlantSimulator(cfg, kernel)
        # the line's curvature measured only for a master that reads it
        self.detector = LineDetector(
            DetectorParams.from_params(cfg.params), CameraParams.from_params(cfg.params),
            cfg.params['master.curvature_source'] != 'path')
        self.compass = CompassParams.from_params(cfg.params)
        self.servos = [WheelServo(ServoParams.from_params(cfg.params)) for _ in range(3)]
        self.master = BacksteppingMaster(cfg)

    def step(self, timings: dict | None = None, ahead: NoiseAhead | None = None):
        """
        One period; returns (frame, master output, detection, applied voltages).

        ``timings``: the seconds of each part (TIMED) added to it; ``ahead``: the noise drawn
        ahead (omp_sim.noise_ahead), else drawn here.
        """
        mark = marker(timings)
        drawn = None if ahead is None else ahead.take(self.plant.stamp)
        frame = self.plant.frame(mark, None if drawn is None else drawn.camera)
        speeds = tuple(
            s.measure(frame.stamp, a) for s, a in zip(self.servos, frame.encoder_angles))
        for servo in self.servos:
            servo.tick(frame.stamp)  # the watchdog, on each encoder reading as in the node
        mark('rest')
        if self.master.error_source == 'ground_truth':
            detection = None
            out = self.master.from_pose(self.plant.t, frame.pose, frame.twist)
        elif self.master.error_source == 'odometry':
            detection = None
            out = self.master.from_pose(self.plant.t, frame.odom_pose, frame.odom_twist)
        else:
            detection = self.detector.track(frame.image, frame.stamp)
            mark('detector')
            if drawn is None:
                theta_c = heading(
                    frame.field[0], frame.field[1], self.compass,
                    rng_for(self.cfg.params['run.seed'], COMPASS_STREAM, frame.stamp))
            else:
                theta_c = heading(frame.field[0], frame.field[1], self.compass, None,
                                  noise=drawn.compass)
            mark('rest')
            line = (detection.e1, detection.e2, detection.e3) if detection.found else None
            out = self.master.from_camera(line, theta_c, speeds, detection.kappa)
        mark('master')
        applied = tuple(s.apply(frame.stamp, c) for s, c in zip(self.servos, out.command))
        applied = tuple(0.0 if v is None else v for v in applied)
        mark('rest')
        self.plant.advance(applied)
        mark('plant')
        return frame, out, detection, applied


def simulate_components(cfg: SimConfig, progress: Progress | None = None,
                        comps: Components | None = None, timings: dict | None = None,
                        ahead: bool = False) -> Trajectory:
    """
    Run every component of the graph (``comps``, or new ones) from t = 0 to cfg.duration.

    ``timings``: each step's seconds of each part (TIMED) added to it. ``ahead``: the sensors'
    noise drawn ahead by a process of its own (omp_sim.noise_ahead), ended with the run; the
    same run. A command's (omp-sim's): a process forked while DDS threads run (rclpy's)
    inherits their locks without the threads.
    """
    ahead = noise_ahead(cfg) if ahead else None
    try:
        comps = Components(cfg) if comps is None else comps
        n = cfg.periods
        rows = array('d')
        nan3 = (np.nan, np.nan, np.nan)
        for _ in periods(n, progress):
            frame, out, detection, applied = comps.step(timings, ahead)
            step = out.step
            rows.extend(frame.pose + frame.twist + (step.e_p if step else nan3)
                        + (step.e_b if step else nan3) + applied)
            rows.append(step.V2 if step else np.nan)
            rows.append(1.0 if detection is None or detection.found else 0.0)
            rows.extend(out.command)
            rows.append(np.nan if detection is None else comps.master.along.s)
    finally:
        if ahead is not None:
            ahead.stop()
    R = np.frombuffer(rows, dtype=float).reshape(n, ROW)
    t = np.arange(n) * cfg.period
    pose = R[:, :3]
    x_r, err = true_errors(cfg, t, pose)
    measured = dict(zip(MEASURED_COLUMNS, [*R[:, 6:9].T, R[:, 16], *R[:, 17:20].T, R[:, 20]]))
    return trajectory(
        t=t, pose=pose, twist=R[:, 3:6], x_r=x_r, e_p=err, e_b=R[:, 9:12], u=R[:, 12:15],
        V2=R[:, 15], platform=cfg.plant_platform, measured=measured)
