"""
The fork server: a run's node processes forked from one interpreter that imported them once.

Each node's process imports rclpy, numpy and its node's module before it does anything (0.4
to 0.6 s of CPU), and a graph's seven start at once on two cores. ``Forker`` starts one
server process (``serve``) that imports the modules of the run's nodes, and asks it for each
node's process (``Forker.start``): a fork of it that runs the node's ``main`` under the
command line, environment and output it is given, as its console script would run it. Each
is its own process and its own DDS participant: the server never initialises rclpy, so no
participant and none of its threads is in what the fork copies, only the imported modules.
(The tracing library the middleware loads, LTTng-UST, starts two threads that wait for a
session daemon; a fork has none, so a forked node is not traced: a node to trace is started
as its console script, as ``ros2 run`` and ``ros2 launch`` do.)

A node's process is forked twice, and the first fork ends at once: the node becomes a child
of the launcher, which is a child subreaper (prctl PR_SET_CHILD_SUBREAPER) while it spawns.
So the launcher collects its exit status (``AdoptedProcess``), and its parent-death signal
(omp_ros.processes.die_with_parent, asked for once it is the launcher's) comes with the
launcher's end, as for a process the launcher started itself. The server itself ends with
the launcher, or once the launcher has spawned its nodes (``Forker.close``).

Linux only (``Forker.available``); elsewhere each node's process is its console script.
"""

from __future__ import annotations

import atexit
import ctypes
import importlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
import weakref

from omp_control.parent_death import child_subreaper
from omp_ros.processes import die_with_parent, PARENT_VARIABLE

#: [bytes] the room for a node's command line (as /proc shows it) in its process's memory,
#: where the lines to come are not given
COMMAND_LINE_ROOM = 4096
REQUEST_BYTES = 1 << 20  # [bytes] the longest request (a command line and an environment)
REPARENT_WAIT = 1.0  # [s] wall: the longest a forked node waits to be the launcher's child
PID_BYTES = 4  # [bytes] a process id in the server's answer (little-endian, signed)
PR_SET_NAME = 15  # prctl(2): this process's (its thread's) name, as ps and top show it
TASK_NAME_BYTES = 15  # [bytes] the longest such name (the kernel's 16 with its NUL)
ARG_START, ARG_END = 48, 49  # proc(5): /proc/self/stat's fields, where the arguments are


class ForkServerGone(RuntimeError):
    """The fork server could not fork a node: it ended (killed), or prctl refused a subreaper."""


class Forker:
    """
    The launcher's end of a fork server of ``modules`` (the nodes' modules, each with ``main``).

    ``env``: the server's environment (the graph's, naming this process its parent);
    ``lines``: the command lines (argv) of the nodes it will fork, so that the longest is
    shown whole (by default: up to COMMAND_LINE_ROOM bytes).
    """

    def __init__(self, modules: list[str], env: dict, lines: list[list[str]] = ()):
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._sock = ours
        code = 'import sys; del sys.path[0]; from omp_ros.forkserver import serve; serve()'
        # the script's folder (here: the working directory) is not on a console script's path;
        # the last argument is the room the nodes' command lines take in the process's memory
        head = [sys.executable, '-c', code, str(theirs.fileno()), *modules]
        used = len(command_line(head[1:]))
        room = max((len(command_line(line)) for line in lines), default=used + COMMAND_LINE_ROOM)
        self._server = subprocess.Popen(
            [*head, ' ' * max(0, room - used - 1)], env=env, pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL)
        theirs.close()

    @staticmethod
    def available() -> bool:
        """Whether node processes can be forked so here (Linux: a subreaper, pidfds)."""
        return sys.platform.startswith('linux') and hasattr(os, 'pidfd_open')

    def start(self, module: str, argv: list[str], env: dict) -> AdoptedProcess:
        """
        Fork a process running ``module``'s main, a child of this process, its output piped.

        ``argv``: its sys.argv (the console script's path first); ``env``: its environment.
        ForkServerGone if the server could not fork it (ended, or no subreaper here).
        """
        request = json.dumps({'module': module, 'argv': argv, 'env': env}).encode()
        read, write = os.pipe()  # its standard output and error
        try:
            with child_subreaper():  # the first fork ends before the answer: the node is ours
                socket.send_fds(self._sock, [request], [write])
                answer = self._sock.recv(PID_BYTES)
            if len(answer) != PID_BYTES:
                raise ForkServerGone(f'the fork server ended (status {self._server.wait()}) '
                                     f'before it forked {module}')
        except OSError as err:  # the server gone, or no subreaper here
            os.close(read)
            raise ForkServerGone(f'the fork server could not fork {module} ({err})') from err
        except BaseException:
            os.close(read)
            raise
        finally:
            os.close(write)
        pid = int.from_bytes(answer, 'little', signed=True)
        return AdoptedProcess(pid, open(read, encoding='utf-8', errors='replace'))

    def close(self) -> int:
        """End the server (it ends once its socket is closed); its exit status."""
        self._sock.close()
        try:
            return self._server.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._server.kill()
            return self._server.wait()


