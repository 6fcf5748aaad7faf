r"""
``omp-launch``: the whole node graph, each node its own process (or all in one), for one run.

    omp-launch --config config/paper_circle.yaml --config config/paper_experiment.yaml \
        [--duration S] [--mode lockstep|realtime] [--rate X] [--record DIR | --no-record]
        [--seed N] [--compression none|lz4|zstd] [--split-size B] [--split-duration S]
        [--composed] [--timeline] [--realtime-priority N] [--cpus LIST]
        [--nodes NAME,... --domain N [--discovery subnet] [--peers ADDR;ADDR]
        [--recorded-elsewhere]]

Starts every node with a private ROS_DOMAIN_ID and discovery on localhost, waits until the
graph is connected, runs for the duration (--composed: every node in one process, each its
own ROS node), stops the nodes in order (SIGINT, then SIGTERM
and SIGKILL after a grace time), finalises the bag, writes DIR/summary.json (the keys of
omp-sim, from the recorded ground truth), DIR/trajectory.csv and the figures, and prints a
summary beside the paper's figures. Exit status: 0; 2 for a bad configuration; 1 if a node
failed, or the graph was not up within run.connect_timeout, or /clock stood still for
run.clock_timeout (both of wall time; one line names the nodes missing, those of another
machine gone from the graph since when; the folder then holds params.yaml, the logs and a
summary.json saying why, no trajectory), or a node published nothing for more than
run.silent_periods periods (named on stderr), or the platform had to stop and never drove
again, or the recorder stopped before the end (a disk below bag.min_free: the graph runs on to
the end, the bag holds the run up to the stop; the run folder is written all the same). Each
outage (no /clock for a while: the link to the platform down) is a line on stderr and an
entry of the summary's ``outages``; the silences it makes fail the run. The master and each
servo count the periods that got no command in time (late or never: the summary's
``periods``, a line on stderr when some did);
130 if interrupted (Ctrl-C, SIGINT; 143 for SIGTERM, 129 for SIGHUP): the nodes are stopped as
at the end, and the folder gets what ran (params.yaml, the finalised bag, the trajectory so far
and a summary.json saying ``interrupted``), so that omp-plot and omp-report read it as any
other run. A second Ctrl-C while the graph stops and the folder is written is a line on
stderr, and the stop goes on to its end (SIGKILL ends it at once). No node outlives
omp-launch, however it ends: a node whose launcher is gone (even killed, SIGKILL) gets
SIGTERM and stops as at the end.

A graph across machines: each machine runs ``omp-launch --nodes`` with the nodes it holds
and the same ``--domain``, ``--discovery subnet`` (or ``--peers``); each waits until the
whole graph is connected, the one with plant_sim starts the plant, and each stops its own
nodes at the end. The one with bag_recorder gives ``--record DIR``, the others
``--recorded-elsewhere`` (wait for the recorder) or ``--no-record``. The sides agree on the
run: a side without plant_sim asks it for its duration, period, mode, rate and clock start,
and refuses a run that differs (one line naming the parameter, exit 2, nothing kept). A side
whose other side never comes or goes (its config refused, killed) waits no longer than
run.connect_timeout for the graph and the first /clock, then run.clock_timeout for each next
one: one line names the nodes the graph lacks and since when, its own nodes stop, exit 1.

On a robot-only install (``pip install .``, without the extra [studies]) the run goes on
without matplotlib: its folder gets everything but the figures, and one warning line on stderr
says so (omp-plot draws them later, where the extra is installed).
"""

from __future__ import annotations

import argparse
import faulthandler
import ipaddress
import json
import os
from pathlib import Path
import re
import shutil
import sys
import time

from omp_bag.writer import COMPRESSION, split_size_problem
from omp_cli.api.command import (
    checked_folder, command, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, hold_signals, non_negative,
    Parser)
from omp_cli.api.progress import ProgressBar
from omp_cli.api.run_folder import (
    FIGURE_SHARES, FigureWorker, format_summary, staged, summary_of, write_run)
from omp_control.config import read_parameters, write_parameters
from omp_control.errors import ConfigError
from omp_ros.processes import (
    discovery_env, DISCOVERY_RANGES, exit_now, release_shared_memory)
from omp_ros.recorded import trajectory_from_bag
from omp_ros.supervisor import (
    check_imu, check_scheduling, graph_nodes, GraphRun, NodeFailed, TIMELINE)
