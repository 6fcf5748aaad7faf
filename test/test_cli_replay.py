"""
omp-replay's careless inputs: a rate too slow to wait out, subscribers that never come, Ctrl-C.

A rate whose waits overflow is refused in one line; a replay waits for its ``--subscribers``
a bounded time, then publishes nothing and says which topic lacked them (exit 1); an
interrupted replay says how much it published and exits 130, unless it loops (which only
Ctrl-C ends: 0).
"""

import signal
import subprocess

from helpers import BAG_TOPICS, Probe, run, wait_until, write_bag
from omp_cli import replay
from omp_ros import qos
from omp_ros import replay as replayer
from omp_ros.processes import executable, node_env
import pytest
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.nodes  # omp-replay over DDS

N = 40  # [messages] of the bag, 75 ms apart


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp('bag') / 'bag with spaces'
    write_bag(folder, N)
    return folder


@pytest.mark.parametrize('rate', ['1e-300', '1e-4', '0.0009', '-1', 'nan'])
def test_a_rate_below_the_slowest_is_refused_in_one_line(bag, rate):
    code, _, err = run(replay.main, [str(bag), '--rate', rate])
    assert code == 2 and err.count('\n') == 1
    assert err.startswith('omp-replay: error: argument --rate: '), err


def test_subscribers_that_never_come_end_the_wait_publishing_nothing(
        bag, domain, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setattr(replayer, 'SUBSCRIBERS_WAIT', 0.5)  # [s]
    assert replay.main([str(bag), '--subscribers', '1000000', '--delay', '0']) == 1
    err = capsys.readouterr().err
    assert err.count('\n') == 1, err
    assert err.startswith('omp-replay: error: --subscribers: after 0.5 s '), err
    assert 'has matched 0 of 1000000 subscribers; published nothing' in err


@pytest.mark.parametrize('loop, code, says', [
    (False, 130, 'omp-replay: interrupted: published '),
    (True, 0, 'omp-replay: published ')])
def test_ctrl_c_says_what_was_published_and_exits_130_unless_it_loops(
        bag, domain, loop, code, says):
    probe = Probe(domain)
    try:
        box = probe.collect(JointState, BAG_TOPICS[0], qos.RELIABLE)
        proc = subprocess.Popen(
            [executable('omp-replay'), str(bag), '--topics', BAG_TOPICS[0], '--rate', '0.05',
             '--subscribers', '1', '--delay', '0', *(['--loop'] if loop else [])],
            env=node_env(domain), stderr=subprocess.PIPE, text=True)
        try:
            wait_until(lambda: box, 30.0, 'the first replayed message')
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30)
        finally:
            proc.kill()
            proc.wait()
    finally:
        probe.close()
    assert proc.returncode == code, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(says), err
    if not loop:
        assert f' of {len(range(0, N, 3))} messages in ' in lines[0]
