"""
The link drops: the veth link of the split graph (test_split.py) taken down mid-run.

Realtime at rate 1 (and once in lockstep).

The platform side runs a recorder of its own (what the plant applied, on the platform's
clock); the base station's omp-launch records the run. Checked: no wheel keeps a voltage
longer than the servos' stale limit after its last command, at the plant; the master says
the stale inputs on /diagnostics; once the link is back the graph follows the line again on
its own, its commands within the supply; the base's summary lists each outage; its bag keeps
what came, each gap shown by omp-bag-info; no period recorded twice.
"""

from contextlib import contextmanager
import json
from pathlib import Path
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from helpers import EXPERIMENT, PAPER, REPO
from nav_msgs.msg import Odometry
import numpy as np
from omp_bag.info import bag_info
from omp_bag.reader import BagReader
from omp_control.config import config_from_parameters, load_config, write_parameters
from omp_ros import topics
from omp_ros.msgs import stamp_ns
from omp_ros.processes import discovery_env, executable, node_env, reserve_domain_id
from omp_ros.recorded import trajectory_from_bag
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from test_split import BASE, namespaces_allowed, PLATFORM, two_machines

CFG = load_config([PAPER, EXPERIMENT])
CFG_60 = config_from_parameters({**CFG.params, 'simulation.duration': 60.0})
PERIOD = CFG.period  # [s] 75 ms
STALE = CFG.params['servo.stale_periods'] * PERIOD  # [s] the servos' watchdog
S = 1e9  # [ns] a second
RECOVERY = 2.0  # [s] wall: longest the link's return takes DDS to carry messages again
FOLLOWING = 0.005  # [m] |e_x|, |e_y| the master measures once it follows the line again
RESUME_STEP = 1.0  # [V] the largest change of a wheel's command from a period to the next, back
# [s] how much shorter than the drop an outage may look: the last /clock samples of the drop
# the link carries on its return, the switch's own reading of the clock
SLACK = 0.1

pytestmark = [
    pytest.mark.nodes, pytest.mark.slow,
    pytest.mark.skipif(not namespaces_allowed(), reason='needs root: network namespaces, veth')]


def link(pid: int, state: str) -> None:
    subprocess.run(['nsenter', '-t', str(pid), '-n', 'ip', 'link', 'set', 'omp_b', state],
                   check=True)