from omp_sim.components import graph_config


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-launch', description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', required=True, action='append', metavar='FILE',
                        help='ROS 2 parameters file; repeat to override (later wins)')
    parser.add_argument('--duration', type=float, metavar='S', help='simulated time [s]')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), help='timing mode')
    parser.add_argument(
        '--rate', type=float, metavar='X', help='realtime: sim seconds per wall second')
    parser.add_argument('--seed', type=int, metavar='N', help='seed of every noise source')
    parser.add_argument('--composed', action='store_true',
                        help='every node in one process (each its own ROS node, the same '
                        'topics): starts and runs faster than a process a node')
    parser.add_argument('--timeline', action='store_true',
                        help="print each node's spawn, ready, first output, death (if it died), "
                        'stop and exit times (wall seconds from the start; always in '
                        'summary.json under run)')
    parser.add_argument('--compression', choices=tuple(COMPRESSION),
                        help="the bag's chunk compression (bag.compression)")
    parser.add_argument('--split-size', type=whole_bytes, metavar='B',
                        help='a new bag file every B bytes (bag.max_size; 0: never)')
    parser.add_argument('--split-duration', type=non_negative, metavar='S',
                        help='a new bag file every S s of recorded time (bag.max_duration)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--record', metavar='DIR', help='run folder: bag, summary, figures (default runs/<time>)')
    where.add_argument(
        '--no-record', action='store_true', help='record nothing, print nothing but the run')
    where.add_argument(
        '--recorded-elsewhere', action='store_true',
        help="a graph across machines: another machine's omp-launch runs the recorder; wait "
             'for it')
    parser.add_argument('--realtime-priority', type=fifo_priority, metavar='N',
                        help='run the master and the servos under SCHED_FIFO at priority N '
                             '(1 to 99; root or CAP_SYS_NICE)')
    parser.add_argument('--cpus', type=cpu_list, metavar='LIST',
                        help='run every node on these CPUs only (affinity: 0,1 or 0-1)')
    split = parser.add_argument_group('a graph across machines')
    split.add_argument(
        '--nodes', type=node_list, metavar='NAME,...',
        help=f'start only these nodes here ({", ".join(NODE_NAMES)}); the others run on '
             'another machine, started by its own omp-launch with the same --domain')
    split.add_argument('--domain', type=domain_id, metavar='N',
                       help='ROS_DOMAIN_ID, the same on every machine (default: a free one)')
    split.add_argument('--discovery', choices=DISCOVERY_RANGES, default='localhost',
                       help='ROS_AUTOMATIC_DISCOVERY_RANGE (default localhost: this machine)')
    split.add_argument('--peers', type=peer_list, default='', metavar='ADDR;ADDR',
                       help='ROS_STATIC_PEERS: the other machines, where multicast does not go')
    return parser


NODE_NAMES = tuple(spec.name for spec in graph_nodes(record=True))


def node_list(text: str) -> frozenset[str]:
    """Return --nodes as a set of the graph's node names."""
    names = frozenset(n.strip() for n in text.split(',') if n.strip())
    unknown = sorted(names - set(NODE_NAMES))
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f'no node {", ".join(unknown) or "given"}: the graph has {", ".join(NODE_NAMES)}')
    return names


MAX_CPU = 8191  # [1] the largest CPU number Linux has (NR_CPUS at most 8192)
HOST_LABEL = re.compile(r'(?!-)[A-Za-z0-9-]{1,63}(?<!-)')  # a host name's label (RFC 1123)


def peer_list(text: str) -> str:
    """Return --peers, ';'-separated IP addresses or host names, as ROS_STATIC_PEERS takes it."""
    for peer in filter(None, (p.strip() for p in text.split(';'))):
        try:
            ipaddress.ip_address(peer)
        except ValueError:
            labels = peer.rstrip('.').split('.')
            if len(peer) > 253 or not all(HOST_LABEL.fullmatch(label) for label in labels):
                raise argparse.ArgumentTypeError(
                    f'{peer!r} is neither an IP address nor a host name') from None
    return text


