"""
Child processes of a run.

A private ROS domain, the environment, the executables, and a process whose output is collected and
which stops as launch stops its processes.

``reserve_domain_id`` holds a ROS_DOMAIN_ID for a run (by a loopback port, so parallel runs
never share one), ``node_env`` is the environment of a graph process (that domain, discovery
on localhost only unless ``discovery_env`` widens it), ``dds_profile_env`` gives every
process of it this package's Fast DDS profile (omp_ros/fastdds.xml: participants that
announce themselves often while a graph starts), ``executable`` finds a console script
of this package, and ``ManagedProcess`` runs one, collecting its output and stopping it with
SIGINT, then SIGTERM and SIGKILL after a grace time; ``stop_together`` stops several so at once.
A managed process never outlives the process that started it, however that one ends (SIGKILL
included): the kernel sends it SIGTERM then (the parent-death signal of
omp_control.parent_death, which ``die_with_parent``, first thing in a node's process, asks
for), its own stop as on a launcher's stop. Its end is told at once (a pidfd), to whoever
asked (``on_exit``).
``exit_now`` ends a process of the graph (a node's, the launcher's) once it has stopped.
"""

from __future__ import annotations

import atexit
import fcntl
import itertools
import os
from pathlib import Path
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import NoReturn

from omp_control.parent_death import parent_death_signal

DOMAIN_PORT_BASE = 22100  # a TCP port on loopback held per ROS_DOMAIN_ID in use
GRACE = 5.0  # [s] wall time between SIGINT, SIGTERM and SIGKILL
ORPHANED = signal.SIGTERM  # what a managed process gets once its parent is gone
PARENT_VARIABLE = 'OMP_PARENT_PID'  # the environment's word to a managed process: its parent
SHARED_MEMORY = Path('/dev/shm')  # where Fast DDS's shared-memory transport keeps its files
#: the lock file of a Fast DDS shared-memory segment: a participant's, named at random, held
#: locked, exclusively, by the one process that owns it while it lives
SEGMENT_LOCK = re.compile(r'fastrtps_[0-9a-f]{16}_el')
#: [s] how old a segment's lock file must be before it may be taken for a dead process's: a
#: participant being born creates it a moment before it locks it
SEGMENT_AGE = 0.1


_reservations = itertools.count()


def reserve_domain_id() -> tuple[int, socket.socket]:
    """
    Return a ROS_DOMAIN_ID (1..100) no other run on this machine holds, and the socket holding it.

    Successive reservations in one process move on (by 37) rather than take the id just
    released: participants of a run that just ended can linger in discovery for a while.
    """
    start = (os.getpid() + 37 * next(_reservations)) % 100
    for offset in range(100):
        domain = (start + offset) % 100 + 1
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.bind(('127.0.0.1', DOMAIN_PORT_BASE + domain))
            return domain, sock
        except OSError:
            sock.close()
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..100')


DISCOVERY_RANGES = ('localhost', 'subnet', 'system_default')


def discovery_env(reach: str = 'localhost', peers: str = '') -> dict:
    """
    Return the environment variables of DDS discovery for a graph on one or more machines.

    ``reach`` is ROS_AUTOMATIC_DISCOVERY_RANGE (localhost: this machine only; subnet: the
    machines on this one's networks), ``peers`` ROS_STATIC_PEERS (addresses reached even
    where multicast is not: ';'-separated). Beyond localhost, Fast DDS is held to UDP
    (FASTDDS_BUILTIN_TRANSPORTS): processes of two network namespaces on one host would
    otherwise pass their data through shared memory, as no two machines can.
    """
    if reach not in DISCOVERY_RANGES:
        raise ValueError(f'discovery range {reach!r}: one of {", ".join(DISCOVERY_RANGES)}')
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': reach.upper(), 'ROS_STATIC_PEERS': peers}
    if reach != 'localhost':
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    return env


