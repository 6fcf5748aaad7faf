"""
What the tests share, besides their fixtures (conftest.py).

The shipped configurations, the paper's platform, the reference paths every path test runs on, a
probe node of the test's own, helpers to wait for and collect what a node publishes, a realtime
master with its inputs and outputs linked up, to run a command's main, to write a small bag, to
run the camera loop and to find the processes a test started (by a variable of their
environment).
"""

from __future__ import annotations

from contextlib import contextmanager, redirect_stderr, redirect_stdout
from functools import partial
import io
import json
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from omp_bag.writer import BagWriter, qos_profile
from omp_control.config import config_from_parameters, load_config, write_parameters
from omp_control.paths import Circle, FigureEight, Line, Sinusoid, Waypoints
from omp_ros import qos, topics
from omp_ros.msgs import joint_state, quaternion, stamp_ns, to_stamp, vector3_stamped
from omp_ros.private import PrivateNode
from omp_sim.components import simulate_components
from omp_sim.metrics import LATE_FROM, window_errors
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / 'config' / 'paper_circle.yaml'
EXPERIMENT = REPO / 'config' / 'paper_experiment.yaml'
#: The paper's platform (Table 1, r inferred) as config/paper_circle.yaml gives it.
PAPER_PLATFORM = load_config(PAPER).platform

#: write_bag's bags: their topics, each message on the next, and the messages' stamps
BAG_TOPICS = ('/wheel_commands', '/encoders', '/e_p')
BAG_START = 1_000_000_000  # [ns] the first message's
BAG_PERIOD = 75_000_000  # [ns] from one message to the next

#: One of each path type (and a clockwise circle, and a closed way-point loop).
PATHS = {
    'circle': lambda: Circle(0.3, (0.0, 0.0), 'ccw'),
    'circle_cw': lambda: Circle(0.5, (1.0, -2.0), 'cw', start_angle=1.0),
    'line': lambda: Line((0.0, 0.0), (1.0, 0.5)),
    'sinusoid': lambda: Sinusoid(0.1, 0.8, 2.0, (0.2, 0.1), 0.4),
    'figure_eight': lambda: FigureEight(0.6, (0.1, 0.2)),
    'waypoints_open': lambda: Waypoints([[0, 0], [0.5, 0.2], [1.0, 0.0], [1.5, 0.4]]),
    'waypoints_closed': lambda: Waypoints(
        [[0, 0], [1, 0], [1.2, 0.8], [0.3, 1.1], [-0.3, 0.5]], closed=True),
}


class Probe(PrivateNode):
    """A node of the test's own context; callbacks run on a background executor thread."""

    def __init__(self, domain: int):
        super().__init__('test_probe', domain)
        self._running = True
        self._thread = threading.Thread(target=self.spin_until, daemon=True, args=(
            lambda: not (self._running and self.context.ok()), math.inf))
        self._thread.start()

    def collect(self, msg_type, topic: str, qos) -> list:
        """Every message that arrives on ``topic`` from now on, appended to the returned list."""
        box: list = []
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def publisher(self, msg_type, topic: str, qos):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for_subscribers(self, publisher, count: int = 1, timeout: float = 20.0) -> None:
        wait_until(
            lambda: publisher.get_subscription_count() >= count, timeout, f'{count} subscriber(s)')

    def wait_matched_by(self, node: str, subscribed: tuple[str, ...],
                        timeout: float = 20.0, kind: str = 'sub') -> None:
        """
        Wait until ``node``'s subscriptions to ``subscribed`` have each matched a publisher.

        DDS matches each end by itself: a publisher here that sees the node's subscription may
        not be seen by it yet, and what it sends meanwhile (best effort: the /clock) is lost.
        ``kind`` 'pub': the node's publishers on those topics, each matched to a subscription
        (a reliable message it sends before is lost as well). Asked of the node's
        ``~/matched_links``.
        """
        client = self.node.create_client(Trigger, f'/{node}/matched_links')

        def matched() -> bool:
            if not client.service_is_ready():
                return False
            future = client.call_async(Trigger.Request())
            wait_until(future.done, timeout, f"{node}'s matched links")
            have = {topic: n for end, topic, n in json.loads(future.result().message)
                    if end == kind}
            return all(have.get(topic, 0) >= 1 for topic in subscribed)

        wait_until(matched, timeout, f'{node} matched to {", ".join(subscribed)}')

    def exchange(
            self, publisher, msg, box: list, answered, timeout: float = 15.0, every: float = 0.2):
        """Publish ``msg`` every ``every`` s until ``answered(box)`` (outputs lag discovery)."""
        deadline = time.monotonic() + timeout
        while not answered(box):
            if time.monotonic() > deadline:
                raise AssertionError(f'no answer on {publisher.topic_name} after {timeout} s')
            publisher.publish(msg)
            end = time.monotonic() + every
            while time.monotonic() < end and not answered(box):
                time.sleep(0.01)

    def close(self):
        self._running = False
        self._thread.join(timeout=2.0)
        super().close()


