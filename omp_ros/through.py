"""
Re-running a node against a recorded bag: ``omp-replay BAG --through NODE``.

A fresh instance of NODE (line_detector, compass, backstepping_master, or wheel_servo for
the three servos) runs as its own process on a private domain with the run's parameters
(the run folder's params.yaml, or --config files) and any ``--set name:=value`` changes.
Its recorded inputs are fed period by period in recorded order: the inputs stamped for a
period, then a wait for the node's answer stamped for it (sent again after a timeout;
every node answers a repeat as before). Its outputs are recorded and compared with the
bag's, matched by topic and stamp: per topic, the counts and the largest and RMS
difference over every number of the message. Unchanged code on a lockstep bag reproduces
the recorded outputs exactly; a changed parameter shows as a difference.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np
from omp_bag.reader import BagMessage, BagReader
from omp_control.config import write_parameters
from omp_ros import topics
from omp_ros.msgs import decode, message_class, stamp_ns
from omp_ros.private import PrivateNode
from omp_ros.processes import executable, ManagedProcess, node_env, reserve_domain_id
from omp_ros.replay import qos_of


@dataclass(frozen=True)
class Wiring:
    """What a node takes and gives; ``answers`` are the outputs it sends for every input period."""

    processes: tuple[tuple[str, tuple[str, ...]], ...]  # (executable, extra ros args) per process
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    answers: tuple[str, ...]


def wiring(node: str, params: dict) -> Wiring:
    """Return what ``node`` takes and gives under its parameters ``params``."""
    if node == 'line_detector':
        return Wiring(
            (('line_detector', ()),), (topics.image_input(params['line_detector.transport']),),
            (topics.LINE, topics.LINE_CURVATURE, topics.LINE_POINTS), (topics.LINE,))
    if node == 'compass':
        inputs = topics.compass_inputs(
            params['compass.source'], params['compass.tilt_compensation'])
        return Wiring((('compass', ()),), inputs, (topics.HEADING,), (topics.HEADING,))
    if node == 'backstepping_master':
        curvature = (topics.LINE_CURVATURE,) if params['master.curvature_source'] != 'path' else ()
        inputs = ((topics.LINE, *curvature, topics.HEADING,
                   *(topics.wheel_speed(i) for i in (1, 2, 3)))
                  if params['master.error_source'] == 'camera'
                  else (topics.pose_input(params['master.error_source']),))
        return Wiring(
            (('backstepping_master', ()),), inputs,
            (topics.COMMANDS, topics.E_P, topics.E_B, topics.LYAPUNOV), (topics.COMMANDS,))
    if node == 'wheel_servo':
        servos = tuple(
            ('wheel_servo', ('-p', f'wheel:={i}', '-r', f'__node:=wheel_servo_{i}'))
            for i in (1, 2, 3)
        )
        outs = tuple(
            t for i in (1, 2, 3) for t in (topics.wheel_speed(i), topics.wheel_voltage(i)))
        return Wiring(servos, (topics.ENCODERS, topics.COMMANDS), outs, outs)
    raise ValueError(
        f'--through: no node {node!r} (line_detector, compass, backstepping_master, wheel_servo)')


def numbers(msg) -> np.ndarray:
    """Every number of a graph message, flattened (the fields the nodes compute)."""
    name = type(msg).__name__
    if name == 'Vector3Stamped':
        return np.array([msg.vector.x, msg.vector.y, msg.vector.z])
    if name == 'JointState':
        return np.array([*msg.position, *msg.velocity, *msg.effort], dtype=float)
    if name == 'Imu':
        o = msg.orientation
        return np.array([o.x, o.y, o.z, o.w, *msg.orientation_covariance])
    if name == 'PolygonStamped':
        return np.array([c for p in msg.polygon.points for c in (p.x, p.y, p.z)], dtype=float)
    raise ValueError(f'no comparison for {name}')


def difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest absolute difference; equal infinities are equal, a length mismatch is inf."""
    if a.shape != b.shape:
        return math.inf
    both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    d = np.abs(np.where(both_inf, 0.0, a - b))
    return float(np.nanmax(d)) if d.size else 0.0


@dataclass
class TopicDiff:
    recorded: int = 0
    produced: int = 0
    matched: int = 0
    max_diff: float = 0.0
    sq_sum: float = 0.0

    @property
    def rms(self) -> float:
        return math.sqrt(self.sq_sum / self.matched) if self.matched else 0.0


def run_through(reader: BagReader, node: str, params: dict, overrides: dict, work: Path,
                answer_timeout: float = 1.0, tries: int = 10) -> dict[str, TopicDiff]:
    """
    Re-run ``node`` on the bag of ``reader``; per output topic, its outputs against the bag's.

    ``params`` the run's, ``overrides`` the changes; the node's parameters file and logs go in
    ``work``. An input period's inputs are sent up to ``tries`` times, ``answer_timeout`` [s]
    apart, until the node has answered them.
    """
    channels = reader.channels()
    wire = wiring(node, {**params, **overrides})
    missing = [t for t in wire.inputs if t not in channels]
    if missing:
        raise ValueError(f'--through {node}: the bag has no {missing[0]}')
    domain, lock = reserve_domain_id()
    procs = _spawn(wire, {**params, **overrides}, work, domain)
    ros = PrivateNode('omp_through', domain)
    try:
        pubs, produced = _connect(ros.node, wire, channels)
        spin = _spinner(ros, procs)
        if not spin(lambda: (
                all(p.get_subscription_count() >= len(procs) for p in pubs.values())
                and all(ros.node.count_publishers(t) >= 1 for t in wire.answers)), 60.0):
            raise RuntimeError(f'--through {node}: the node did not come up')
        fed = _feed(reader, wire, pubs, produced, spin, answer_timeout, tries)
    finally:
        _teardown(procs, ros, lock)
    return compare(reader, wire.outputs, produced, fed)


