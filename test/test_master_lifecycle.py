"""
The master as a lifecycle (managed) node: master.managed.

Unconfigured and inactive it answers every period with the controlled stop (0 V at rest);
active, the law drives; deactivated, the controlled stop again. Over DDS, ~/change_state and
~/get_state move it and tell its state, as omp-launch uses them; a transition its state has
not is refused (success false), and it stays in that state, running.
"""

from __future__ import annotations

import time

from helpers import drain, EXPERIMENT, in_process, PAPER, wait_until
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from numpy.testing import assert_allclose
from omp_cli import launch
from omp_control.config import load_config, write_parameters
from omp_control.master import BacksteppingMaster
from omp_control.model import wheel_rates
from omp_nodes.backstepping_master import INACTIVE, MasterNode
from omp_ros import qos, topics
from omp_ros.msgs import odometry, stamp_ns
import pytest
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.nodes  # rclpy nodes on a private domain

S = 1_000_000_000
T = 1_000_000  # [ns] paper_circle.yaml's period


def moving(k: int):
    """Return the pose and twist of period k: at the start pose, moving at 1 cm/s along y."""
    return (0.35, -0.03 + 0.01 * k * T / S, 1.761), (0.0, 0.01, 0.0)


def answer(node, out, k: int) -> tuple[list[float], list[str]]:
    """Feed period k's odometry; the command and the diagnostics it answers with."""
    pose, twist = moving(k)
    node.on_odom(odometry(S + k * T, pose, twist))
    (cmd,) = drain(out, topics.COMMANDS)
    return list(cmd.effort), [m.status[0].message for m in drain(out, topics.DIAGNOSTICS)]


def test_it_drives_only_while_active_and_stops_under_control_otherwise(tmp_path, domain):
    core = BacksteppingMaster(load_config(PAPER))  # what the master runs, period by period
    with in_process(MasterNode, tmp_path, domain, {'master.managed': True},
                    config=(PAPER,)) as (node, out):
        assert node._state_machine.current_state[1] == 'unconfigured'
        expected = []
        said = []
        for k, step in enumerate(['stop', 'configure', 'stop', 'activate', 'drive', 'drive',
                                  'deactivate', 'stop', 'stop']):
            if step in ('configure', 'activate', 'deactivate'):
                getattr(node, f'trigger_{step}')()
                continue
            pose, twist = moving(k)
            if step == 'drive':
                want = core.from_pose(k * T / S, pose, twist)
            else:
                want = core.stopped(INACTIVE, wheel_rates(pose[2], *twist, core.cfg.platform))
            expected.append(want.command)
            command, diagnostics = answer(node, out, k)
            assert_allclose(command, want.command, rtol=0, atol=1e-12, err_msg=f'{k}: {step}')
            said += diagnostics
        assert said == [f'stopped: {INACTIVE}', 'driving', f'stopped: {INACTIVE}']
        assert any(abs(u) > 0.0 for u in expected[4]), 'braking against its motion'
        assert node._state_machine.current_state[1] == 'inactive'


def test_without_master_managed_it_is_active_from_the_start(tmp_path, domain):
    core = BacksteppingMaster(load_config(PAPER))
    with in_process(MasterNode, tmp_path, domain, config=(PAPER,)) as (node, out):
        assert node._state_machine.current_state[1] == 'active'
        command, said = answer(node, out, 0)
        assert_allclose(command, core.from_pose(0.0, *moving(0)).command, rtol=0, atol=1e-12)
        assert said == []  # driving from the first period: no stop to report


UNKNOWN = 97  # a transition id no state has: refused, the state kept


def call(client, request):
    """Return the answer of the service ``client`` calls to ``request``."""
    future = client.call_async(request)
    wait_until(future.done, 10.0, 'an answer')
    return future.result()


def linked(change, get, timeout: float = 30.0) -> None:
    """
    Wait until the master's ~/change_state and ~/get_state each answer this probe.

    A service's reply writer may be matched to a client after its request reader was (as
    omp_ros.supervisor knows): an answer sent meanwhile is lost. So each is asked what changes
    nothing (its state; a transition no state has) until it answers.
    """
    wait_until(lambda: change.service_is_ready() and get.service_is_ready(), timeout, 'services')
    deadline = time.monotonic() + timeout
    for client, request in ((get, GetState.Request()),
                            (change, ChangeState.Request(transition=Transition(id=UNKNOWN)))):
        while not _answered(client.call_async(request)):
            if time.monotonic() > deadline:
                raise AssertionError(f'no answer of {client.srv_name} after {timeout} s')


def _answered(future, wait: float = 1.0) -> bool:
    """Whether ``future`` is done within ``wait`` [s] of wall time."""
    try:
        wait_until(future.done, wait, 'an answer')
    except AssertionError:
        return False
    return True