class RealtimeMaster:
    """
    A backstepping_master process in realtime on the experiment, linked up to a probe.

    ``cmds`` and ``diags`` collect its /wheel_commands and /diagnostics; ``clock``, ``line``,
    ``heading`` and ``speed`` (one a wheel) publish its inputs, each matched to it.
    """

    def __init__(self, start_node, probe, tmp_path):
        realtime = tmp_path / 'realtime.yaml'
        write_parameters(realtime, {'run.mode': 'realtime'})
        self.proc = start_node('backstepping_master', config=(PAPER, EXPERIMENT, realtime))
        self.cmds = probe.collect(JointState, topics.COMMANDS, qos.RELIABLE)
        self.diags = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.clock = probe.publisher(Clock, topics.CLOCK, 10)
        self.line = probe.publisher(Vector3Stamped, topics.LINE, qos.SENSOR)
        self.heading = probe.publisher(Imu, topics.HEADING, qos.SENSOR)
        self.speed = [
            probe.publisher(JointState, topics.wheel_speed(i), qos.RELIABLE) for i in (1, 2, 3)]
        for p in (self.clock, self.line, self.heading, *self.speed):
            probe.wait_for_subscribers(p)
        probe.wait_matched_by('backstepping_master', tuple(p.topic_name for p in (
            self.clock, self.line, self.heading, *self.speed)))

    def period(self, t: int, timeout: float = 15.0) -> None:
        """Send every input of the period t [ns] again until the master commands on it."""
        imu = Imu()
        imu.header.stamp = to_stamp(t)
        imu.orientation = quaternion(1.6)
        line = vector3_stamped(t, 0.001, 0.002, 0.01)
        deadline = time.monotonic() + timeout
        while not any(stamp_ns(c.header.stamp) == t for c in self.cmds):
            assert time.monotonic() < deadline, f'no command for {t} ns'
            self.clock.publish(Clock(clock=to_stamp(t)))
            for i, p in enumerate(self.speed):
                p.publish(joint_state(t, [topics.WHEEL_NAMES[i]], velocity=[0.2]))
            self.heading.publish(imu)
            self.line.publish(line)
            end = time.monotonic() + 0.2
            while time.monotonic() < end and not any(
                    stamp_ns(c.header.stamp) == t for c in self.cmds):
                time.sleep(0.01)


#: a variable of the environment a test gives a launcher it starts, and so to the launcher's nodes
MARKER = 'OMP_TEST_MARKER'


def marked(marker: str) -> dict[int, str]:
    """Return pid -> command line of every live process whose environment has MARKER=marker."""
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / 'environ').read_bytes().split(b'\0')
            state = (entry / 'stat').read_text().rpartition(')')[2].split()[0]
            argv = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue  # gone meanwhile, or not ours to read
        if f'{MARKER}={marker}'.encode() in environ and state != 'Z':
            found[int(entry.name)] = argv
    return found


def kill_marked(marker: str) -> None:
    """SIGKILL every live process whose environment has MARKER=marker."""
    for pid in marked(marker):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass  # ended meanwhile


def wait_until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(0.02)


@contextmanager
def in_process(node_class, tmp_path, domain, overrides=None, config=(PAPER, EXPERIMENT)):
    """
    Build a node in this process on the default context, for callbacks the test calls directly.

    ``overrides`` (dotted names) are a last parameters file. Yields (node, out): out[topic]
    collects what the node publishes (a message published as its bytes, deserialised).
    """
    argv = ['--ros-args']
    files = list(config)
    if overrides:
        write_parameters(tmp_path / 'overrides.yaml', overrides)
        files.append(tmp_path / 'overrides.yaml')
    for f in files:
        argv += ['--params-file', str(f)]
    rclpy.init(args=argv, domain_id=domain)
    node = None
    try:
        node = node_class()
        out: dict[str, list] = {}
        for pub in node.publishers:
            pub.publish = partial(_collect, out.setdefault(pub.topic_name, []), pub.msg_type)
        yield node, out
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _collect(box: list, msg_type, msg) -> None:
    box.append(deserialize_message(msg, msg_type) if isinstance(msg, bytes) else msg)


def run(main, argv) -> tuple[int, str, str]:
    """Return a command's exit status (argparse's too: --help, usage), stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as stop:
            code = stop.code
    return code, out.getvalue(), err.getvalue()


def write_bag(folder: Path, n: int, start: int = BAG_START, **options) -> list[tuple]:
    """
    Write a bag of n JointState messages in 4 KiB chunks; return (topic, log time, data) of each.

    Message k (effort k) goes on BAG_TOPICS[k % 3] at start + k BAG_PERIOD [ns]; ``options``
    are BagWriter's (compression, splitting).
    """
    written = []
    with BagWriter(folder, chunk_size=4096, **options) as bag:
        for t in BAG_TOPICS:
            bag.add_topic(t, 'sensor_msgs/msg/JointState', [qos_profile()])
        for k in range(n):
            stamp = start + k * BAG_PERIOD
            data = serialize_message(joint_state(stamp, ('wheel_1',), effort=(float(k),)))
            bag.write(BAG_TOPICS[k % 3], data, stamp)
            written.append((BAG_TOPICS[k % 3], stamp, data))
    return written


def camera_run(track: str | None = None, **overrides):
    """
    Return (config, trajectory) of the camera loop (the paper's experiment) through components.

    On a track file of config/ (track_<track>.yaml; None: the paper's circle), with
    ``overrides`` (dotted names).
    """
    files = [PAPER, EXPERIMENT] + ([REPO / 'config' / f'track_{track}.yaml'] if track else [])
    cfg = config_from_parameters({**load_config(files).params, **overrides})
    return cfg, simulate_components(cfg)


def late_errors(result, start: float = LATE_FROM):
    """Return the largest true |e_x| [m], |e_y| [m], |e_theta| [rad] of a run from ``start``."""
    return window_errors(result.t, result.array('e_x', 'e_y', 'e_theta'), start)[0]


def drain(out: dict, topic: str) -> list:
    """Return what the node published on ``topic`` since the last drain."""
    box = out.get(topic, [])
    got = list(box)
    box.clear()
    return got


def can_mount() -> bool:
    """Whether this process may make a mount namespace and mount a tmpfs in it."""
    if os.geteuid() != 0 or shutil.which('unshare') is None:
        return False
    probe = subprocess.run(['unshare', '-m', 'sh', '-c', 'mount -t tmpfs -o size=1m tmpfs /mnt'],
                           capture_output=True)
    return probe.returncode == 0