@contextmanager
def split_run(tmp_path: Path, duration: float, mode: str = 'realtime',
              drops: tuple[tuple[float, float], ...] = ()):
    """
    Start the split graph; yield (platform pid, a function waiting for its start, drops).

    ``drops``: (start, length) [s] of each time the link goes down, switched by
    test/link_switch.py: the first once the platform's clock reaches its start (sim time of
    the run), each length and each wait between two drops in wall time, as a link's faults
    come; ``drops`` yielded is filled on leaving with the drops as the platform's clock saw
    them when the link went down and up [s of the run's sim time] (a starved plant runs
    behind the wall clock, and its sim time is what the outages are measured in). On
    leaving, wait for both sides; the result in ``tmp_path``: run/ (the base's run folder),
    platform_bag/, and base.out, platform.out, base.rc, platform.rc.
    """
    write_parameters(tmp_path / 'run.yaml', {'simulation.duration': duration, 'run.mode': mode})
    files = [str(PAPER), str(EXPERIMENT), str(tmp_path / 'run.yaml')]
    domain, lock = reserve_domain_id()
    common = [a for f in files for a in ('--config', f)]
    common += ['--domain', str(domain), '--discovery', 'subnet']
    env = {**node_env(domain, discovery_env('subnet')), 'PYTHONPATH': str(REPO)}
    with two_machines() as (base, platform):
        recorder = subprocess.Popen(
            ['nsenter', '-t', str(platform), '-n', executable('bag_recorder'), '--ros-args',
             *[a for f in files for a in ('--params-file', f)],
             '-p', f'bag.folder:={tmp_path / "platform_bag"}', '-r', '__node:=platform_recorder'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        start = round(CFG.params['run.clock_start'] * S)
        switches = [f'{start + round(drops[0][0] * S)}:down'] if drops else []
        for k, (at, length) in enumerate(drops):  # each wait after the first: wall time
            switches += [*([f'+{at - drops[k - 1][0] - drops[k - 1][1]}:down'] if k else []),
                         f'+{length}:up']
        switch = subprocess.Popen(
            ['nsenter', '-t', str(platform), '-n', sys.executable, str(REPO / 'test' /
             'link_switch.py'), 'omp_b', *switches], env=env, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True) if drops else None
        measured = []
        sides = {'base': (base, ['--nodes', BASE, '--record', str(tmp_path / 'run')]),
                 'platform': (platform, ['--nodes', PLATFORM, '--recorded-elsewhere'])}
        procs = {name: subprocess.Popen(
            ['nsenter', '-t', str(pid), '-n', sys.executable, '-m', 'omp_cli.launch',
             *common, *extra], stdout=open(tmp_path / f'{name}.out', 'w'),
            stderr=subprocess.STDOUT, env=env, cwd=REPO) for name, (pid, extra) in sides.items()}

        def started() -> None:
            """Wait until the platform's clock runs (its recorder writes past the header)."""
            deadline = time.monotonic() + 120
            mcap = tmp_path / 'platform_bag' / 'platform_bag_0.mcap'
            while not (mcap.is_file() and mcap.stat().st_size > 20_000):
                assert time.monotonic() < deadline, 'the run did not start'
                assert all(p.poll() is None for p in procs.values()), 'a side ended early'
                time.sleep(0.05)

        try:
            yield platform, started, measured
            if switch is not None:
                # it ends after its last switch, or with the sides if they end before
                while switch.poll() is None and any(p.poll() is None for p in procs.values()):
                    time.sleep(0.1)
                if switch.poll() is None:
                    switch.kill()
                said = switch.communicate()[0]
                (tmp_path / 'switch.out').write_text(said)
                assert switch.returncode == 0, (
                    said, (tmp_path / 'base.out').read_text()[-3000:])
                stamps = [(int(line.split()[1]) - start) / S for line in said.splitlines()]
                measured += [(a, b - a) for a, b in zip(stamps[::2], stamps[1::2])]
            for name, p in procs.items():
                (tmp_path / f'{name}.rc').write_text(str(p.wait(timeout=240)))
        finally:
            for p in [*procs.values(), *([switch] if switch is not None else [])]:
                if p.poll() is None:
                    p.kill()
            recorder.send_signal(2)
            recorder.wait(timeout=30)
            lock.close()


def messages(bag: Path, topic: str, kind) -> list[tuple[int, object]]:
    """(log time, message) of every message on ``topic``."""
    return [(m.log_time, deserialize_message(m.data, kind))
            for m in BagReader(bag).messages() if m.topic == topic]


def check_run(tmp_path: Path, outages: list[tuple[float, float]]) -> dict:
    """
    Check what every outage test holds; return the figures measured.

    ``outages``: the link's drops (start, length) [s of the run's sim time, the platform's
    clock], the time the summary's outages and the bag's gaps are measured in.
    """
    for side in ('base', 'platform'):
        out = (tmp_path / f'{side}.out').read_text()
        assert 'exited with status' not in out, out[-3000:]
        assert (tmp_path / f'{side}.rc').read_text() in ('0', '1'), out[-3000:]
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    # the run went to its end (a machine too slow for realtime ends it at its wall budget)
    assert 'not finished' not in (summary['failed'] or ''), summary['failed']
    platform, base = tmp_path / 'platform_bag', tmp_path / 'run' / 'bag'
    # at the plant: no wheel keeps a voltage past the stale limit after its last command
    commands = sorted(stamp_ns(m.header.stamp)
                      for _, m in messages(platform, topics.COMMANDS, JointState))
    applied = [(stamp_ns(m.header.stamp), m.effort)
               for _, m in messages(platform, topics.APPLIED, JointState)]
    held = []  # [s] how long after its command each non-zero voltage was applied
    for t, u in applied:
        if any(u):
            before = [c for c in commands if c <= t]
            held.append((t - before[-1]) / S if before else np.inf)
    longest_hold = max(held)
    assert longest_hold <= STALE + PERIOD + 1e-9, longest_hold
    # the wheels a second after the cut of the longest wait for commands (eq 9 at 0 V)
    wait = int(np.argmax(np.diff(commands)))
    cut = commands[wait] + round((STALE + PERIOD + 1.0) * S)
    coasting = [abs(m.velocity[0]) for i in (1, 2, 3)
                for _, m in messages(platform, topics.wheel_speed(i), JointState)
                if cut <= stamp_ns(m.header.stamp) < commands[wait + 1]]
    # the master said the stale inputs, and drove again up to the run's end (its stop after
    # the end, deactivated while the plant stops first, says what it says then)
    end = round((CFG.params['run.clock_start'] + summary['run']['duration_s']) * S)
    diags = [m.status[0] for _, m in messages(base, topics.DIAGNOSTICS, DiagnosticArray)
             if m.status[0].name == 'backstepping_master: commands'
             and stamp_ns(m.header.stamp) < end]
    stale = [d for d in diags if d.level == DiagnosticStatus.WARN and 'stale' in d.message]
    assert stale and diags[-1].message == 'driving', [d.message for d in diags]
    # the summary lists each outage
    listed = summary['outages']
    # the link's drops, DDS's time to carry messages again included: a drop in its own
    # outage, or drops a second apart merged into longer ones; a loaded machine's stalls of
    # /clock may come beside them
    down = sum(length for _, length in outages)
    long = [o for o in listed if o['length_s'] > min(length for _, length in outages) - SLACK]
    assert long and down - SLACK <= sum(o['length_s'] for o in long), (listed, outages)
    span = outages[-1][0] + outages[-1][1] - outages[0][0]  # [s] first drop to last return
    assert all(o['length_s'] <= span + RECOVERY for o in long), (listed, outages)
    if len(outages) == 1:
        assert any(o['length_s'] >= down - SLACK for o in long), (listed, outages)
    # no period twice, in either bag
    for bag in (platform, base):
        truth = [stamp_ns(m.header.stamp) for _, m in messages(bag, topics.ODOM, Odometry)]
        assert len(truth) == len(set(truth))
    # the base's bag shows each gap
    info = bag_info(base)
    assert not info.damaged
    gaps = [(b - a) / S for a, b in info.gaps()]
    assert sum(gaps) >= down - SLACK, (gaps, outages)
    shown = subprocess.run([sys.executable, '-m', 'omp_cli.bag_info', str(base)],
                           capture_output=True, text=True, cwd=REPO).stdout
    assert f'Gaps:              {len(gaps)}, no message' in shown
    # after the last outage, it follows the line again, its commands within the supply
    # following the line again: the master's e_p over the last 2 s
    e_p = [(stamp_ns(m.header.stamp), m.vector.x, m.vector.y)
           for _, m in messages(base, topics.E_P, Vector3Stamped)]
    end = e_p[-1][0]
    late = [max(abs(x), abs(y)) for t, x, y in e_p if t > end - 2 * S]
    assert late and max(late) < FOLLOWING, max(late)
    volts = [(stamp_ns(m.header.stamp), m.effort)
             for _, m in messages(base, topics.COMMANDS, JointState)]
    assert all(abs(e) <= CFG.u_max for _, u in volts for e in u)
    volts.sort()
    steps = np.abs(np.diff(np.array([u for _, u in volts]), axis=0)).max(axis=1)
    # no jump on the return: the steps of the law's commands (those with an e_p; a stale
    # input's controlled stop brakes by its own rule, within the supply) in the 3 s after the
    # longest wait for commands
    driven = {t for t, _, _ in e_p}
    law = [(t, u) for t, u in volts if t in driven]
    law_steps = np.abs(np.diff(np.array([u for _, u in law]), axis=0)).max(axis=1)
    back = int(np.argmax(np.diff([t for t, _ in law])))
    resumed = float(law_steps[back:back + round(3.0 / PERIOD)].max())
    assert resumed <= RESUME_STEP, resumed
    return {'longest_hold_s': longest_hold, 'outages': listed, 'gaps_s': gaps,
            'wheel_speed_1s_after_cut_rad_s': max(coasting, default=None),
            'largest_command_step_V': float(steps.max()), 'resumed_step_V': resumed,
            'start_step_V': float(steps[:round(3.0 / PERIOD)].max()), 'late_error_m': max(late)}


@pytest.mark.parametrize('down', [
    pytest.param(0.5, marks=pytest.mark.long), pytest.param(2.0, marks=pytest.mark.long), 10.0])
def test_an_outage_stops_the_platform_and_the_graph_follows_again(tmp_path, down):
    with split_run(tmp_path, duration=10.0 + down, drops=((3.0, down),)) as (_, started, drops):
        started()
    figures = check_run(tmp_path, drops)
    print(json.dumps({**figures, 'drops': drops}))


@pytest.mark.long
def test_a_flapping_link(tmp_path):
    flaps = tuple((3.0 + k, 0.2) for k in range(10))
    with split_run(tmp_path, duration=16.0, drops=flaps) as (_, started, drops):
        started()
    figures = check_run(tmp_path, drops)
    print(json.dumps({**figures, 'drops': drops}))


@pytest.mark.long
def test_a_lockstep_run_across_machines_finishes_with_every_period_once_the_link_is_back(
        tmp_path):
    with split_run(tmp_path, duration=60.0, mode='lockstep') as (platform, started, _):
        started()
        link(platform, 'down')
        time.sleep(2.0)
        link(platform, 'up')
    for side in ('base', 'platform'):
        out = (tmp_path / f'{side}.out').read_text()
        assert (tmp_path / f'{side}.rc').read_text() == '0', out[-3000:]
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert any(o['length_s'] > 2.0 - SLACK for o in summary['outages']), summary['outages']
    truth = [stamp_ns(m.header.stamp)
             for _, m in messages(tmp_path / 'run' / 'bag', topics.ODOM, Odometry)]
    start, period = round(CFG.params['run.clock_start'] * S), round(PERIOD * S)
    # every period, each row once (a frame sent again is recorded again: one row all the same)
    assert sorted(set(truth)) == [start + k * period for k in range(round(60.0 / PERIOD) + 1)]
    assert len(trajectory_from_bag(tmp_path / 'run' / 'bag', CFG_60).t) == len(set(truth))
    print(json.dumps({'outages': summary['outages'], 'frames_recorded_twice':
                      len(truth) - len(set(truth))}))
