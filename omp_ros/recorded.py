"""
A recorded run as a trajectory: what omp-launch summarises and omp-plot draws.

From a bag of the graph: the ground truth (/ground_truth/odom) from t = 0 to the run's
duration gives t, the pose and the twist; the errors are computed from it against the
reference the master used (omp_sim.trajectory.true_errors): the configured path's, then each
path it took from /plan, blended in from the time it took it (``followed_paths``; the column
``path_index`` says which path each row follows); the wheel speeds follow by eq 4;
voltages, e_b and V2 are what the servos and the master published for each period (NaN where a
message is missing), e_x_meas.. what the master measured and cmd1.. what it commanded
(/wheel_commands: effort [V], or velocity [rad/s] in velocity mode).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from omp_bag.reader import BagMessage, BagReader
from omp_control.config import SimConfig
from omp_control.errors import BadMessage
from omp_control.paths import ReferenceGenerator, ReferencePath
from omp_control.plan import BlendedReference, plan_path
from omp_ros import topics
from omp_ros.msgs import decode, decode_fields, odometry_state, stamp_ns
from omp_sim.trajectory import Trajectory, trajectory, true_errors

NAN3 = (math.nan,) * 3


def followed_paths(messages: Iterable[BagMessage],
                   cfg: SimConfig) -> list[tuple[float, ReferencePath]]:
    """
    Return each path the master took from /plan, with the time it took it [s of the run].

    ``messages``: a bag's /plan and /diagnostics messages, in log-time order. The master
    answers each /plan message on /diagnostics (topics.PLAN_STATUS), stamped when it took or
    refused it: the i-th answer is the i-th message's, and the path it took is the one
    plan_path makes of that message, as the master made it. Without a /plan message nothing
    is decoded of /diagnostics.
    """
    plans, statuses = [], []
    for m in messages:
        if m.topic == topics.PLAN:
            plans.append(decode(m))
        else:
            statuses.append(m)
    answers = []
    for m in statuses if plans else ():
        msg = decode(m)
        for status in msg.status:
            if status.name == topics.PLAN_STATUS:
                answers.append((stamp_ns(msg.header.stamp), status.level == DiagnosticStatus.OK))
    start = round(cfg.params['run.clock_start'] * 1e9)  # [ns]
    taken = []
    for plan, (stamp, ok) in zip(plans, answers):
        if ok:
            points = [(p.pose.position.x, p.pose.position.y) for p in plan.poses]
            path = plan_path(points, plan.header.frame_id, topics.ODOM_FRAME,
                             cfg.params['master.plan_crossings'])
            taken.append((max(stamp - start, 0) * 1e-9, path))
    return taken


def trajectory_from_bag(bag: BagReader | str | Path, cfg: SimConfig) -> Trajectory:
    """Return the trajectory of a bag of a graph run with ``cfg``: a row per /ground_truth/odom."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    voltage_topics = {topics.wheel_voltage(i): f'u{i}' for i in (1, 2, 3)}
    wanted = [topics.ODOM, topics.E_P, topics.E_B, topics.LYAPUNOV, topics.COMMANDS,
              topics.ARC_LENGTH, topics.LINE, *voltage_topics]
    plan_topics = (topics.PLAN, topics.DIAGNOSTICS)  # the paths the master took
    command_field = 'effort' if cfg.params['servo.mode'] == 'voltage' else 'velocity'
    odom, per_stamp, planned = {}, {}, []
    for m in reader.messages([*wanted, *plan_topics]):  # the bag read once
        if m.topic in plan_topics:
            planned.append(m)
            continue
        msg = decode_fields(m)
        stamp = stamp_ns(msg.header.stamp)
        if m.topic == topics.ODOM:
            try:
                odom[stamp] = odometry_state(msg)
            except BadMessage:
                continue  # not a state: no row
        else:
            row = per_stamp.setdefault(stamp, {})
            if m.topic in voltage_topics:
                row[voltage_topics[m.topic]] = msg.effort[0]
            elif m.topic == topics.COMMANDS:
                row[m.topic] = tuple(getattr(msg, command_field))
            else:
                row[m.topic] = (msg.vector.x, msg.vector.y, msg.vector.z)
    start = round(cfg.params['run.clock_start'] * 1e9)  # [ns]
    # the plant's last frame lies past the duration, and whether the recorder has it when the
    # run stops is a race: the run is its periods from t = 0 to the duration, as offline
    end = start + round(cfg.duration * 1e9)
    stamps = sorted(s for s in odom if s <= end)
    if not stamps:
        raise ValueError(f'{reader.path}: no {topics.ODOM} messages')
    t = (np.array(stamps) - start) * 1e-9
    pose = np.array([odom[s][0] for s in stamps])
    pose[:, 2] = np.unwrap(pose[:, 2])
    twist = np.array([odom[s][1] for s in stamps])
    taken = followed_paths(planned, cfg)
    reference = None
    if taken:
        reference = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0)
        for t0, path in taken:
            reference = BlendedReference(reference, path, t0, cfg.params['master.plan_blend'])
    x_r, err = true_errors(cfg, t, pose, reference)

    def series(key, default=NAN3):
        return np.array([per_stamp.get(s, {}).get(key, default) for s in stamps], dtype=float)

    u = np.column_stack([series(f'u{i}', math.nan) for i in (1, 2, 3)])
    e_meas, cmd = series(topics.E_P), series(topics.COMMANDS)
    measured = {'e_x_meas': e_meas[:, 0], 'e_y_meas': e_meas[:, 1], 'e_theta_meas': e_meas[:, 2],
                'cmd1': cmd[:, 0], 'cmd2': cmd[:, 1], 'cmd3': cmd[:, 2],
                's_est': series(topics.ARC_LENGTH)[:, 0]}
    if taken:
        measured['path_index'] = np.searchsorted([t0 for t0, _ in taken], t, 'right') * 1.0
    if cfg.params['master.error_source'] == 'camera':  # all +inf: the frame had no line
        measured['line_found'] = np.isfinite(series(topics.LINE, (math.inf,) * 3)[:, 0]) * 1.0
    return trajectory(
        t=t, pose=pose, twist=twist, x_r=x_r, e_p=err, e_b=series(topics.E_B), u=u,
        V2=series(topics.LYAPUNOV)[:, 1], platform=cfg.plant_platform, measured=measured)
