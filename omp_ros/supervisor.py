"""
The graph supervisor: start the node graph as separate processes, watch it, stop it in order.

``GraphRun`` is what ``omp-launch`` runs and what the graph tests use: every node is its own
process (its console script's, forked from a fork server that imported the nodes once:
omp_ros.forkserver) with a private ROS_DOMAIN_ID and discovery on localhost; the
run activates the master (a lifecycle node) once it is up, waits until the graph is
connected, starts the plant, follows /clock to the end of the run, deactivates the master and
stops the processes in order, each with SIGINT, then SIGTERM and SIGKILL after a grace time
(as launch does).
It is not a ROS launch file: it plays that part where the machine has no ``ros2 launch``.
The processes start at once; they stop stage by stage (STOP_STAGES: the plant, then the
nodes that act on its frames together, the recorder last). A composed run (``composed``)
starts the same nodes in one process (omp_nodes.composed), each its own rclpy node with its
own name, parameters and topics, and that process stops them in the same order.

A graph can span machines (``nodes``: those this run starts; ``discovery``: how far DDS
looks; the same ``domain`` on every machine): each machine's run waits for the whole graph,
links to the other machine's nodes included, the one with plant_sim starts the plant, and
each follows /clock to the end and stops its own nodes. Every wait is bounded: the start by
run.connect_timeout, the run by run.clock_timeout (the longest /clock may stand still); a
side whose other side never came, or went, fails naming the nodes the graph lacks and since
when (``elsewhere``: the nodes another machine runs).

Connected means matched: before it starts the plant, every node's ``~/matched_links``
(omp_ros.node) must show DDS matched to as many endpoints as the graph shows on each of its
topics.
It also listens to each node's output (``heartbeats``): a node whose output's stamps leave a
gap of more than run.silent_periods periods of sim time (from t = 0 to the end) was silent,
and ``silences`` says which, from when to when. A run ends once the last period's frame
(/ground_truth/odom) and the master's answer to it (/wheel_commands) have come, so that the
last period never races the shutdown. The recorder's word on /diagnostics that it stopped
recording (a full disk) is kept in ``recording_stopped``. ``outages`` are the spans /clock
did not come (a link to the platform down): in realtime a /clock that comes back more than
OUTAGE_PERIODS periods ahead of the one before (the plant ran on meanwhile; a plant that fell
behind catches up /clock by /clock), in lockstep a wait of more than run.resend_timeout (the
plant had to send a frame again). ``periods`` holds each node's latest word on its control
periods (``<node>: periods``: how many got no command in time, how many late); the stop
waits, up to LAST_WORDS, until those the master and the servos say as they stop have come.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import sys
import tempfile
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from omp_control.config import SimConfig, write_parameters
from omp_control.errors import ConfigError
from omp_ros import qos, topics
from omp_ros.forkserver import Forker, ForkServerGone
from omp_ros.msgs import PERIODS_STATUS, serialized_stamp_ns, stamp_ns
from omp_ros.private import PrivateNode
from omp_ros.processes import (
    executable, GRACE, ManagedProcess, node_env, PARENT_VARIABLE, remove_dead_segments,
    reserve_domain_id, segments, stop_together)
from rcl_interfaces.srv import GetParameters
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

InvalidHandle = rclpy_implementation.InvalidHandle  # what rclpy raises for a destroyed entity
END_WAIT = 5.0  # [s] wall: how long the end waits for the last period's frame and answer
HEARTBEAT_DEPTH = 1000  # [messages] the supervisor's queue of each node's output (1 s at 1 ms)
MASTER = 'backstepping_master'  # a lifecycle node: the run activates it, and deactivates it
ACTIVE_POLL = 0.1  # [s] wall: how often a side without the master asks whether it is active
ANSWER_WAIT = 1.0  # [s] wall: a lifecycle service's answer not come by then is asked for again
LAST_WORDS = 0.3  # [s] wall: the longest the stop waits for the nodes' last period counts
STOP_POLL = 0.01  # [s] wall: the longest wait between two looks at the stopping processes
# [s] wall: lockstep, the run's messages are taken every this long, all that came in one go
# (a wait set a message cost the launcher more CPU than any node; a process's exit ends it)
GATHER = 0.02
#: the nodes that say their period counts as they stop (the stop waits for those words)
PERIOD_REPORTERS = ('backstepping_master', 'wheel_servo_1', 'wheel_servo_2', 'wheel_servo_3')
OUTAGE_PERIODS = 2  # [1] realtime: /clock missing for longer than this many periods: an outage


@dataclass(frozen=True)
class NodeSpec:
    name: str  # node (and process) name
    executable: str
    arguments: tuple[str, ...] = ()

    @property
    def module(self) -> str:
        """Return the module whose main the executable (its console script) runs."""
        return f'omp_nodes.{self.executable}'


def graph_nodes(record: bool) -> list[NodeSpec]:
    """Every node of the graph, in start order (the plant last: it starts the clock)."""
    nodes = [NodeSpec('line_detector', 'line_detector'), NodeSpec('compass', 'compass')]
    nodes += [
        NodeSpec(
            f'wheel_servo_{i}', 'wheel_servo',
            ('-p', f'wheel:={i}', '-r', f'__node:=wheel_servo_{i}'))
        for i in (1, 2, 3)
    ]
    nodes.append(NodeSpec('backstepping_master', 'backstepping_master'))
    if record:
        nodes.append(NodeSpec('bag_recorder', 'bag_recorder'))
    nodes.append(NodeSpec('plant_sim', 'plant_sim'))
    return nodes


#: Shut down in these stages: stop the world first, the recorder last so that it keeps all;
#: the nodes of a stage stop together (each process its own stop at once).
STOP_STAGES = (
    ('plant_sim',),
    ('backstepping_master', 'wheel_servo_1', 'wheel_servo_2', 'wheel_servo_3', 'line_detector',
     'compass'),
    ('bag_recorder',))
#: the stages one node after the other
STOP_ORDER = tuple(name for stage in STOP_STAGES for name in stage)
#: the process of a composed graph (GraphRun.composed): every node in one
COMPOSED = 'composed_graph'


def check_imu(cfg: SimConfig) -> None:
    """Raise ConfigError if the compass of the graph takes /imu/data and plant_sim sends none."""
    p = cfg.params
    if p['master.error_source'] == 'camera' and not p['plant.imu'] and topics.IMU in \
            topics.compass_inputs(p['compass.source'], p['compass.tilt_compensation']):
        raise ConfigError('plant.imu', 'must be true: the compass takes /imu/data '
                          '(compass.source imu or compass.tilt_compensation), which plant_sim '
                          'publishes only then')


#: the nodes --realtime-priority runs under SCHED_FIFO: the control loop's
REALTIME_NODES = ('backstepping_master', 'wheel_servo_1', 'wheel_servo_2', 'wheel_servo_3')


def schedule(pid: int, priority: int | None, cpus: frozenset[int] | None) -> None:
    """
    Run every thread of process ``pid`` under SCHED_FIFO at ``priority``, on ``cpus``.

    None leaves that as it is. Threads started later inherit it from the thread that starts
    them (a node's are started once rclpy is imported, long after this).
    """
    if priority is None and cpus is None:
        return
    try:
        threads = [int(t) for t in os.listdir(f'/proc/{pid}/task')]
    except FileNotFoundError:
        return  # already gone: check_processes says so
    for tid in threads:
        try:
            if priority is not None:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            if cpus is not None:
                os.sched_setaffinity(tid, cpus)
        except ProcessLookupError:
            pass  # a thread that ended meanwhile


def check_scheduling(priority: int | None, cpus: frozenset[int] | None) -> None:
    """Raise ConfigError (naming omp-launch's option) if this machine cannot run nodes so."""
    if cpus is not None:
        here = os.sched_getaffinity(0)
        if not cpus <= here:
            raise ConfigError('--cpus', f'CPU {min(cpus - here)} is not one this process may '
                                        f'run on ({", ".join(map(str, sorted(here)))})')
    if priority is not None:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            raise ConfigError('--realtime-priority', 'SCHED_FIFO is not permitted here (it '
                                                     'needs root or CAP_SYS_NICE)') from None
        os.sched_setscheduler(0, policy, param)


def expected_links(cfg: SimConfig) -> list[tuple[str, str, str]]:
    """(topic, publisher node, subscriber node) links the run needs before the plant starts."""
    links = [(topics.ENCODERS, 'plant_sim', f'wheel_servo_{i}') for i in (1, 2, 3)]
    links += [(topics.COMMANDS, 'backstepping_master', f'wheel_servo_{i}') for i in (1, 2, 3)]
    links += [(topics.wheel_voltage(i), f'wheel_servo_{i}', 'plant_sim') for i in (1, 2, 3)]
    if cfg.params['master.error_source'] == 'camera':
        links += [(topic, 'plant_sim', 'compass') for topic in topics.compass_inputs(
            cfg.params['compass.source'], cfg.params['compass.tilt_compensation'])]
        links += [
            (topics.image_input(cfg.params['line_detector.transport']), 'plant_sim',
             'line_detector'),
            (topics.LINE, 'line_detector', 'backstepping_master'),
            (topics.HEADING, 'compass', 'backstepping_master')]
        links += [
            (topics.wheel_speed(i), f'wheel_servo_{i}', 'backstepping_master') for i in (1, 2, 3)]
    else:
        links.append((topics.pose_input(cfg.params['master.error_source']), 'plant_sim',
                      'backstepping_master'))
    return links


def heartbeats(cfg: SimConfig) -> dict[str, tuple[str, type, object]]:
    """Node -> (topic, type, QoS) of the output that shows it at work, every period."""
    beats = {'plant_sim': (topics.ODOM, Odometry, qos.RELIABLE),
             'backstepping_master': (topics.COMMANDS, JointState, qos.RELIABLE)}
    beats.update({f'wheel_servo_{i}': (topics.wheel_voltage(i), JointState, qos.RELIABLE)
                  for i in (1, 2, 3)})
    if cfg.params['master.error_source'] == 'camera':
        beats['line_detector'] = (topics.LINE, Vector3Stamped, qos.SENSOR)
        beats['compass'] = (topics.HEADING, Imu, qos.SENSOR)
    return beats


@dataclass(frozen=True)
class Outage:
    """A span of wall time in which /clock did not come: the link to the clock's side down."""

    start: float  # [s] of the run: the sim time of the last /clock before it
    length: float  # [s] of wall time (realtime: the sim time /clock jumped, over run.rate)

    def __str__(self) -> str:
        return f'no /clock for {self.length:.3f} s from {self.start:.3f} s of the run'


@dataclass(frozen=True)
class Silence:
    """A node that published nothing from one stamp to the next (or to the run's end)."""

    node: str
    start: float  # [s] of the run: its last output before the gap (0: none yet)
    end: float  # [s] of the run: its next output (the run's end if none came)
    periods: int  # the gap in control periods

    def __str__(self) -> str:
        return (f'{self.node} published nothing from {self.start:.3f} s to {self.end:.3f} s '
                f'of the run ({self.periods} periods)')


#: the parameters every side of a graph across machines must share (GraphRun.check_agreement)
AGREED = ('simulation.duration', 'controller.period', 'run.mode', 'run.rate', 'run.clock_start')


#: what a run's timeline holds for each node (GraphRun.timeline), and for the graph as a whole
TIMELINE = ('spawn', 'ready', 'plant_started', 'first_output', 'end_reached', 'died', 'stop',
            'exit')


class NodeFailed(RuntimeError):
    """A node of the graph died, exited non-zero or never came up (``node`` names it)."""

    def __init__(self, node: str, message: str):
        self.node = node
        super().__init__(f'{node}: {message}')


@dataclass
class GraphRun:
    """One run of the graph. ``overrides``: parameters (dotted names) set for every node."""

    cfg: SimConfig
    config_files: list[Path]
    overrides: dict = field(default_factory=dict)
    bag_folder: Path | None = None
    log_dir: Path | None = None
    domain: int | None = None
    # a graph across machines: the nodes this run starts (None: all), the discovery
    # (omp_ros.processes.discovery_env; None: this machine only), and whether the graph
    # records, here or elsewhere (None: here, if bag_folder is given)
    nodes: frozenset[str] | None = None
    discovery: dict | None = None
    recorded: bool | None = None
    # every node in one process (omp_nodes.composed), each its own rclpy node, or each its own
    composed: bool = False
    # each node's process forked from a fork server that imported them (omp_ros.forkserver;
    # where it can be), or each its console script
    forked: bool = True
    # process name -> the process: a node's name, or COMPOSED for the composed graph's
    processes: dict[str, ManagedProcess] = field(default_factory=dict)
    # node -> the process it runs in (the nodes this run started)
    process_of: dict[str, ManagedProcess] = field(default_factory=dict)
    exit_codes: dict[str, int] = field(default_factory=dict)
    # node -> {event: wall seconds since the run began}: spawn, ready (matched), first output,
    # died (noticed dead), stop (sent SIGINT), exit; and under 'graph': plant started, end
    # reached (TIMELINE)
    events: dict[str, dict[str, float]] = field(default_factory=dict)
    # the CPU: SCHED_FIFO at this priority for the master and the servos (None: the default
    # scheduling), and the CPUs every node runs on (None: any)
    priority: int | None = None
    cpus: frozenset[int] | None = None
    # [s] wall, on time.monotonic()'s clock: the timeline's zero (None: when the run is made;
    # omp-launch gives its own start, so that the timeline shows its set-up too)
    wall0: float | None = None
    # whether this process ends at once after the stop (omp_ros.processes.exit_now): its own
    # participant is then left to the process's end, as a node's is (no teardown to hang in)
    ends_process: bool = False

    def __post_init__(self):
        self._lock_socket = None
        if self.domain is None:
            self.domain, self._lock_socket = reserve_domain_id()
        if self.recorded is None:
            self.recorded = self.bag_folder is not None
        # one supervisor on each machine of a graph: each its own name
        if self.wall0 is None:
            self.wall0 = time.monotonic()
        self._ros: PrivateNode | None = None  # this run's own node (GraphRun.ros)
        # triggered as a process exits: the spin waiting then wakes, and looks at once
        self._exited = None
        self._exit_seen = threading.Event()  # set as a process exits: ends a gathering (_gather)
        self.master_active = False  # this side activated the master (the stop deactivates it)
        self._clients = {}  # service name -> this run's client of it (GraphRun.client)
        self.clock_ns = 0
        self.clock_wall: float | None = None  # [s] wall: when the latest /clock came
        self.clock_moved: float | None = None  # [s] wall: when /clock last went on (not resent)
        self.connect_timeout = self.cfg.params['run.connect_timeout']  # [s] wall: the start's
        # node of ``elsewhere`` -> [s] wall since the run began: when the graph last showed it
        self.seen: dict[str, float] = {}
        self.outages: list[Outage] = []
        p = self.cfg.params
        # [s] wall: /clock missing for longer is an outage
        self.realtime = p['run.mode'] == 'realtime'
        self.outage_wall = (OUTAGE_PERIODS * self.cfg.period / p['run.rate'] if self.realtime
                            else p['run.resend_timeout'])
        self.start_ns = round(self.cfg.params['run.clock_start'] * 1e9)
        self.end_ns = self.start_ns + round(self.cfg.duration * 1e9)
        self.period_ns = round(self.cfg.period * 1e9)
        self.silent_ns = self.cfg.params['run.silent_periods'] * self.period_ns
        self.last_output: dict[str, int | None] = {}  # node -> its latest output's stamp [ns]
        self.gaps: list[tuple[str, int, int]] = []  # (node, from, to) [ns], each too long
        # node -> its latest period counts: periods, missed (no command in time), late
        self.periods: dict[str, dict[str, int]] = {}
        self.last_words: set[str] = set()  # stopping nodes whose last period counts are to come
        # (s of the run, the recorder's message) once it stopped recording before the end
        self.recording_stopped: tuple[float, str] | None = None
        self.last_output.update(dict.fromkeys(heartbeats(self.cfg)))

    @property
    def ros(self) -> PrivateNode:
        """
        Return this run's own node, made with its subscriptions at the first use.

        start() uses it first once the nodes are spawned: its DDS participant is made while
        they start, not before.
        """
        if self._ros is None:
            self._ros = PrivateNode(f'omp_launch_{os.getpid()}', self.domain)
            self._subscribe(self._ros.node)
            self._exited = self._ros.node.create_guard_condition(lambda: None)
        return self._ros

    @property
    def node(self):
        """Return the rclpy node of ``ros``."""
        return self.ros.node

    @property
    def executor(self):
        """Return the executor that spins ``node``."""
        return self.ros.executor

    def _subscribe(self, node) -> None:
        """
        Subscribe ``node`` to /clock, /diagnostics and each node's heartbeat output.

        /clock and the heartbeats are taken serialized: of each only the stamp is read.
        """
        node.create_subscription(Clock, topics.CLOCK, self._on_clock, QoSProfile(depth=10),
                                 raw=True)
        node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, qos.RELIABLE)
        for name, (topic, kind, profile) in heartbeats(self.cfg).items():
            deeper = copy.copy(profile)  # a busy machine's late spin loses no output
            deeper.depth = HEARTBEAT_DEPTH
            node.create_subscription(
                kind, topic, lambda data, name=name: self._on_output(name, data), deeper,
                raw=True)

    def _on_clock(self, data: bytes) -> None:
        wall, stamp = time.monotonic(), serialized_stamp_ns(data)
        if self.clock_wall is not None:
            # realtime: the plant ran on while /clock did not come, so it comes back ahead;
            # lockstep: the plant waited, sending its frame again
            gap = ((stamp - self.clock_ns) * 1e-9 / self.cfg.params['run.rate']
                   if self.realtime else wall - self.clock_wall)
            if gap > self.outage_wall:
                self.outages.append(
                    Outage(max(0.0, (self.clock_ns - self.start_ns) * 1e-9), gap))
        self.clock_wall = wall
        if stamp > self.clock_ns:
            self.clock_moved = wall
        self.clock_ns = max(self.clock_ns, stamp)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            node, _, what = status.name.partition(': ')
            if what == PERIODS_STATUS:
                values = {v.key: v.value for v in status.values}
                try:
                    self.periods[node] = {k: int(values[k]) for k in ('periods', 'missed', 'late')}
                    self.last_words.discard(node)
                except (KeyError, ValueError):
                    pass  # not a word of this graph's nodes
            if (status.name == topics.BAG_STATUS and status.level != DiagnosticStatus.OK
                    and self.recording_stopped is None):
                at = (stamp_ns(msg.header.stamp) - self.start_ns) * 1e-9
                self.recording_stopped = (max(at, 0.0), status.message)

    def _event(self, name: str, event: str) -> None:
        """Note when ``event`` happened to ``name`` (the first time only)."""
        self.events.setdefault(name, {}).setdefault(event, time.monotonic() - self.wall0)

    @property
    def timeline(self) -> dict[str, dict[str, float]]:
        """Each node's TIMELINE events, in wall seconds since the run began (those it had)."""
        return {name: {e: self.events[name][e] for e in TIMELINE if e in self.events[name]}
                for name in self.events}

    def _on_output(self, name: str, data: bytes) -> None:
        self._event(name, 'first_output')
        stamp = serialized_stamp_ns(data)
        last = self.last_output[name]
        since = self.start_ns if last is None else last
        if stamp - since > self.silent_ns:
            self.gaps.append((name, since, stamp))
        self.last_output[name] = stamp if last is None else max(last, stamp)

    @property
    def silences(self) -> list[Silence]:
        """Every gap of more than run.silent_periods periods in a node's output, to the end."""
        gaps = list(self.gaps)
        for name, last in self.last_output.items():
            since = self.start_ns if last is None else last
            if self.end_ns - since > self.silent_ns:
                gaps.append((name, since, self.end_ns))
        return [Silence(name, (a - self.start_ns) * 1e-9, (b - self.start_ns) * 1e-9,
                        round((b - a) / self.period_ns)) for name, a, b in gaps]

    @property
    def sim_time(self) -> float:
        """Seconds of the run done, from /clock."""
        return max(0.0, self.clock_ns * 1e-9 - self.cfg.params['run.clock_start'])

    # --- starting ---------------------------------------------------------------------------

    def start(self, connect_timeout: float | None = None) -> None:
        """
        Start every node, activate the master, wait until the graph is connected, start the plant.

        The master drives only from the plant's frames: activated while the others come up, it
        has nothing to do until the plant starts. A side without the plant checks first that
        it runs the run plant_sim's side runs (check_agreement): the plant, which runs only
        once the master is active, has not run a period of a run refused. This run's own node
        (``ros``) is made once the processes are spawned, unless something used it before. All
        of it ends within ``connect_timeout`` [s] of wall time (None: run.connect_timeout), or
        NodeFailed.
        """
        if connect_timeout is not None:
            self.connect_timeout = connect_timeout
        deadline = time.monotonic() + self.connect_timeout

        def left() -> float:
            """Return the seconds of wall time the start has left."""
            return max(0.0, deadline - time.monotonic())

        self._segments = segments()  # the machine's, before this run's (remove_dead_segments)
        # overrides go in a parameters file of their own, given last: rcl lets a parameters
        # file win over a -p for a name the file sets, and a later file over an earlier one
        self._overrides_dir = tempfile.TemporaryDirectory(prefix='omp_launch_')
        overrides = Path(self._overrides_dir.name) / 'overrides.yaml'
        write_parameters(overrides, {**self.overrides, 'run.autostart': False,
                                     'master.managed': True})
        params = []
        for f in [*self.config_files, overrides]:
            params += ['--params-file', str(f)]
        env = node_env(self.domain, self.discovery)
        # every node here (the others run on another machine)
        specs = [spec for spec in graph_nodes(self.bag_folder is not None)
                 if self.nodes is None or spec.name in self.nodes]
        folder = ['-p', f'bag.folder:={self.bag_folder}']
        if self.composed:  # one process: each node's own arguments are its spec's
            argv = [sys.executable, '-m', 'omp_nodes.composed', *(spec.name for spec in specs),
                    '--ros-args', *params, *(folder if self.bag_folder else [])]
            self._spawn(COMPOSED, argv, env, [spec.name for spec in specs])
        else:
            self._spawn_each(specs, env, params, folder)
        # this run's own node made now (GraphRun.ros), and the services the start calls
        # asked for: found while the nodes come up
        for name in self.process_of:
            self.client(Trigger, f'/{name}/matched_links')
        if MASTER in self.process_of:
            self.client(ChangeState, f'/{MASTER}/change_state')
        self.client(GetState, f'/{MASTER}/get_state')
        plant_here = 'plant_sim' in self.process_of
        if plant_here:
            self.client(Trigger, '/plant_sim/start')
        else:  # refused before the plant can run
            self.check_agreement(left())
        self.activate_master(left())
        self.wait_connected(left())
        self.wait_matched(left())
        if not plant_here:
            return  # the machine with the plant starts it
        client = self.client(Trigger, '/plant_sim/start')
        self.spin_until(
            client.service_is_ready, left(), lambda: ('plant_sim', 'no ~/start service'))
        future = client.call_async(Trigger.Request())
        self.spin_until(future.done, left(), lambda: ('plant_sim', '~/start did not answer'))
        self._event('graph', 'plant_started')

    def client(self, kind: type, service: str):
        """Return this run's client of ``service`` (made at the first call, then the same)."""
        if service not in self._clients:
            self._clients[service] = self.node.create_client(kind, service)
        return self._clients[service]

    def _spawn_each(self, specs: list[NodeSpec], env: dict, params: list[str],
                    folder: list[str]) -> None:
        """
        Start a process for each node of ``specs``, forked from a fork server if it can.

        A server that ended (killed) or could not fork (prctl refused) leaves the nodes not yet
        started to their console scripts.
        """
        argvs = [[executable(spec.executable), '--ros-args', *params, *spec.arguments,
                  *(folder if spec.name == 'bag_recorder' else [])] for spec in specs]
        forker = None
        if self.forked and Forker.available():
            forker = Forker(sorted({spec.module for spec in specs}),
                            {**env, PARENT_VARIABLE: str(os.getpid())}, argvs)
        try:
            for spec, argv in zip(specs, argvs):
                try:
                    self._spawn(spec.name, argv, env, [spec.name], forker, spec.module)
                except ForkServerGone:
                    forker.close()
                    forker = None
                    self._spawn(spec.name, argv, env, [spec.name])
                schedule(self.processes[spec.name].proc.pid,
                         self.priority if spec.name in REALTIME_NODES else None, self.cpus)
        finally:
            if forker is not None:
                forker.close()

    def _spawn(self, name: str, argv: list[str], env: dict, nodes: list[str], forker=None,
               module: str | None = None) -> None:
        """Start the process ``name`` running ``nodes`` (forked by ``forker``, if given)."""
        log = self.log_dir / f'{name}.log' if self.log_dir else None
        self.processes[name] = process = ManagedProcess(name, argv, env, log, self._wake,
                                                        forker, module)
        for node in nodes:
            self.process_of[node] = process
            self._event(node, 'spawn')

    def _wake(self) -> None:
        """Wake the spin (a process exited: check_processes or the stop sees it at once)."""
        self._exit_seen.set()
        if self._exited is None:
            return  # nothing spins yet: the first spin's check_processes sees it
        try:
            self._exited.trigger()
        except InvalidHandle:
            pass  # the run is closed: nothing spins any more

    def activate_master(self, timeout: float) -> None:
        """
        Configure and activate the master, a lifecycle node, if it is here; NodeFailed if not.

        Each step is taken from the state the master says it is in: a transition whose answer
        was lost (a service's response writer may be matched to this client after its request
        reader was) is not asked twice. On another machine its own side activates it: this one
        waits until it is active.
        """
        deadline = time.monotonic() + timeout
        next_step = {State.PRIMARY_STATE_UNCONFIGURED: Transition.TRANSITION_CONFIGURE,
                     State.PRIMARY_STATE_INACTIVE: Transition.TRANSITION_ACTIVATE}
        while (state := self.master_state(deadline)) != State.PRIMARY_STATE_ACTIVE:
            if time.monotonic() > deadline:
                raise self.not_ready(MASTER, f'not active (state {state})')
            if MASTER in self.process_of and state in next_step:
                self.change_master_state(next_step[state], max(0.0, deadline - time.monotonic()),
                                         self.look_around, ANSWER_WAIT)
            else:  # in a transition, or its own side's to activate
                self.ros.spin_until(lambda: False, ACTIVE_POLL, each=self.look_around)
        self.master_active = MASTER in self.process_of

    def master_state(self, deadline: float) -> int:
        """
        Return the master's lifecycle state's id, asked again while no answer comes.

        NodeFailed once ``deadline`` [s, on time.monotonic()'s clock] has passed.
        """
        client = self.client(GetState, f'/{MASTER}/get_state')
        while True:
            left = max(0.0, deadline - time.monotonic())
            if not self.ros.spin_until(client.service_is_ready, left, each=self.look_around):
                raise self.not_ready(MASTER, 'no ~/get_state')
            future = client.call_async(GetState.Request())
            if self.ros.spin_until(future.done, min(ANSWER_WAIT, left), each=self.look_around):
                return future.result().current_state.id
            if time.monotonic() > deadline:
                raise self.not_ready(MASTER, '~/get_state did not answer')

    def change_master_state(self, transition: int, timeout: float, each=None,
                            answer_wait: float | None = None) -> bool:
        """
        Ask the master for a lifecycle transition; whether it took it within ``timeout``.

        ``each``: called while it waits (check_processes: NodeFailed if a node died);
        ``answer_wait``: how long its answer is waited for, if not ``timeout``.
        """
        client = self.client(ChangeState, f'/{MASTER}/change_state')
        if not self.ros.spin_until(client.service_is_ready, timeout, each=each):
            raise NodeFailed(MASTER, f'no ~/change_state after {timeout:g} s')
        future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
        self.ros.spin_until(future.done, timeout if answer_wait is None else answer_wait,
                            each=each)
        return future.done() and future.result().success

    def check_agreement(self, timeout: float) -> None:
        """
        Raise ConfigError unless plant_sim, on another machine, runs the run this side runs.

        Its parameters of AGREED are asked of its parameter service; a side whose duration,
        period, mode, rate or clock start differ would wait for a clock that never comes.
        """
        client = self.node.create_client(GetParameters, '/plant_sim/get_parameters')
        self.spin_until(client.service_is_ready, timeout,
                        lambda: ('plant_sim', 'no parameter service'))
        future = client.call_async(GetParameters.Request(names=list(AGREED)))
        self.spin_until(future.done, timeout,
                        lambda: ('plant_sim', 'its parameter service did not answer'))
        for name, value in zip(AGREED, future.result().values):
            there = parameter_value_to_python(value)
            here = self.cfg.params[name]
            if there is not None and there != here:
                raise ConfigError(name, f'{here!r} here, {there!r} where plant_sim runs: every '
                                        'side of the graph must run the same')

    def wait_connected(self, timeout: float) -> None:
        """
        Wait until every link the run needs has its publisher and subscriber in the graph.

        Recorded, bag_recorder subscribes to every topic it records first (each of one type
        that a node other than this run's own publishes): those only it reads too (/odom,
        /plant/applied_voltages, /markers), whose first periods were lost when it found them
        after the plant had started.
        """
        links = expected_links(self.cfg)
        recording = self.recorded
        ours = self.node.get_name()

        def missing():
            for topic, pub, sub in links:
                pubs = {i.node_name for i in self.node.get_publishers_info_by_topic(topic)}
                subs = {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}
                if pub not in pubs:
                    return pub, f'no publisher on {topic}'
                if sub not in subs:
                    return sub, f'no subscription to {topic}'
            if not recording:
                return None
            for topic, types in self.node.get_topic_names_and_types():
                if topic in topics.UNRECORDED or len(types) != 1:
                    continue
                pubs = {i.node_name for i in self.node.get_publishers_info_by_topic(topic)}
                subs = {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}
                if pubs - {ours} and 'bag_recorder' not in subs:
                    return 'bag_recorder', f'not recording {topic}'
            return None

        self.spin_until(lambda: missing() is None, timeout, lambda: missing() or ('graph', '?'))

    def wait_matched(self, timeout: float) -> None:
        """Wait until DDS has matched every node's endpoints to all the graph shows."""
        clients = {name: self.client(Trigger, f'/{name}/matched_links')
                   for name in self.process_of}
        pending = {}
        answers = dict.fromkeys(clients, 'no answer yet')

        def matched() -> bool:
            for name, client in clients.items():
                future = pending.get(name)
                if future is not None and future.done():
                    answers[name] = self._short_of_the_graph(future.result().message)
                    del pending[name]
                    if answers[name] is True:
                        self._event(name, 'ready')
                if answers[name] is not True and name not in pending and client.service_is_ready():
                    pending[name] = client.call_async(Trigger.Request())
            return all(a is True for a in answers.values())

        def unmatched():
            name = next(n for n, a in answers.items() if a is not True)
            return name, f'links not matched: {answers[name]}'

        self.spin_until(matched, timeout, unmatched)

    def _short_of_the_graph(self, message: str):
        """Return True if a node's matched links reach the graph's counts, else what is short."""
        for kind, topic, have in json.loads(message):
            want = (self.node.count_subscribers(topic) if kind == 'pub'
                    else self.node.count_publishers(topic))
            if have < want:
                ends = 'subscriptions' if kind == 'pub' else 'publishers'
                return f'{topic}: {have} of {want} {ends} matched'
        return True

    def spin_until(self, done, timeout: float, describe) -> None:
        """
        Spin until done().

        After ``timeout``, raise NodeFailed naming describe()'s (node, what is missing); with
        no ``describe``, just return.
        """
        ready = self.ros.spin_until(done, timeout, each=self.look_around)
        if not ready and describe is not None:
            raise self.not_ready(*describe())

    @property
    def elsewhere(self) -> list[str]:
        """Return the graph's nodes another machine's run starts (none if all are here)."""
        return [spec.name for spec in graph_nodes(bool(self.recorded))
                if spec.name not in self.process_of]

    def look_around(self) -> None:
        """
        Check the processes and the plant's clock; note which of ``elsewhere`` the graph shows.

        The processes: check_processes; the clock, once it ran: check_clock.

        A side without the plant may still be waiting for its own links when the other side's
        plant has started; if that side dies then, the clock's standing still says so.
        """
        self.check_processes()
        if self.clock_moved is not None:
            self.check_clock(self.clock_moved)
        away = self.elsewhere
        if away:
            shown, now = set(self.node.get_node_names()), time.monotonic() - self.wall0
            self.seen.update({name: now for name in away if name in shown})

    def absent(self) -> tuple[list[str], str]:
        """
        Return the nodes of ``elsewhere`` the graph lacks now, and a line saying since when.

        Since when: the run's wall seconds (the timeline's) at which the graph last showed
        each (look_around noted it), or never.
        """
        shown = set(self.node.get_node_names())
        gone = [name for name in self.elsewhere if name not in shown]
        since: dict[str, list[str]] = {}
        for name in gone:
            when = (f'gone from the graph since {self.seen[name]:.3f} s of wall time'
                    if name in self.seen else 'never in the graph')
            since.setdefault(when, []).append(name)
        return gone, '; '.join(f'{", ".join(names)} {when} (another machine\'s)'
                               for when, names in since.items())

    def not_ready(self, node: str, what: str) -> NodeFailed:
        """Return the NodeFailed of a start's wait that ended: the nodes absent, if some are."""
        gone, line = self.absent()
        if gone:
            node, what = gone[0], line
        return NodeFailed(node, f'graph not ready after {self.connect_timeout:g} s of wall time '
                                f'(run.connect_timeout): {what}')

    # --- running ---------------------------------------------------------------------------

    def check_processes(self) -> None:
        """Raise NodeFailed for a node that exited while it should be running."""
        for name, proc in self.processes.items():
            code = proc.returncode
            if code is not None and not proc.stopped_by_us:
                for node, its in self.process_of.items():
                    if its is proc:
                        self._event(node, 'died')
                tail = '\n'.join(proc.lines[-5:])
                raise NodeFailed(name, f'exited with status {code} during the run\n{tail}')

    def check_clock(self, waited: float) -> None:
        """
        Raise NodeFailed once /clock stood still for too long, waited for since ``waited``.

        Too long: run.clock_timeout of wall time since it last went on (not resent), or, if it
        never came, run.connect_timeout since ``waited`` [s] (time.monotonic). The line names
        the nodes of ``elsewhere`` the graph lacks, and those it still shows, silent.
        """
        if self.clock_moved is None:  # [s] wall: how long /clock has stood still
            still, bound, at = time.monotonic() - waited, 'run.connect_timeout', 'yet'
            limit = self.connect_timeout
        else:
            still = time.monotonic() - max(waited, self.clock_moved)
            bound, at = 'run.clock_timeout', f'since {self.sim_time:.3f} s of the run'
            limit = self.cfg.params[bound]
        if still > limit:
            # a process killed leaves the graph only once its DDS lease ends
            gone, line = self.absent()
            away = self.elsewhere
            silent = [name for name in away if name not in gone]
            if silent:
                still = (f'{", ".join(silent)} (another machine\'s) still in the graph, '
                         'silent since then')
                line = f'{line}; {still}' if gone else still
            raise NodeFailed(
                (gone or away or ['plant_sim'])[0],
                f'no /clock {at} for {limit:g} s of wall time ({bound})'
                + (f': {line}' if away else ''))

    def run_to_end(self, wall_timeout: float, progress=None) -> None:
        """
        Spin until /clock reaches the end of the run; NodeFailed if a node dies first.

        NodeFailed too once /clock stood still (no frame, or the same sent again) for
        run.clock_timeout of wall time, or had not come for run.connect_timeout (the plant's
        side, on another machine, may still be starting): the clock's side is gone (the nodes
        the graph lacks named) or stuck. Then, for up to END_WAIT of wall time, until the last
        period's frame and the master's answer to it have come (if not, ``silences`` says so).
        """
        waited = time.monotonic()

        def each() -> None:
            self.check_processes()
            self.check_clock(waited)
            if progress is not None:
                progress(self.sim_time / self.cfg.duration)

        if not self.ros.spin_until(lambda: self.clock_ns >= self.end_ns, wall_timeout, each=each,
                                   gather=None if self.realtime else self._gather):
            raise NodeFailed(
                'plant_sim',
                f'run not finished after {wall_timeout:g} s of wall time '
                f'(sim time {self.sim_time:.3f} s)',
            )
        if progress is not None:
            progress(self.sim_time / self.cfg.duration)
        self._event('graph', 'end_reached')
        last = ('plant_sim', 'backstepping_master')
        self.spin_until(lambda: all((self.last_output[n] or 0) >= self.end_ns for n in last),
                        END_WAIT, None)

    def _gather(self) -> None:
        """Sleep GATHER while the run's messages queue up, less if a process exits meanwhile."""
        if self._exit_seen.wait(GATHER):
            self._exit_seen.clear()  # the exit is looked at next (check_processes)

    # --- stopping ---------------------------------------------------------------------------

    def _spin_while(self, done, timeout: float) -> None:
        """Spin until done() (processes stopping: looked at every STOP_POLL) or ``timeout``."""
        self.ros.spin_until(done, timeout, every=STOP_POLL)

    def shutdown(self, grace: float = GRACE) -> dict[str, int]:
        """
        Stop every process, stage by stage of STOP_STAGES; each node's exit status.

        The master, if here and running, is deactivated first: its controlled stop. The
        processes of a stage stop together; a composed graph's one process stops its nodes so
        itself (omp_ros.runner.run_composed), and its exit status is each of its nodes'. Their
        last words on /diagnostics (the period counts), said before they exit, are waited for
        up to LAST_WORDS after. The shared-memory segments of its processes, which end without
        their participants' teardown, are removed (omp_ros.processes.remove_dead_segments).
        Then this run's own node and participant are destroyed, unless the process ends at
        once after (``ends_process``).
        """
        master = self.process_of.get(MASTER)
        if (self.master_active and master is not None and master.returncode is None
                and MASTER not in self.exit_codes):
            try:
                self.change_master_state(Transition.TRANSITION_DEACTIVATE, grace)
            except NodeFailed:
                pass  # it did not answer: the stop goes on
        stages = [list(self.process_of)] if self.composed else STOP_STAGES
        for stage in stages:
            names = [n for n in stage if n in self.process_of and n not in self.exit_codes]
            procs = list({id(self.process_of[n]): self.process_of[n] for n in names}.values())
            for name in names:
                self._event(name, 'stop')
            self.last_words |= {n for n in names if n in PERIOD_REPORTERS
                                and self.process_of[n].returncode is None}
            wait = self._spin_while if self._ros is not None else None
            codes = dict(zip(map(id, procs), stop_together(procs, grace, wait)))
            for name in names:
                self.exit_codes[name] = codes[id(self.process_of[name])]
                self._event(name, 'exit')
        if getattr(self, '_segments', None) is not None:  # its processes' (exit_now skips it)
            remove_dead_segments(self._segments)
        if self._ros is not None:  # else the start ended before it made it
            self.ros.spin_until(lambda: not self.last_words, LAST_WORDS, every=STOP_POLL)
            if not self.ends_process:
                self.ros.close()
        if self._lock_socket is not None:
            self._lock_socket.close()
        if getattr(self, '_overrides_dir', None) is not None:
            self._overrides_dir.cleanup()
        return self.exit_codes