#: Fast DDS's participant profile of a graph's processes (dds_profile_env)
DDS_PROFILE = Path(__file__).with_name('fastdds.xml')
#: the variables naming a Fast DDS profile file (Fast DDS 2, as Jazzy's, reads the first)
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def dds_profile_env(environ=None) -> dict:
    """
    Return the variable giving Fast DDS DDS_PROFILE, or nothing if ``environ`` names a profile.

    ``environ``: the environment the process will have (default: this one's). A profile of
    the user's own is theirs to tune and is left alone.
    """
    environ = os.environ if environ is None else environ
    if any(environ.get(name) for name in PROFILE_VARIABLES):
        return {}
    return {PROFILE_VARIABLES[0]: str(DDS_PROFILE)}


def node_env(domain: int, discovery: dict | None = None) -> dict:
    """
    Return the environment of a graph process: its domain, discovery and DDS profile.

    By default discovery is on localhost only; ``discovery`` (``discovery_env``) widens it.
    """
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1',
               **(discovery if discovery is not None else discovery_env()))
    env.update(dds_profile_env(env))
    return env


def executable(name: str) -> str:
    """Return a console script of this package: beside this interpreter, on PATH, or under lib/."""
    here = Path(sys.executable).parent / name
    if here.is_file():
        return str(here)
    found = shutil.which(name)
    if found:
        return found
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix) / 'lib' / 'omp_backstepping' / name
        if candidate.is_file():
            return str(candidate)
    raise FileNotFoundError(f'executable {name} not found (is omp_backstepping installed?)')


def die_with_parent() -> bool:
    """
    Have this process, if a managed one, get ORPHANED once the process that started it is gone.

    Returned: whether it is a managed one (started by a launcher, ManagedProcess), not one run on
    its own (ros2 run, ros2 launch). A node's process calls it first thing. The parent
    (PARENT_VARIABLE; removed here, so that a process this one starts is not taken for one of
    the parent's) is the kernel's: the signal comes when the thread that started this process
    ends (so the processes of a run are started from the main thread). A parent gone before
    this is seen as a parent other than the one named: this process ends at once, as the signal
    would have ended it.
    """
    parent = os.environ.pop(PARENT_VARIABLE, None)
    if parent is None:
        return False
    # an ignored or blocked signal is inherited across exec: a launcher started so (by a
    # shell's background job, a process shutting its rclpy down) must not make this one deaf
    signal.signal(ORPHANED, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {ORPHANED})
    parent_death_signal(ORPHANED)
    if os.getppid() != int(parent):
        os.kill(os.getpid(), ORPHANED)
    return True


class ManagedProcess:
    """
    A child process whose output is collected on a thread (and written to a log file).

    ``on_exit``, if given, is called (on that thread) as soon as the process has exited.
    ``forker`` (omp_ros.forkserver.Forker), if given, forks it, running ``module``'s main
    under ``argv``, instead of executing ``argv``.
    """

    def __init__(self, name: str, argv: list[str], env: dict, log: Path | None = None,
                 on_exit=None, forker=None, module: str | None = None):
        self.name, self.argv = name, argv
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._on_exit = on_exit
        env = {**env, PARENT_VARIABLE: str(os.getpid())}
        if forker is not None:
            self.proc = forker.start(module, argv, env)
        else:
            self.proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, text=True,
                                         stdin=subprocess.DEVNULL)
        self._log = open(log, 'w', encoding='utf-8') if log else None
        self._exited = os.pidfd_open(self.proc.pid)  # readable once the process has exited
        self._reader = threading.Thread(target=self._read, name=f'out-{name}', daemon=True)
        self._reader.start()
        self.stopped_by_us = False

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip('\n'))
            if self._log:
                self._log.write(line)
                self._log.flush()
        select.select([self._exited], [], [])  # its output ends as it exits: the exit itself
        os.close(self._exited)
        if self._on_exit is not None:
            self._on_exit()

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def output(self) -> str:
        with self._lock:
            return '\n'.join(self.lines)

    def stop(self, grace: float = GRACE) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, ``grace`` seconds apart; the exit status."""
        return stop_together([self], grace)[0]

    def _finish(self) -> int:
        """Collect the exited process's last output; its exit status."""
        code = self.proc.wait()
        self._reader.join(timeout=2.0)
        if self._log:
            self._log.close()
        return code


