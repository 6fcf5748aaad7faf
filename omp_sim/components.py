"""The node graph's components composed in one process, in the graph's lockstep order.

Period k: the plant's sensor frame; each servo's encoder speed; the camera line detector and
the compass; the master's commands; each servo's applied voltage; the plant advances one
period. These are the same core objects the nodes wrap, with the same seeds, so the lockstep
graph reproduces this trajectory (to rounding: messages carry float64 and mono8 exactly).

Besides the columns of omp_sim.simulator.CSV_COLUMNS (the errors there are the true ones,
against the reference the master uses: the moving reference for ground_truth, the path's
nearest point for camera), the result has what the master measured: e_x_meas, e_y_meas,
e_theta_meas, a ``line_found`` column, and the master's commands cmd1, cmd2, cmd3 (before
the servos: [V], or [rad/s] in velocity mode).
"""

from __future__ import annotations

from array import array
from typing import Callable

import numpy as np

from omp_control.config import SimConfig
from omp_control.master import BacksteppingMaster
from omp_control.model import wheel_speeds, wrap_angle
from omp_control.paths import Path, ReferenceGenerator
from omp_control.servo import ServoParams, WheelServo
from omp_perception.camera import CameraParams
from omp_perception.compass import CompassParams, heading
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_sim.plant_sim import PlantSimulator
from omp_sim.sensors import COMPASS_STREAM, rng_for
from omp_sim.simulator import CSV_COLUMNS, SimResult

MEASURED_COLUMNS = ("e_x_meas", "e_y_meas", "e_theta_meas", "line_found", "cmd1", "cmd2", "cmd3")


class Components:
    """Every core object of the graph, one step of the lockstep order at a time."""

    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        self.plant = PlantSimulator(cfg)
        self.detector = LineDetector(DetectorParams.from_params(cfg.params), CameraParams.from_params(cfg.params))
        self.compass = CompassParams.from_params(cfg.params)
        self.servos = [WheelServo(ServoParams.from_params(cfg.params)) for _ in range(3)]
        self.master = BacksteppingMaster(cfg)

    def step(self):
        """One period; returns (frame, master output, detection, applied voltages)."""
        frame = self.plant.frame()
        speeds = tuple(s.measure(frame.stamp, a) for s, a in zip(self.servos, frame.encoder_angles))
        for servo in self.servos:
            servo.tick(frame.stamp)  # the watchdog, on each encoder reading as in the node
        if self.master.error_source == "ground_truth":
            detection = None
            out = self.master.from_ground_truth(self.plant.t, frame.pose, frame.twist)
        else:
            detection = self.detector.track(frame.image, frame.stamp)
            theta_c = heading(frame.field[0], frame.field[1], self.compass,
                              rng_for(self.cfg.params["run.seed"], COMPASS_STREAM, frame.stamp))
            line = (detection.e1, detection.e2, detection.e3) if detection.found else None
            out = self.master.from_camera(line, theta_c, speeds)
        applied = tuple(s.apply(frame.stamp, c) for s, c in zip(self.servos, out.command))
        applied = tuple(0.0 if v is None else v for v in applied)
        self.plant.advance(applied)
        return frame, out, detection, applied


def path_following_errors(path: Path, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest path point (x_r, y_r, theta_r) and error (pose - it, heading wrapped) per row."""
    s = np.array([path.closest(x, y) for x, y in pose[:, :2]])
    g = path.sample(s)
    ref = np.stack([g.x, g.y, np.unwrap(g.heading)], axis=1)
    err = pose - ref
    err[:, 2] = wrap_angle(err[:, 2])
    return ref, err


def simulate_components(cfg: SimConfig, progress: Callable[[float], None] | None = None) -> SimResult:
    """Run every component of the graph in one process from t = 0 to cfg.duration."""
    comps = Components(cfg)
    n_steps = int(np.floor(cfg.duration / cfg.period + 1e-9)) + 1
    rows = array("d")  # state (6), measured e_p (3), e_b (3), applied u (3), V2, line found, commands (3)
    nan3 = (np.nan, np.nan, np.nan)
    report_every = max(1, n_steps // 100)
    for k in range(n_steps):
        frame, out, detection, applied = comps.step()
        step = out.step
        rows.extend(frame.pose + frame.twist + (step.e_p if step else nan3) + (step.e_b if step else nan3) + applied)
        rows.append(step.V2 if step else np.nan)
        rows.append(1.0 if detection is None or detection.found else 0.0)
        rows.extend(out.command)
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
    if progress is not None:
        progress(1.0)

    R = np.frombuffer(rows, dtype=float).reshape(n_steps, 20)
    t = np.arange(n_steps) * cfg.period
    pose = R[:, :3]
    if comps.master.error_source == "ground_truth":
        x_r = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t).x_r
        err = pose - x_r
        err[:, 2] = wrap_angle(err[:, 2])
    else:
        x_r, err = path_following_errors(cfg.path, pose)
    w = wheel_speeds(R[:, 3:6], R[:, 2], cfg.plant_platform)
    cols = [t, *pose.T, *x_r.T, *err.T, *R[:, 9:12].T, *w.T, *R[:, 12:15].T, R[:, 15]]
    columns = dict(zip(CSV_COLUMNS, cols))
    columns.update(zip(MEASURED_COLUMNS, [*R[:, 6:9].T, R[:, 16], *R[:, 17:20].T]))
    return SimResult(columns=columns, platform=cfg.plant_platform)