def _spawn(wire: Wiring, params: dict, work: Path, domain: int) -> list[ManagedProcess]:
    """Start the node's processes on ``domain`` with ``params`` (work/params.yaml)."""
    # sim time, with no /clock: the node's clock stays unset, as the recorded stamps need
    write_parameters(work / 'params.yaml',
                     {**params, 'run.mode': 'lockstep', 'use_sim_time': True})
    return [
        ManagedProcess(
            f'{exe}{i}',
            [executable(exe), '--ros-args', '--params-file', str(work / 'params.yaml'), *extra],
            node_env(domain), work / f'{exe}{i}.log')
        for i, (exe, extra) in enumerate(wire.processes)
    ]


def _connect(probe, wire: Wiring, channels: dict) -> tuple[dict, dict[str, dict[int, object]]]:
    """Return the publishers of the node's inputs and, per output topic, what it sends by stamp."""
    produced: dict[str, dict[int, object]] = {t: {} for t in wire.outputs}
    pubs = {t: probe.create_publisher(message_class(channels[t][0]), t, qos_of(channels[t][1]))
            for t in wire.inputs}
    for t in wire.outputs:
        type_name = channels[t][0] if t in channels else 'sensor_msgs/msg/JointState'
        probe.create_subscription(
            message_class(type_name), t,
            lambda m, t=t: produced[t].setdefault(stamp_ns(m.header.stamp), m),
            qos_of(channels.get(t, (None, []))[1]))
    return pubs, produced


def _spinner(ros: PrivateNode, procs: list[ManagedProcess]):
    """Return spin(done, timeout) -> done(): ``ros`` spun, RuntimeError if a process exits."""
    def alive() -> None:
        for p in procs:
            if p.returncode is not None:
                raise RuntimeError(f'{p.name} exited with {p.returncode}:\n{p.output()[-1500:]}')

    return lambda done, timeout: ros.spin_until(done, timeout, 0.01, alive)


def _feed(reader: BagReader, wire: Wiring, pubs: dict, produced: dict, spin,
          answer_timeout: float, tries: int) -> set[int]:
    """Send the recorded inputs period by period, each until answered; the stamps fed [ns]."""
    periods: dict[int, list[BagMessage]] = {}
    for m in reader.messages(wire.inputs):
        periods.setdefault(stamp_ns(decode(m).header.stamp), []).append(m)
    for stamp, inputs in sorted(periods.items()):
        expected = [t for t in wire.answers if _answers(t, inputs)]
        for _ in range(tries):
            for m in inputs:
                pubs[m.topic].publish(m.data)
            if spin(lambda: all(stamp in produced[t] for t in expected), answer_timeout):
                break
    spin(lambda: False, 0.3)  # the last optional outputs
    return set(periods)


def _teardown(procs: list[ManagedProcess], ros: PrivateNode, lock) -> None:
    """Stop the node's processes, close the private node, free the domain."""
    for p in procs:
        p.stop()
    ros.close()
    lock.close()


def _answers(topic: str, inputs: list[BagMessage]) -> bool:
    """
    Return whether ``topic`` answers this period's inputs.

    A servo answers commands with voltages and encoders with speeds.
    """
    given = {m.topic for m in inputs}
    if topic.endswith('/voltage'):
        return topics.COMMANDS in given
    if topic.endswith('/speed'):
        return topics.ENCODERS in given
    return True


def compare(
    reader: BagReader, outputs, produced: dict[str, dict[int, object]], fed: set[int]
) -> dict[str, TopicDiff]:
    """
    Compare recorded against produced outputs, for the periods whose inputs were fed.

    A servo's last 0 V on shutdown, for one, answers no recorded input.
    """
    diffs = {t: TopicDiff(produced=len(produced[t])) for t in outputs}
    recorded = {t: {} for t in outputs}
    for m in reader.messages(outputs):
        msg = decode(m)
        if stamp_ns(msg.header.stamp) in fed:
            recorded[m.topic].setdefault(stamp_ns(msg.header.stamp), msg)
    for t in outputs:
        d = diffs[t]
        d.recorded = len(recorded[t])
        for stamp, msg in recorded[t].items():
            new = produced[t].get(stamp)
            if new is None:
                continue
            delta = difference(numbers(msg), numbers(new))
            d.matched += 1
            d.max_diff = max(d.max_diff, delta)
            d.sq_sum += delta * delta
    return diffs


def format_diffs(node: str, diffs: dict[str, TopicDiff]) -> str:
    lines = [
        f'--through {node}: outputs against the recorded ones (matched by stamp)',
        f'{"topic":24} {"recorded":>9} {"produced":>9} {"matched":>8} '
        f'{"max diff":>12} {"rms diff":>12}'
    ]
    for t, d in diffs.items():
        lines.append(
            f'{t:24} {d.recorded:9d} {d.produced:9d} {d.matched:8d} '
            f'{d.max_diff:12.3g} {d.rms:12.3g}'
        )
    same = all(d.max_diff == 0 and d.matched == d.recorded for d in diffs.values())
    lines.append('identical to the recording' if same else 'DIFFERS from the recording')
    return '\n'.join(lines)