class AdoptedProcess:
    """
    A child process that subprocess did not start (a forked node): the part of Popen used here.

    ``stdout``: the read end of its output, as text. Its end is waited for on a pidfd.
    """

    def __init__(self, pid: int, stdout):
        self.pid, self.stdout, self.args = pid, stdout, [str(pid)]
        self.returncode: int | None = None
        self._pidfd = os.pidfd_open(pid)  # readable once it has ended, until this is gone
        weakref.finalize(self, os.close, self._pidfd)
        self._lock = threading.Lock()

    def poll(self) -> int | None:
        """Return the exit status (negative: the signal) if it has ended, else None."""
        with self._lock:
            if self.returncode is None:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
                if pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
            return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for its end; its exit status. subprocess.TimeoutExpired after ``timeout`` [s]."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while (code := self.poll()) is None:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                raise subprocess.TimeoutExpired(self.args, timeout)
            select.select([self._pidfd], [], [], left)
        return code

    def send_signal(self, sig: int) -> None:
        """Send ``sig``, unless it has ended (and been waited for) already."""
        if self.poll() is None:
            os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def serve() -> None:
    """
    Run the server's process: import the modules, then fork a node for each request in turn.

    Its arguments: the socket's file descriptor, then the modules. It ends when the socket is
    closed, or with its parent (SIGTERM, die_with_parent). A module it cannot import is left
    to the node's process to import again, so that its error is that process's output.
    """
    die_with_parent()  # the server is a managed process too
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the launcher's and the nodes'
    with socket.socket(fileno=int(sys.argv[1])) as sock:
        for module in sys.argv[2:-1]:  # the last: the room for the nodes' command lines
            try:
                importlib.import_module(module)
            except BaseException:  # noqa: B036: the node's own process raises it again
                pass
        _serve(sock)


def _serve(sock: socket.socket) -> None:
    """Fork a node for each request on ``sock``, in turn, until it is closed."""
    while True:
        try:
            request, fds, _, _ = socket.recv_fds(sock, REQUEST_BYTES, 1)
        except OSError:
            return
        if not request:
            return  # the launcher closed its end
        try:
            sock.send(_fork(json.loads(request), fds[0], sock).to_bytes(
                PID_BYTES, 'little', signed=True))
        except OSError:
            return
        finally:
            for fd in fds:
                os.close(fd)


def _fork(request: dict, output: int, sock: socket.socket) -> int:
    """Fork the node of ``request`` twice over; its process id once the first fork has ended."""
    read_pid, write_pid = os.pipe()
    first = os.fork()
    if first == 0:  # ends once it has forked the node
        os.close(read_pid)
        node = os.fork()
        if node == 0:
            os.close(write_pid)
            _run_node(request, output, sock)
        os.write(write_pid, node.to_bytes(PID_BYTES, 'little', signed=True))
        os._exit(0)
    os.close(write_pid)
    with os.fdopen(read_pid, 'rb') as fh:
        node = int.from_bytes(fh.read(PID_BYTES), 'little', signed=True)
    os.waitpid(first, 0)  # ended: the node is the launcher's child now
    return node


def _run_node(request: dict, output: int, sock: socket.socket) -> None:
    """
    In the node's process: its output, environment and command line, then its main; never returns.

    It ends as the interpreter would end on what main did: its return or SystemExit's code,
    1 with the traceback of an exception, the signal of a KeyboardInterrupt (SIGINT).
    """
    status, interrupted = 1, False
    try:
        sock.close()
        for fd in (1, 2):
            os.dup2(output, fd)
        os.close(output)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        os.environ.clear()
        os.environ.update(request['env'])
        sys.argv = request['argv']
        # ps, top and pgrep show it as its console script's process
        _name_process(os.path.basename(sys.argv[0]), command_line(sys.argv))
        signal.signal(signal.SIGINT, signal.default_int_handler)
        # the first fork's end makes the launcher this one's parent; die_with_parent checks it
        parent, deadline = os.environ.get(PARENT_VARIABLE), time.monotonic() + REPARENT_WAIT
        while parent and os.getppid() != int(parent) and time.monotonic() < deadline:
            time.sleep(0.001)
        status = _exit_status(importlib.import_module(request['module']).main())
    except SystemExit as stop:
        status = _exit_status(stop.code)
    except BaseException as err:  # noqa: B036: as the interpreter ends on it
        traceback.print_exc()
        interrupted = isinstance(err, KeyboardInterrupt)
    finally:
        try:
            atexit._run_exitfuncs()
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            if interrupted:  # the interpreter ends so, for its parent to see the signal
                signal.signal(signal.SIGINT, signal.SIG_DFL)
                os.kill(os.getpid(), signal.SIGINT)
            os._exit(status)


def command_line(argv: list[str]) -> bytes:
    """
    Return the command line /proc shows for a console script run with ``argv``.

    The interpreter first, as the script's first line has the kernel run it: each argument
    with its NUL.
    """
    return b''.join(arg.encode() + b'\0' for arg in [sys.executable, *argv])


def _name_process(name: str, line: bytes) -> None:
    """
    Give this process ``name`` (prctl PR_SET_NAME: its first 15 bytes) and ``line``, as shown.

    The command line /proc shows is the memory the process's arguments were given in (the
    server's, the last of them the room for the longest node's): ``line`` is written over it
    where it fits, NUL-padded, so that a node's shorter line ends in NULs (an argument list
    read from it, psutil's, ends in empty strings). Either left as it was where the kernel
    refuses.
    """
    try:
        ctypes.CDLL(None).prctl(PR_SET_NAME, name.encode()[:TASK_NAME_BYTES], 0, 0, 0)
    except AttributeError:  # no prctl: not Linux
        return
    try:
        with open('/proc/self/stat', 'rb') as fh:
            fields = fh.read().rpartition(b')')[2].split()
        start, end = int(fields[ARG_START - 3]), int(fields[ARG_END - 3])
        if len(line) <= end - start:
            with open('/proc/self/mem', 'r+b', buffering=0) as mem:
                mem.seek(start)
                mem.write(line.ljust(end - start, b'\0'))
    except (OSError, ValueError, IndexError):
        pass


def _exit_status(code) -> int:
    """Return the process's exit status for ``code``, as the interpreter's SystemExit does."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1
