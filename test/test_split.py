"""
The graph across two machines: two network namespaces joined by a veth pair.

The paper's master and slaves were separate boards. Here the platform side (plant_sim and
the three servos) and the base station (detector, compass, master, recorder) each run in a
network namespace of its own, with loopback and one end of a veth pair (10.231.0.1 and .2):
nothing but that link joins them, so they discover each other over it (discovery range
subnet) or not at all. Each side is its own omp-launch process with --nodes; the lockstep
result equals the one-machine run's (which equals the components': test_graph.py).
"""

from contextlib import contextmanager
from itertools import count
import os
import shutil
import subprocess
import sys
import time

from helpers import EXPERIMENT, PAPER
import numpy as np
from numpy.testing import assert_allclose
from omp_cli.launch import main as launch_main
from omp_control.config import config_from_parameters, read_parameters, write_parameters
from omp_ros.processes import reserve_domain_id
from omp_ros.recorded import trajectory_from_bag
from omp_sim.components import simulate_components
import pytest

PLATFORM = 'plant_sim,wheel_servo_1,wheel_servo_2,wheel_servo_3'
BASE = 'line_detector,compass,backstepping_master,bag_recorder'
DURATION = 5.0  # [s] of sim time


def namespaces_allowed() -> bool:
    """Whether this machine lets the test make network namespaces and a veth pair."""
    if not all(shutil.which(t) for t in ('unshare', 'nsenter', 'ip')) or os.geteuid() != 0:
        return False
    # named for this process: two test workers probing at once must not take each other's
    # link for a refusal (their split tests were skipped so)
    name = f'omp_p{os.getpid()}'
    probe = subprocess.run(['ip', 'link', 'add', name, 'type', 'veth', 'peer', 'name',
                            f'omp_q{os.getpid()}'], capture_output=True)
    if probe.returncode != 0:
        return False
    subprocess.run(['ip', 'link', 'del', name], capture_output=True)
    return True


_PAIRS = count()  # the veth pairs this process made: their names while in the shared namespace


@contextmanager
def two_machines():
    """
    Yield the pids holding two network namespaces joined by a veth pair, then end them.

    The pair's ends are omp_a (the first namespace, 10.231.0.1/24) and omp_b (the second,
    10.231.0.2/24); made under names of this process and call, since the namespace they are
    made in is every test worker's.
    """
    holders = [subprocess.Popen(['unshare', '-n', 'sleep', '600']) for _ in range(2)]
    try:
        for proc in holders:  # wait until each has its namespace
            own = os.readlink('/proc/self/ns/net')
            while os.readlink(f'/proc/{proc.pid}/ns/net') == own:
                time.sleep(0.01)
        pair = next(_PAIRS)
        made = [f'omp{os.getpid()}{side}{pair}' for side in 'ab']  # at most 15 characters
        subprocess.run(['ip', 'link', 'add', made[0], 'type', 'veth', 'peer', 'name', made[1]],
                       check=True)
        for name, end, proc, address in zip(made, ('omp_a', 'omp_b'), holders,
                                            ('10.231.0.1/24', '10.231.0.2/24')):
            subprocess.run(['ip', 'link', 'set', name, 'netns', str(proc.pid)], check=True)
            subprocess.run(['nsenter', '-t', str(proc.pid), '-n', 'sh', '-c',
                            f'ip link set {name} name {end} && ip link set lo up && '
                            f'ip addr add {address} dev {end} && ip link set {end} up'],
                           check=True)
        yield [p.pid for p in holders]
    finally:
        for proc in holders:  # the veth pair goes with its namespaces
            proc.kill()
            proc.wait()


@pytest.mark.nodes  # node processes over DDS
@pytest.mark.slow  # two graph halves over a link
@pytest.mark.skipif(not namespaces_allowed(), reason='no network namespaces on this machine')
def test_the_graph_split_over_a_veth_link_equals_the_one_machine_run(tmp_path):
    overrides = {'simulation.duration': DURATION}
    write_parameters(tmp_path / 'run.yaml', overrides)
    files = [str(PAPER), str(EXPERIMENT), str(tmp_path / 'run.yaml')]
    cfg = config_from_parameters({**read_parameters(files), **overrides})
    domain, lock = reserve_domain_id()
    config = [a for f in files for a in ('--config', f)]
    common = [*config, '--domain', str(domain), '--discovery', 'subnet']
    with two_machines() as (base, platform):
        sides = {
            'base station': (base, ['--nodes', BASE, '--record', str(tmp_path / 'run')]),
            'platform': (platform, ['--nodes', PLATFORM, '--recorded-elsewhere']),
        }
        procs = {
            name: subprocess.Popen(
                ['nsenter', '-t', str(pid), '-n', sys.executable, '-m', 'omp_cli.launch',
                 *common, *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for name, (pid, extra) in sides.items()}
        outputs = {name: p.communicate(timeout=240)[0] for name, p in procs.items()}
    lock.close()
    for name, p in procs.items():
        assert p.returncode == 0, f'{name}:\n{outputs[name][-3000:]}'
    split = trajectory_from_bag(tmp_path / 'run' / 'bag', cfg)
    # the one-machine lockstep graph equals the components to 1e-9 (test_graph.py)
    one_machine = simulate_components(cfg)
    n = len(one_machine.t)
    assert len(split.t) >= n
    for name in ('x', 'y', 'theta', 'u1', 'u2', 'u3', 's_est'):
        assert_allclose(split.columns[name][:n], one_machine.columns[name], rtol=0, atol=1e-9,
                        err_msg=name)
    assert np.abs(split.columns['e_x'][-10:]).max() < 5e-3  # it drove the circle


@pytest.mark.parametrize('options, field', [
    (['--nodes', 'plant_sim,lidar', '--domain', '3', '--no-record'], 'argument --nodes'),
    (['--nodes', 'plant_sim', '--no-record'], '--domain'),
    (['--nodes', 'plant_sim', '--domain', '3'], '--record'),
    (['--nodes', 'bag_recorder', '--domain', '3', '--recorded-elsewhere'], '--nodes'),
    (['--recorded-elsewhere'], '--recorded-elsewhere'),
    (['--nodes', 'plant_sim', '--domain', '102', '--no-record'], 'argument --domain'),
    (['--discovery', 'internet', '--no-record'], 'argument --discovery'),
])
def test_a_split_its_options_cannot_make_is_one_line_exit_2(options, field, capsys):
    try:
        code = launch_main(['--config', str(PAPER), *options])
    except SystemExit as usage:  # argparse's own errors
        code = usage.code
    lines = capsys.readouterr().err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f'omp-launch: error: {field}')
