"""
Node-graph benchmarks: lockstep real-time factor, realtime jitter and latency, detector, memory.

    tools/isolated .venv/bin/python bench/bench_graph.py [--lap S] [--realtime S] [--docs]

Prints a table (--docs: also into docs/benchmarks.md). Lockstep, one lap with the camera: the
components loop in one process (omp_sim.components), the graph composed in one process and
the graph of a process a node, each recording and with /markers, then without /markers
(run.markers_every 0) and without recording, their real-time factors and ratios to the
components loop; what each topic carries a period (messages and bytes, from the bag) and
what each process spends a period (its CPU from /proc, from the plant's start to the run's
end). Targets (2-core machine): lockstep real-time factor for one lap >= 30, the composed
graph 3x the graph of processes; realtime (--realtime S, 0: none): p99 of |master period -
75 ms| <= 2 ms, image stamp to wheel command p50 <= 3 ms; line detector <= 0.5 ms a frame.
Realtime figures (rate 1) use the send times DDS reports with each message (source_timestamp,
the system clock of the publishing process) as received by a probe in the launcher: when the
plant sent a camera frame and when the master sent the commands for it, not when the probe
got round to them.
"""

from __future__ import annotations

from collections import Counter
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_bag.reader import BagReader  # noqa: E402
from omp_cli.api.command import non_negative, Parser, positive  # noqa: E402
from omp_control.config import config_from_parameters, read_parameters  # noqa: E402
from omp_perception.camera import CameraParams  # noqa: E402
from omp_perception.line_detector import DetectorParams, LineDetector  # noqa: E402
from omp_perception.noise import seed_for  # noqa: E402
from omp_ros import qos, topics  # noqa: E402
from omp_ros.msgs import stamp_ns  # noqa: E402
from omp_ros.supervisor import GraphRun  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.sensors import CameraModel, Scene  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from table import print_table, what_table, write_results  # noqa: E402

FILES = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']


CLOCK_TICK = os.sysconf('SC_CLK_TCK')  # [1/s] the unit of /proc/<pid>/stat's times


def peak_rss_mb(run: GraphRun) -> float:
    """Sum over the graph's processes of their peak resident memory [MB]."""
    total = 0
    for proc in run.processes.values():
        with open(f'/proc/{proc.proc.pid}/status') as fh:
            total += next(int(line.split()[1]) for line in fh if line.startswith('VmHWM'))
    return total / 1024


def cpu_s(run: GraphRun) -> dict[str, float]:
    """Each process of the graph -> the CPU it has used so far (user + system) [s]."""
    out = {}
    for name, proc in run.processes.items():
        with open(f'/proc/{proc.proc.pid}/stat') as fh:
            fields = fh.read().rsplit(')', 1)[1].split()
        out[name] = (int(fields[11]) + int(fields[12])) / CLOCK_TICK  # utime, stime
    return out