def whole_bytes(text: str) -> int:
    """Return a size in bytes, a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a whole number of bytes, got {text!r}') \
            from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {value}')
    return value


def fifo_priority(text: str) -> int:
    """Return --realtime-priority, a SCHED_FIFO priority."""
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a whole number, got {text!r}') from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f'must be {low} to {high}, got {value}')
    return value


def cpu_list(text: str) -> frozenset[int]:
    """Return --cpus, CPU numbers and ranges separated by commas (0,2-3), as a set."""
    ranges = []
    try:
        for part in filter(None, (p.strip() for p in text.split(','))):
            first, _, last = part.partition('-')
            ranges.append((int(first), int(last or first)))
    except ValueError:
        raise argparse.ArgumentTypeError(f'CPU numbers or ranges like 0,2-3, got {text!r}') \
            from None
    if not ranges or any(not 0 <= first <= last for first, last in ranges):
        raise argparse.ArgumentTypeError(f'CPU numbers or ranges like 0,2-3, got {text!r}')
    highest = max(last for _, last in ranges)
    if highest > MAX_CPU:
        raise argparse.ArgumentTypeError(f'CPU {highest}: Linux numbers its CPUs up to {MAX_CPU}')
    return frozenset(cpu for first, last in ranges for cpu in range(first, last + 1))


def domain_id(text: str) -> int:
    """Return --domain as a ROS_DOMAIN_ID (0 to 101, the ids Fast DDS's ports allow)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a whole number, got {text!r}') from None
    if not 0 <= value <= 101:
        raise argparse.ArgumentTypeError(f'must be 0 to 101, got {value}')
    return value


def check_split(args) -> None:
    """Raise ConfigError for a graph across machines its options cannot make."""
    here = args.nodes
    if here is None:
        if args.recorded_elsewhere:
            raise ConfigError('--recorded-elsewhere', 'needs --nodes (the graph is all here)')
        return
    if args.domain is None:
        raise ConfigError('--domain', 'a graph across machines needs the same --domain on each')
    if 'bag_recorder' in here and (args.no_record or args.recorded_elsewhere):
        raise ConfigError('--nodes', 'bag_recorder is here: give --record DIR (or leave it out)')
    if 'bag_recorder' not in here and not (args.no_record or args.recorded_elsewhere):
        raise ConfigError('--record', 'bag_recorder is not in --nodes: give --recorded-elsewhere '
                                      'or --no-record')


def main(argv: list[str] | None = None) -> int:
    """
    Run omp-launch with ``argv``; the exit status.

    As the command (``argv`` None: sys.argv's), the process ends here once the graph has
    stopped and all is written (omp_ros.processes.exit_now), not after the interpreter's
    teardown.
    """
    # the timeline's zero: the command's start when this process is the command (its own
    # set-up shows), else (a caller's argv) now
    started = process_start() if argv is None else time.monotonic()
    if argv is None and not faulthandler.is_enabled():  # a crash in C says where, on stderr
        faulthandler.enable()
    args = parser().parse_args(argv)
    # SIGTERM and SIGHUP stop the graph as Ctrl-C does (the nodes stopped, the folder written)
    code = command('omp-launch', lambda: run_launch(args, started, ends_process=argv is None))
    if argv is None:
        release_shared_memory()  # its own participant's segment, its teardown skipped
        exit_now(code)
    return code


