"""
Node-graph benchmarks: lockstep real-time factor, realtime jitter and latency, detector, memory.

    tools/isolated .venv/bin/python bench/bench_graph.py [--lap S] [--realtime S] [--docs]

Prints a table (--docs: also into docs/benchmarks.md). Targets (2-core machine): lockstep
real-time factor for one lap
>= 30; realtime: p99 of |master period - 75 ms| <= 2 ms, image stamp to wheel command
p50 <= 3 ms; line detector <= 0.5 ms a frame. Realtime figures (rate 1) use the send times
DDS reports with each message (source_timestamp, the system clock of the publishing
process) as received by a probe in the launcher: when the plant sent a camera frame and
when the master sent the commands for it, not when the probe got round to them.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import statistics
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_control.config import config_from_parameters, read_parameters  # noqa: E402
from omp_perception.camera import CameraParams  # noqa: E402
from omp_perception.line_detector import DetectorParams, LineDetector  # noqa: E402
from omp_perception.noise import seed_for  # noqa: E402
from omp_ros import qos, topics  # noqa: E402
from omp_ros.msgs import stamp_ns  # noqa: E402
from omp_ros.supervisor import GraphRun  # noqa: E402
from omp_sim.sensors import CameraModel, Scene  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from table import print_table, what_table, write_results  # noqa: E402

FILES = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']


def peak_rss_mb(run: GraphRun) -> float:
    """Sum over the graph's processes of their peak resident memory [MB]."""
    total = 0
    for proc in run.processes.values():
        with open(f'/proc/{proc.proc.pid}/status') as fh:
            total += next(int(line.split()[1]) for line in fh if line.startswith('VmHWM'))
    return total / 1024


def graph(overrides: dict, probe: bool):
    cfg = config_from_parameters({**read_parameters(FILES), **overrides})
    run = GraphRun(cfg, FILES, overrides)
    arrivals = {'image': {}, 'command': []}
    if probe:  # send times of camera frames and commands, by their stamps
        run.node.create_subscription(
            Image,
            topics.IMAGE,
            lambda m, info: arrivals['image'].setdefault(
                stamp_ns(m.header.stamp), info['source_timestamp'] * 1e-9),
            qos.SENSOR,
        )
        run.node.create_subscription(
            JointState,
            topics.COMMANDS,
            lambda m, info: arrivals['command'].append(
                (stamp_ns(m.header.stamp), info['source_timestamp'] * 1e-9)),
            qos.RELIABLE,
        )
    try:
        run.start()
        t0 = time.monotonic()
        run.run_to_end(600.0)
        wall = time.monotonic() - t0
        memory = peak_rss_mb(run)
    finally:
        codes = run.shutdown()
    assert all(c == 0 for c in codes.values()), codes
    return cfg, wall, memory, arrivals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lap', type=float, default=148.4, help='lockstep run [s of sim time]')
    parser.add_argument('--realtime', type=float, default=30.0, help='realtime run [s]')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    rows = []

    cfg, wall, memory, _ = graph(
        {'simulation.duration': args.lap, 'run.mode': 'lockstep'}, probe=False)
    rows.append(
        (
            f'lockstep, one lap ({args.lap:g} s), camera, 8 processes',
            f'{wall:.2f} s = {args.lap / wall:.1f}x', '>= 30x')
    )
    rows.append(('peak memory of the graph (sum of VmHWM)', f'{memory:.0f} MB', ''))

    cfg, wall, _, arr = graph(
        {'simulation.duration': args.realtime, 'run.mode': 'realtime', 'run.rate': 1.0}, probe=True
    )
    commands = {}
    for stamp, t in arr['command']:
        commands.setdefault(stamp, t)
    stamps = sorted(s for s in commands if s in arr['image'])
    times = np.array([commands[s] for s in sorted(commands)])
    jitter = np.abs(np.diff(times) - cfg.period) * 1e3
    latency = np.array([commands[s] - arr['image'][s] for s in stamps]) * 1e3
    rows.append(
        (
            'realtime: |master period - 75 ms|, p99', f'{np.percentile(jitter, 99):.2f} ms',
            '<= 2 ms')
    )
    rows.append(
        ('realtime: |master period - 75 ms|, p50', f'{np.percentile(jitter, 50):.2f} ms', ''))
    rows.append(
        (
            'realtime: image to wheel command, p50', f'{np.percentile(latency, 50):.2f} ms',
            '<= 3 ms')
    )
    rows.append(
        ('realtime: image to wheel command, p99', f'{np.percentile(latency, 99):.2f} ms', ''))

    p = cfg.params
    cam = CameraParams.from_params(p)
    det = LineDetector(DetectorParams.from_params(p), cam)
    scene = Scene.from_params(p)
    image = CameraModel(cam, cfg.path, scene).render((0.3, 0.0, np.pi / 2), seed_for(1, 1, 1))
    per = []
    for _ in range(50):
        t0 = time.perf_counter()
        for _ in range(100):
            det.detect(image)
        per.append((time.perf_counter() - t0) / 100 * 1e3)
    rows.append(
        ('line detector, per 235x121 frame', f'{statistics.median(per):.3f} ms', '<= 0.5 ms'))

    image_times = np.array([arr['image'][s] for s in sorted(arr['image'])])
    image_jitter = np.abs(np.diff(image_times) - cfg.period) * 1e3
    rows.append(
        (
            'realtime: |camera frame period - 75 ms|, p99',
            f'{np.percentile(image_jitter, 99):.2f} ms', '')
    )
    print_table(f'omp_backstepping graph benchmark -- {os.cpu_count()} cores', rows)
    if args.docs:
        write_results('benchmarks.md', 'bench/bench_graph.py', what_table(rows))


if __name__ == '__main__':
    main()