def stop_together(processes: list[ManagedProcess], grace: float = GRACE,
                  wait=None) -> list[int]:
    """
    Stop the processes at once, as ManagedProcess.stop stops one; their exit statuses.

    Each gets SIGINT; those alive ``grace`` seconds later SIGTERM, then SIGKILL: the stop
    takes as long as the slowest, not the sum of them. ``wait(done, timeout)``, if given,
    waits instead of a sleep (a supervisor spinning meanwhile, so that what the nodes say as
    they stop is taken, and none waits on it).
    """
    for process in processes:
        process.stopped_by_us = True
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in processes if p.proc.poll() is None]
        for process in alive:
            process.proc.send_signal(sig)
        deadline = time.monotonic() + grace
        if wait is not None:
            wait(lambda: all(p.proc.poll() is not None for p in alive), grace)
        for process in alive:
            try:
                process.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                continue
    return [process._finish() for process in processes]


def exit_now(status: int) -> NoReturn:
    """
    End the process with ``status`` at once: its exit handlers run, its output is flushed.

    For a process that has stopped (a node's, every node destroyed; the launcher's, its
    graph stopped, its own participant left as it is): the interpreter's own teardown at
    exit, module by module, and the middleware's static factories' (a fixed 0.1 s sleep among
    them) are skipped: 0.3 s or more of a stopping node's process, most of its stop. What
    the participant's teardown would have freed of the machine's shared memory, its segment,
    its launcher frees once the process has ended (remove_dead_segments); the launcher, and a
    node run on its own, free their own (release_shared_memory).
    """
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def release_shared_memory(folder: Path = SHARED_MEMORY) -> list[str]:
    """
    Remove the shared-memory segment of Fast DDS this process owns; its files' names.

    For a process about to end without its participant's teardown (exit_now) that no launcher
    outlives (the launcher itself, a node run on its own): the teardown would remove its
    segment (``fastrtps_<16 hex digits>`` and its lock file ``_el``, held open by this
    process). Each has a name of its own, never used again: left, every process's end kept some
    0.5 MB of memory until the machine restarted. Only segments whose lock this process holds
    open are touched; where the process's open files cannot be listed (no /proc), nothing is
    removed.
    """
    try:
        fds = os.listdir('/proc/self/fd')
    except OSError:
        return []
    removed = []
    for fd in fds:
        try:
            path = Path(os.readlink(f'/proc/self/fd/{fd}'))
        except OSError:  # closed meanwhile, or the listing's own
            continue
        if path.parent == folder and SEGMENT_LOCK.fullmatch(path.name):
            removed += _remove_segment(folder, path.name)
    return removed


def _remove_segment(folder: Path, lock: str) -> list[str]:
    """Remove the segment of the lock file ``lock`` in ``folder``, and that file; those gone."""
    removed = []
    for name in (lock[:-len('_el')], lock):
        try:
            (folder / name).unlink()
        except FileNotFoundError:
            continue
        removed.append(name)
    return removed


def segments(folder: Path = SHARED_MEMORY) -> set[str]:
    """Return the names of the Fast DDS segments' lock files in ``folder`` now."""
    try:
        return {name for name in os.listdir(folder) if SEGMENT_LOCK.fullmatch(name)}
    except OSError:  # no such folder: no shared memory to free
        return set()


def remove_dead_segments(before: set[str], folder: Path = SHARED_MEMORY) -> list[str]:
    """
    Remove the Fast DDS segments made since ``before`` whose process is gone; their names.

    A node's process ends without its participant's teardown (exit_now), which would have
    removed its segment: once the graph's processes have ended, their launcher does. Gone:
    no process holds its lock file locked (Fast DDS's own test of a dead segment), and it is
    older than SEGMENT_AGE. The ports (``fastrtps_port<N>``) stay: a port's number comes back
    with the next participant of the domain, whose peers may still hold the file open, so
    their count stays bounded. ``before``: segments(), before the graph started.
    """
    removed = []
    for lock in segments(folder) - before:
        try:
            fd = os.open(folder / lock, os.O_RDONLY)
        except OSError:  # removed meanwhile
            continue
        try:
            if time.time() - os.fstat(fd).st_mtime < SEGMENT_AGE:
                continue  # being made: its participant locks it next
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                continue  # its process lives
            removed += _remove_segment(folder, lock)
        finally:
            os.close(fd)
    return removed