def run_launch(args, started: float, ends_process: bool = False) -> int:
    """
    Run the graph of ``args``; the exit status. ``started``: the timeline's zero [s].

    ``ends_process``: the process ends at once after (GraphRun.ends_process).
    """
    options = {'simulation.duration': args.duration, 'run.mode': args.mode, 'run.rate': args.rate,
               'run.seed': args.seed, 'bag.compression': args.compression,
               'bag.max_size': args.split_size, 'bag.max_duration': args.split_duration}
    overrides = {name: value for name, value in options.items() if value is not None}
    try:
        check_split(args)
        flat = read_parameters(args.config)
        cfg = graph_config({**flat, **overrides})
        check_imu(cfg)
        if cfg.params['servo.interface'] != 'topics':  # a robot's graph: docs/robot.md
            raise ConfigError('servo.interface', 'omp-launch runs plant_sim and the three '
                              "wheel servos ('topics'): start a robot's nodes with ros2 run")
        problem = split_size_problem(cfg.params['bag.max_size'], cfg.params['bag.chunk_size'])
        if problem:
            raise ConfigError('--split-size' if args.split_size is not None else 'bag.max_size',
                              f'{problem}, got {cfg.params["bag.max_size"]}')
        check_scheduling(args.realtime_priority, args.cpus)
        run_dir = None
        if not (args.no_record or args.recorded_elsewhere):
            run_dir = Path(args.record or f'runs/{time.strftime("%Y%m%d-%H%M%S")}')
            checked_folder('--record', run_dir)
    except ConfigError as err:
        print(f'omp-launch: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    if run_dir is not None:
        (run_dir / 'logs').mkdir(parents=True, exist_ok=True)
    realtime = cfg.params['run.mode'] == 'realtime'
    discovery = discovery_env(args.discovery, args.peers)
    os.environ.update(discovery)  # this process's own participant, too
    run = GraphRun(cfg, [Path(c).resolve() for c in args.config], overrides,
                   bag_folder=(run_dir / 'bag').resolve() if run_dir else None,
                   log_dir=run_dir / 'logs' if run_dir else None, domain=args.domain,
                   nodes=args.nodes, discovery=discovery, composed=args.composed,
                   recorded=run_dir is not None or args.recorded_elsewhere,
                   priority=args.realtime_priority, cpus=args.cpus, wall0=started,
                   ends_process=ends_process)
    failure = refused = worker = None
    interrupted = False
    wall0 = time.monotonic()
    wall = 0.0
    try:
        run.start()
        if run_dir is not None:  # it imports matplotlib while the lap runs, then draws
            worker = FigureWorker(FIGURE_SHARES, fresh=True)
        wall0 = time.monotonic()
        wall_budget = cfg.params['run.connect_timeout'] + (
            cfg.duration / cfg.params['run.rate'] * 2 if realtime else cfg.duration * 2)
        run.run_to_end(wall_budget, ProgressBar('omp-launch', delay=0.0) if realtime else None)
        wall = time.monotonic() - wall0
    except NodeFailed as err:
        failure = err
    except ConfigError as err:  # the other side of a graph across machines runs another run
        refused = err
    except KeyboardInterrupt:
        interrupted = True
        wall = time.monotonic() - wall0
    finally:
        hold_signals('omp-launch')  # a second Ctrl-C must not break the stop off half-way
        codes = run.shutdown()
    try:
        return conclude(args, cfg, run, run_dir, codes, worker, failure=failure,
                        refused=refused, interrupted=interrupted, wall=wall)
    finally:
        if worker is not None:
            worker.stop()


def conclude(args, cfg, run: GraphRun, run_dir: Path | None, codes: dict[str, int],
             worker: FigureWorker | None, failure: NodeFailed | None, refused: ConfigError | None,
             interrupted: bool, wall: float) -> int:
    """
    Say how the stopped graph ``run`` ran and write its folder; the exit status.

    ``codes``: each process's exit status; ``worker``: the figures' (None: no folder, or the
    graph never started); ``failure``, ``refused``, ``interrupted``: how the run ended, after
    ``wall`` [s] of wall time once started.
    """
    if refused is not None:
        if run_dir is not None:  # made for this run: nothing of it stays
            shutil.rmtree(run_dir, ignore_errors=True)
        print(f'omp-launch: error: {refused}', file=sys.stderr)
        return EXIT_USAGE
    info = {'config': args.config, 'duration_s': cfg.duration, 'period_s': cfg.period,
            'mode': cfg.params['run.mode'], 'error_source': cfg.params['master.error_source'],
            'seed': cfg.params['run.seed'], 'wall_time_s': wall}
    timeline = run.timeline
    info['timeline'] = timeline
    if args.timeline:
        print(format_timeline(timeline))
    if interrupted:
        return finish_interrupted(run_dir, cfg, info, run.sim_time, run.silences, worker)
    bad = [f'{name} exited with status {code}' for name, code in codes.items() if code != 0]
    if failure is not None or bad:
        print(f'omp-launch: error: {failure or bad[0]}', file=sys.stderr)
        for line in bad:
            print(f'omp-launch: {line}', file=sys.stderr)
        if run_dir is not None:
            write_failed(run_dir, cfg, info, str(failure or bad[0]))
        return EXIT_FAILED
    print(f'graph run: {cfg.duration:g} s of sim time in {wall:.2f} s of wall time once started '
          f"(real-time factor {cfg.duration / wall:.1f}), {cfg.params['run.mode']}, "
          f"error source {cfg.params['master.error_source']}")
    silences = run.silences
    for outage in run.outages:
        print(f'omp-launch: outage: {outage}', file=sys.stderr)
    for node, counts in run.periods.items():
        if counts['missed']:
            print(f"omp-launch: {node}: {counts['missed']} of {counts['periods']} periods "
                  f"without a command in time ({counts['late']} came late)", file=sys.stderr)
    for silence in silences:
        print(f'omp-launch: error: {silence}', file=sys.stderr)
    if run_dir is None:
        return EXIT_FAILED if silences else 0
    result = trajectory_from_bag(run_dir / 'bag', cfg)
    summary = summary_of(result, cfg, info, silences)
    summary['outages'] = [{'from_s': o.start, 'length_s': o.length} for o in run.outages]
    summary['periods'] = run.periods
    if run.recording_stopped is not None:  # a full disk: the graph ran on, the bag ends early
        at, reason = run.recording_stopped
        summary['recording_stopped'] = {'at_s': at, 'reason': reason}
        summary['failed'] = f'the bag ends at {at:.3f} s of the run: {reason}'
        print(f"omp-launch: error: {summary['failed']}", file=sys.stderr)
    else:
        lost = lost_periods(result, cfg, bool(run.outages))
        if lost:
            summary['lost_periods'] = lost
            summary['failed'] = lost
            print(f'omp-launch: error: {lost}', file=sys.stderr)
    write_run(run_dir, result, summary, cfg.params, worker=worker)
    print(format_summary(summary, cfg))
    print(f'wrote {run_dir}/ (bag, params.yaml, summary.json, trajectory.csv, figures, logs)')
    return EXIT_FAILED if summary['failed'] else 0


def process_start() -> float:
    """Return when this process started [s], on time.monotonic()'s clock (from /proc)."""
    # the fields after the command's name: the 20th is the start [clock ticks since boot]
    ticks = int(Path('/proc/self/stat').read_text().rpartition(')')[2].split()[19])
    age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf('SC_CLK_TCK')  # [s]
    return time.monotonic() - age


def format_timeline(timeline: dict[str, dict[str, float]]) -> str:
    """Return the timeline as a table: a row a node, a column an event [s of wall time]."""
    width = max(len(name) for name in timeline)
    lines = [f"{'':{width}}" + ''.join(f'{event:>14}' for event in TIMELINE)]
    for name, events in timeline.items():
        lines.append(f'{name:{width}}' + ''.join(
            f'{events[e]:14.3f}' if e in events else f"{'-':>14}" for e in TIMELINE))
    return '\n'.join(lines)


def lost_periods(result, cfg, outages: bool = False) -> str:
    """
    Say how many of the run's periods the bag lacks ('' if none): what a recorder lost.

    Every period from t = 0 to the end has its ground truth in the bag of a whole run; a
    recorder that falls behind the graph drops messages, and so does a link that goes down
    (``outages``: the run had some), and the run fails saying so.
    """
    missing = cfg.periods - len(result.t)
    if missing <= 0:
        return ''
    why = ('the link to the platform was down' if outages
           else 'bag_recorder fell behind the graph')
    return (f"the bag lost {missing} of the run's {cfg.periods} periods (its ground truth "
            f'holds {len(result.t)}): {why}')


def write_failed(run_dir: Path, cfg, info: dict, failed: str) -> None:
    """
    Write params.yaml and a summary.json that says why the run failed, beside the logs.

    No trajectory and no figures: a run that failed claims nothing of what it drove (its bag,
    if the recorder wrote one, stays for omp-bag-info).
    """
    with staged(run_dir) as tmp:
        write_parameters(tmp / 'params.yaml', cfg.params)
        (tmp / 'summary.json').write_text(json.dumps(
            {'failed': failed, 'run': info}, indent=2) + '\n', encoding='utf-8')


def finish_interrupted(run_dir: Path | None, cfg, info: dict, at: float, silences,
                       worker: FigureWorker | None = None) -> int:
    """
    Write what an interrupted run recorded, so that the tools can read its folder; exit 130.

    The bag is finalised by the recorder's own stop; beside it go params.yaml, the
    trajectory up to the interrupt and a summary that says the run was interrupted (and so
    failed) at ``at`` s of sim time (the figures drawn by ``worker`` if given).
    """
    print(f'omp-launch: interrupted at {at:.3f} s of sim time', file=sys.stderr)
    if run_dir is None or not (run_dir / 'bag' / 'metadata.yaml').is_file():
        return EXIT_INTERRUPTED
    info = {**info, 'interrupted_at_s': at}
    failed = f'interrupted at {at:.3f} s of sim time'
    try:
        result = trajectory_from_bag(run_dir / 'bag', cfg)
    except ValueError:  # not one period recorded: the parameters and why, no trajectory
        with staged(run_dir) as tmp:
            write_parameters(tmp / 'params.yaml', cfg.params)
            (tmp / 'summary.json').write_text(json.dumps(
                {'interrupted': True, 'failed': failed, 'run': info,
                 'notes': ['no period was recorded before the interrupt']}, indent=2) + '\n',
                encoding='utf-8')
        return EXIT_INTERRUPTED
    summary = summary_of(result, cfg, info, silences)
    summary['interrupted'] = True
    summary['failed'] = failed
    write_run(run_dir, result, summary, cfg.params, figures=len(result.t) > 1, worker=worker)
    print(f'omp-launch: wrote what ran to {run_dir}/ (bag, params.yaml, summary.json, '
          'trajectory.csv, logs)', file=sys.stderr)
    return EXIT_INTERRUPTED


if __name__ == '__main__':
    sys.exit(main())
