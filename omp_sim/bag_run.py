"""A recorded run as trajectory columns: what omp-launch summarises and plots.

From a bag of the graph: the ground truth (/ground_truth/odom) gives t, the pose and the
twist; the errors are computed from it against the reference the master used (the moving
reference for ground_truth, the path's nearest point for camera); the wheel speeds follow
by eq 4; voltages, e_b and V2 are what the servos and the master published for each period
(NaN where a message is missing), e_x_meas.. what the master measured and cmd1.. what it
commanded (/wheel_commands: effort [V], or velocity [rad/s] in velocity mode).
"""

from __future__ import annotations

import math

import numpy as np

from omp_bag.reader import BagReader
from omp_control.config import SimConfig
from omp_control.model import wheel_speeds, wrap_angle
from omp_control.paths import ReferenceGenerator
from omp_ros import topics
from omp_ros.msgs import quaternion_to_yaw, stamp_ns
from omp_sim.components import path_following_errors
from omp_sim.simulator import CSV_COLUMNS, SimResult


def run_from_bag(bag, cfg: SimConfig) -> SimResult:
    reader = BagReader(bag)
    voltage_topics = {topics.wheel_voltage(i): i - 1 for i in (1, 2, 3)}
    wanted = [topics.ODOM, topics.E_P, topics.E_B, topics.LYAPUNOV, topics.COMMANDS, *voltage_topics]
    command_field = "effort" if cfg.params["servo.mode"] == "voltage" else "velocity"
    odom, per_stamp = {}, {}
    for m in reader.messages(wanted):
        msg = m.decode()
        stamp = stamp_ns(msg.header.stamp)
        if m.topic == topics.ODOM:
            p, q, tw = msg.pose.pose, msg.pose.pose.orientation, msg.twist.twist
            theta = quaternion_to_yaw(q.x, q.y, q.z, q.w)
            c, s = math.cos(theta), math.sin(theta)
            vx, vy = tw.linear.x, tw.linear.y
            odom[stamp] = (p.position.x, p.position.y, theta, c * vx - s * vy, s * vx + c * vy, tw.angular.z)
        else:
            row = per_stamp.setdefault(stamp, {})
            if m.topic in voltage_topics:
                row[f"u{voltage_topics[m.topic] + 1}"] = msg.effort[0]
            elif m.topic == topics.COMMANDS:
                row[m.topic] = tuple(getattr(msg, command_field))
            else:
                row[m.topic] = (msg.vector.x, msg.vector.y, msg.vector.z)
    if not odom:
        raise ValueError(f"{bag}: no {topics.ODOM} messages")
    stamps = np.array(sorted(odom))
    t = (stamps - round(cfg.params["run.clock_start"] * 1e9)) * 1e-9
    X = np.array([odom[s] for s in stamps])
    theta = np.unwrap(X[:, 2])
    pose = np.column_stack([X[:, :2], theta])
    if cfg.params["master.error_source"] == "ground_truth":
        x_r = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t).x_r
        err = pose - x_r
        err[:, 2] = wrap_angle(err[:, 2])
    else:
        x_r, err = path_following_errors(cfg.path, pose)
    w = wheel_speeds(X[:, 3:], theta, cfg.plant_platform)
    nan3 = (math.nan,) * 3

    def series(key, default=math.nan):
        return np.array([per_stamp.get(s, {}).get(key, default) for s in stamps], dtype=float)

    e_b = np.array([per_stamp.get(s, {}).get(topics.E_B, nan3) for s in stamps])
    V = np.array([per_stamp.get(s, {}).get(topics.LYAPUNOV, nan3) for s in stamps])
    e_meas = np.array([per_stamp.get(s, {}).get(topics.E_P, nan3) for s in stamps])
    cmd = np.array([per_stamp.get(s, {}).get(topics.COMMANDS, nan3) for s in stamps])
    cols = [t, *pose.T, *x_r.T, *err.T, *e_b.T, *w.T, series("u1"), series("u2"), series("u3"), V[:, 1]]
    columns = dict(zip(CSV_COLUMNS, cols))
    columns.update(e_x_meas=e_meas[:, 0], e_y_meas=e_meas[:, 1], e_theta_meas=e_meas[:, 2],
                   cmd1=cmd[:, 0], cmd2=cmd[:, 1], cmd3=cmd[:, 2])
    return SimResult(columns=columns, platform=cfg.plant_platform)