def lockstep(lap: float, composed: bool, record: bool = True, markers: bool = True):
    """
    One lockstep lap with the camera: (wall s, CPU s a period by process, the bag's topics, MB).

    The bag's topics: topic -> (messages, bytes) a period (empty without recording); MB: the
    peak memory of the graph's processes.
    """
    overrides = {'simulation.duration': lap, 'run.mode': 'lockstep'}
    if not markers:
        overrides['run.markers_every'] = 0
    cfg = config_from_parameters({**read_parameters(FILES), **overrides})
    with tempfile.TemporaryDirectory(prefix='bench_graph_') as tmp:
        bag = Path(tmp) / 'bag' if record else None
        run = GraphRun(cfg, FILES, overrides, bag_folder=bag, composed=composed)
        try:
            run.start()
            cpu0 = cpu_s(run)
            t0 = time.monotonic()
            run.run_to_end(600.0)
            wall = time.monotonic() - t0
            cpu = {name: (used - cpu0[name]) / cfg.periods for name, used in cpu_s(run).items()}
            memory = peak_rss_mb(run)
        finally:
            codes = run.shutdown()
        assert all(c == 0 for c in codes.values()), codes
        counts, sizes = Counter(), Counter()
        for m in (BagReader(bag).messages() if record else ()):
            counts[m.topic] += 1
            sizes[m.topic] += len(m.data)
    topics_per_period = {t: (counts[t] / cfg.periods, sizes[t] / cfg.periods) for t in counts}
    return wall, cpu, topics_per_period, memory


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
        run.run_to_end(600.0)
    finally:
        codes = run.shutdown()
    assert all(c == 0 for c in codes.values()), codes
    return cfg, arrivals


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lap', type=positive, default=148.4, help='lockstep run [s of sim time]')
    parser.add_argument('--realtime', type=non_negative, default=30.0,
                        help='realtime run [s] (0: none)')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    rows = []

    rows += lockstep_rows(args.lap)
    if args.realtime > 0:
        rows += realtime_rows(args.realtime)
    print_table(f'omp_backstepping graph benchmark -- {os.cpu_count()} cores', rows)
    if args.docs:
        write_results('benchmarks.md', 'bench/bench_graph.py', what_table(rows))


def lockstep_rows(lap: float) -> list[tuple[str, str, str]]:
    """Return the lockstep lap's rows: each form's real-time factor, its topics and CPU."""
    cfg = config_from_parameters(
        {**read_parameters(FILES), 'simulation.duration': lap, 'run.mode': 'lockstep'})
    t0 = time.monotonic()
    simulate_components(cfg)
    loop = time.monotonic() - t0
    rows = [(f'lockstep, one lap ({lap:g} s), camera: the components loop, one process',
             f'{loop:.2f} s = {lap / loop:.1f}x', '')]
    forms = {'the graph of a process a node': False, 'the graph composed in one process': True}
    variants = {'': {}, ', without /markers': {'markers': False},
                ', without recording': {'record': False}}
    walls, cpus, carried = {}, {}, {}
    for name, composed in forms.items():
        for variant, options in variants.items():
            wall, cpu, per_topic, memory = lockstep(lap, composed, **options)
            walls[name, variant], cpus[name, variant] = wall, cpu
            carried = carried or per_topic
            rows.append((f'  {name}{variant}', f'{wall:.2f} s = {lap / wall:.1f}x = '
                         f'{loop / wall:.2f}x the loop', '>= 30x' if not variant else ''))
            if not variant:
                rows.append((f'  peak memory of {name} (sum of VmHWM)', f'{memory:.0f} MB', ''))
    apart, together = forms
    for variant in variants:
        rows.append((f'  composed over a process a node{variant}',
                     f'{walls[apart, variant] / walls[together, variant]:.2f}x', '>= 3x'))
    every = ' / '.join(v.strip(', ') or 'all' for v in variants)
    for name in forms:
        for process in cpus[name, '']:
            used = ' / '.join(f'{cpus[name, v].get(process, 0.0) * 1e3:.2f}' for v in variants)
            rows.append((f'CPU a period of {process} ({every})', f'{used} ms', ''))
        total = ' / '.join(f'{sum(cpus[name, v].values()) * 1e3:.2f}' for v in variants)
        rows.append((f'CPU a period of {name}, all processes', f'{total} ms', ''))
    total = sum(b for _, b in carried.values())
    for topic, (count, size) in sorted(carried.items(), key=lambda item: -item[1][1]):
        rows.append((f'a period on {topic} (as recorded)',
                     f'{count:.2f} msgs, {size:.0f} B = {size / total:.1%}', ''))
    return rows


def realtime_rows(duration: float) -> list[tuple[str, str, str]]:
    """Return the realtime run's rows: the master's period, the latency, the detector."""
    rows = []
    cfg, arr = graph(
        {'simulation.duration': duration, 'run.mode': 'realtime', 'run.rate': 1.0}, probe=True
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
    return rows


if __name__ == '__main__':
    main()
