"""
launch_testing-style fixtures: node processes on a private ROS domain, and a probe node.

``domain`` holds a ROS_DOMAIN_ID for the test; ``start_node`` starts a console script as its
own process on it (output collected, stopped at the end with SIGINT -> SIGTERM -> SIGKILL,
and its exit status checked to be 0 unless the test took it); ``probe`` is an rclpy node of
the test's own context on the same domain, to publish scripted inputs and await outputs.
"""

from __future__ import annotations

from helpers import PAPER, Probe
from omp_ros.processes import executable, ManagedProcess, node_env, reserve_domain_id
import pytest


@pytest.fixture
def domain():
    number, sock = reserve_domain_id()
    yield number
    sock.close()


@pytest.fixture
def start_node(domain, tmp_path):
    started: list[ManagedProcess] = []

    def start(
        exe: str, *ros_args: str, config=(PAPER,), name: str | None = None
    ) -> ManagedProcess:
        argv = [executable(exe), '--ros-args']
        for f in config:
            argv += ['--params-file', str(f)]
        argv += list(ros_args)
        proc = ManagedProcess(name or exe, argv, node_env(domain), tmp_path / f'{name or exe}.log')
        started.append(proc)
        return proc

    yield start
    failures = []
    for proc in started:
        if proc.returncode is None or not proc.stopped_by_us:
            code = proc.stop()
            if code != 0:
                failures.append(f'{proc.name} exited with {code}:\n{proc.output()[-2000:]}')
    assert not failures, '\n'.join(failures)


@pytest.fixture
def probe(domain):
    p = Probe(domain)
    yield p
    p.close()
