"""
The graph supervisor: start the node graph as separate processes, watch it, stop it in order.

``GraphRun`` is what ``omp-launch`` runs and what the graph tests use: every node is its own
process (the console scripts) with a private ROS_DOMAIN_ID and discovery on localhost; the
run waits until the graph is connected, starts the plant, follows /clock to the end of the
run, and stops the processes in order, each with SIGINT, then SIGTERM and SIGKILL after a
grace time (as launch does). It is not a ROS launch file: it plays that part where the
machine has no ``ros2 launch``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import tempfile
import time

from omp_control.config import SimConfig, write_parameters
from omp_ros import topics
from omp_ros.msgs import stamp_ns
from omp_ros.processes import (executable, GRACE, ManagedProcess, node_env, reserve_domain_id)
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger


@dataclass(frozen=True)
class NodeSpec:
    name: str  # node (and process) name
    executable: str
    arguments: tuple[str, ...] = ()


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


#: Shut down in this order: stop the world first, the recorder last so that it keeps all.
STOP_ORDER = (
    'plant_sim', 'backstepping_master', 'wheel_servo_1', 'wheel_servo_2', 'wheel_servo_3',
    'line_detector', 'compass', 'bag_recorder')


def expected_links(cfg: SimConfig) -> list[tuple[str, str, str]]:
    """(topic, publisher node, subscriber node) links the run needs before the plant starts."""
    links = [(topics.ENCODERS, 'plant_sim', f'wheel_servo_{i}') for i in (1, 2, 3)]
    links += [(topics.COMMANDS, 'backstepping_master', f'wheel_servo_{i}') for i in (1, 2, 3)]
    links += [(topics.wheel_voltage(i), f'wheel_servo_{i}', 'plant_sim') for i in (1, 2, 3)]
    if cfg.params['master.error_source'] == 'camera':
        links += [
            (topics.IMAGE, 'plant_sim', 'line_detector'), (topics.MAG, 'plant_sim', 'compass'),
            (topics.LINE, 'line_detector', 'backstepping_master'),
            (topics.HEADING, 'compass', 'backstepping_master')]
        links += [
            (topics.wheel_speed(i), f'wheel_servo_{i}', 'backstepping_master') for i in (1, 2, 3)]
    else:
        links.append((topics.ODOM, 'plant_sim', 'backstepping_master'))
    return links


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
    processes: dict[str, ManagedProcess] = field(default_factory=dict)
    exit_codes: dict[str, int] = field(default_factory=dict)

    def __post_init__(self):
        self._lock_socket = None
        if self.domain is None:
            self.domain, self._lock_socket = reserve_domain_id()
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = Node('omp_launch', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clock_ns = 0
        self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, QoSProfile(depth=10))
        self.end_ns = round((self.cfg.params['run.clock_start'] + self.cfg.duration) * 1e9)

    def _on_clock(self, msg: Clock) -> None:
        self.clock_ns = max(self.clock_ns, stamp_ns(msg.clock))

    @property
    def sim_time(self) -> float:
        """Seconds of the run done, from /clock."""
        return max(0.0, self.clock_ns * 1e-9 - self.cfg.params['run.clock_start'])

    # --- starting ---------------------------------------------------------------------------

    def start(self, connect_timeout: float = 60.0) -> None:
        """Start every node, wait until the graph is connected, start the plant."""
        # overrides go in a parameters file of their own, given last: rcl lets a parameters
        # file win over a -p for a name the file sets, and a later file over an earlier one
        self._overrides_dir = tempfile.TemporaryDirectory(prefix='omp_launch_')
        overrides = Path(self._overrides_dir.name) / 'overrides.yaml'
        write_parameters(overrides, {**self.overrides, 'run.autostart': False})
        params = []
        for f in [*self.config_files, overrides]:
            params += ['--params-file', str(f)]
        env = node_env(self.domain)
        for spec in graph_nodes(self.bag_folder is not None):
            extra = ['-p', f'bag.folder:={self.bag_folder}'] if spec.name == 'bag_recorder' else []
            argv = [executable(spec.executable), '--ros-args', *params, *spec.arguments, *extra]
            log = self.log_dir / f'{spec.name}.log' if self.log_dir else None
            self.processes[spec.name] = ManagedProcess(spec.name, argv, env, log)
        self.wait_connected(connect_timeout)
        client = self.node.create_client(Trigger, '/plant_sim/start')
        self.spin_until(
            client.service_is_ready, connect_timeout, lambda: ('plant_sim', 'no ~/start service'))
        future = client.call_async(Trigger.Request())
        self.spin_until(
            future.done, connect_timeout, lambda: ('plant_sim', '~/start did not answer'))

    def wait_connected(self, timeout: float) -> None:
        links = expected_links(self.cfg)
        recording = self.bag_folder is not None

        def missing():
            for topic, pub, sub in links:
                pubs = {i.node_name for i in self.node.get_publishers_info_by_topic(topic)}
                subs = {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}
                if pub not in pubs:
                    return pub, f'no publisher on {topic}'
                if sub not in subs:
                    return sub, f'no subscription to {topic}'
                if recording and 'bag_recorder' not in subs:
                    return 'bag_recorder', f'not recording {topic}'
            return None

        self.spin_until(lambda: missing() is None, timeout, lambda: missing() or ('graph', '?'))

    def spin_until(self, done, timeout: float, describe) -> None:
        """
        Spin until done().

        After ``timeout``, raise NodeFailed naming describe()'s (node, what is missing).
        """
        deadline = time.monotonic() + timeout
        while not done():
            self.check_processes()
            if time.monotonic() > deadline:
                node, what = describe()
                raise NodeFailed(node, f'graph not ready after {timeout:g} s: {what}')
            self.executor.spin_once(timeout_sec=0.05)

    # --- running ---------------------------------------------------------------------------

    def check_processes(self) -> None:
        """Raise NodeFailed for a node that exited while it should be running."""
        for name, proc in self.processes.items():
            code = proc.returncode
            if code is not None and not proc.stopped_by_us:
                tail = '\n'.join(proc.lines[-5:])
                raise NodeFailed(name, f'exited with status {code} during the run\n{tail}')

    def run_to_end(self, wall_timeout: float, progress=None) -> None:
        """Spin until /clock reaches the end of the run; NodeFailed if a node dies first."""
        deadline = time.monotonic() + wall_timeout
        while self.clock_ns < self.end_ns:
            self.check_processes()
            if time.monotonic() > deadline:
                raise NodeFailed(
                    'plant_sim',
                    f'run not finished after {wall_timeout:g} s of wall time '
                    f'(sim time {self.sim_time:.3f} s)',
                )
            self.executor.spin_once(timeout_sec=0.05)
            if progress is not None:
                progress(self.sim_time / self.cfg.duration)

    # --- stopping ---------------------------------------------------------------------------

    def shutdown(self, grace: float = GRACE) -> dict[str, int]:
        """Stop every process in STOP_ORDER; their exit statuses."""
        for name in STOP_ORDER:
            proc = self.processes.get(name)
            if proc is not None and name not in self.exit_codes:
                self.exit_codes[name] = proc.stop(grace)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        if self._lock_socket is not None:
            self._lock_socket.close()
        if getattr(self, '_overrides_dir', None) is not None:
            self._overrides_dir.cleanup()
        return self.exit_codes