def test_change_state_moves_it_over_dds_and_get_state_tells(start_node, probe, tmp_path):
    write_parameters(tmp_path / 'managed.yaml', {'master.managed': True,
                                                 'master.error_source': 'odometry'})
    start_node('backstepping_master', config=(PAPER, tmp_path / 'managed.yaml'))
    node = probe.node
    change = node.create_client(ChangeState, '/backstepping_master/change_state')
    get = node.create_client(GetState, '/backstepping_master/get_state')
    odom = probe.publisher(Odometry, topics.WHEEL_ODOM, qos.RELIABLE)
    commands = probe.collect(JointState, topics.COMMANDS, qos.RELIABLE)
    linked(change, get)
    probe.wait_for_subscribers(odom)

    def state() -> int:
        return call(get, GetState.Request()).current_state.id

    def command_of(k: int) -> list[float]:
        pose, twist = moving(k)
        probe.exchange(odom, odometry(S + k * T, pose, twist), commands,
                       lambda box: any(stamp_ns(m.header.stamp) == S + k * T for m in box))
        return next(list(m.effort) for m in commands if stamp_ns(m.header.stamp) == S + k * T)

    assert state() == State.PRIMARY_STATE_UNCONFIGURED
    for transition, then in ((Transition.TRANSITION_CONFIGURE, State.PRIMARY_STATE_INACTIVE),
                             (Transition.TRANSITION_ACTIVATE, State.PRIMARY_STATE_ACTIVE),
                             (Transition.TRANSITION_DEACTIVATE, State.PRIMARY_STATE_INACTIVE)):
        if transition == Transition.TRANSITION_DEACTIVATE:
            driving = command_of(1)
        assert call(change, ChangeState.Request(transition=Transition(id=transition))).success
        assert state() == then
    stopping = command_of(2)
    core = BacksteppingMaster(load_config(PAPER))
    pose, twist = moving(1)
    assert_allclose(driving, core.from_pose(T / S, pose, twist).command, rtol=0, atol=1e-12)
    pose, twist = moving(2)
    assert_allclose(stopping, core.stopped(INACTIVE, wheel_rates(
        pose[2], *twist, core.cfg.platform)).command, rtol=0, atol=1e-12)


@pytest.mark.parametrize('taken, refused, then', [
    ((), Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_CONFIGURE),  # unconfigured
    ((), Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_CONFIGURE),
    ((Transition.TRANSITION_CONFIGURE,), Transition.TRANSITION_CONFIGURE,  # inactive
     Transition.TRANSITION_ACTIVATE),
    ((Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE), 99,  # active; no such
     Transition.TRANSITION_DEACTIVATE),
])
def test_a_transition_its_state_has_not_is_refused_and_the_master_stays_in_it(
        start_node, probe, tmp_path, taken, refused, then):
    """Refused (success false), the state kept, the process on: the next one taken as ever."""
    write_parameters(tmp_path / 'managed.yaml', {'master.managed': True,
                                                 'master.error_source': 'odometry'})
    proc = start_node('backstepping_master', config=(PAPER, tmp_path / 'managed.yaml'))
    change = probe.node.create_client(ChangeState, '/backstepping_master/change_state')
    get = probe.node.create_client(GetState, '/backstepping_master/get_state')
    linked(change, get)
    for transition in taken:
        assert call(change, ChangeState.Request(transition=Transition(id=transition))).success
    state = call(get, GetState.Request()).current_state.id
    assert not call(change, ChangeState.Request(transition=Transition(id=refused))).success
    assert call(get, GetState.Request()).current_state.id == state
    assert proc.returncode is None, proc.output()[-2000:]
    assert call(change, ChangeState.Request(transition=Transition(id=then))).success
    assert call(get, GetState.Request()).current_state.id != state
    assert f'transition {refused} refused' in proc.output()


class Interrupted(launch.GraphRun):
    """The graph run, Ctrl-C'd once a second of sim time has run."""

    def run_to_end(self, wall_timeout, progress=None):
        self.spin_until(lambda: self.sim_time >= 1.0, 60.0, None)
        raise KeyboardInterrupt


@pytest.mark.parametrize('interrupt', [False, True])
def test_omp_launch_activates_the_master_and_deactivates_it_first_on_stop(
        tmp_path, monkeypatch, capsys, interrupt):
    """Activated before the plant starts, deactivated before any node is stopped."""
    if interrupt:
        monkeypatch.setattr(launch, 'GraphRun', Interrupted)
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration',
                        '30' if interrupt else '1', '--record', str(out)])
    assert code == (130 if interrupt else 0), capsys.readouterr().err
    log = (out / 'logs' / 'backstepping_master.log').read_text()
    active = log.index('active: the law drives')
    assert log.index(f'deactivated: the controlled stop ({INACTIVE})') > active
    assert log.count('active: the law drives') == 1


class AnswersLost(launch.GraphRun):
    """The graph run whose every lifecycle transition's answer is lost (taken all the same)."""

    asked: list[int] = []

    def change_master_state(self, transition, timeout, each=None, answer_wait=None):
        AnswersLost.asked.append(transition)
        super().change_master_state(transition, timeout, each, answer_wait)
        return False  # as when the answer never came


def test_omp_launch_takes_a_transition_whose_answer_was_lost_from_the_masters_state(
        tmp_path, monkeypatch, capsys):
    """Configure and activate are each asked once: the master's state says what was taken."""
    AnswersLost.asked.clear()
    monkeypatch.setattr(launch, 'GraphRun', AnswersLost)
    out = tmp_path / 'run'
    code = launch.main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '1',
                        '--record', str(out)])
    assert code == 0, capsys.readouterr().err
    assert AnswersLost.asked == [Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE,
                                 Transition.TRANSITION_DEACTIVATE]
    log = (out / 'logs' / 'backstepping_master.log').read_text()
    assert log.count('active: the law drives') == 1 and 'Traceback' not in log
