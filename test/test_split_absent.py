"""
The graph across two machines (test_split.py) whose other side fails, or comes late.

The platform side (plant_sim, the servos) refused (its config), killed before it is ready or
mid-run, or never started: the base station's omp-launch ends within run.connect_timeout (the
graph, the first /clock) or run.clock_timeout (/clock standing still), each small here, with
one line naming the nodes the graph lacks and since when, exit 1, its folder saying why and
claiming no trajectory; a platform killed while the base station's start still waits (its
plant running already) ends it on the clock too. A side alone, either one, ends so. A side
that comes later than the other, within the bound, runs the run as if both came together.
However a side ends (its launcher killed too), none of its nodes is left running.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
import uuid

from helpers import EXPERIMENT, kill_marked, marked, MARKER, PAPER, REPO, wait_until
from omp_control.config import write_parameters
from omp_ros.processes import reserve_domain_id
import pytest
from test_split import BASE, namespaces_allowed, PLATFORM, two_machines

CONNECT = 20.0  # [s] wall: run.connect_timeout here (the nodes of a side up on a busy machine)
#: [s] wall: run.connect_timeout of a side whose other side never starts (its nodes up or not,
#: the other side's are never in the graph when it runs out)
ALONE = 5.0
STILL = 3.0  # [s] wall: run.clock_timeout here
DURATION = 60.0  # [s] of sim time: a lockstep run far from its end when the platform is killed
ENDED = 240  # [s] wall: how long the test waits for a side's exit (far beyond every bound)
#: [s] wall: how long a side's nodes may outlive its launcher (a killed one's get SIGTERM, and
#: their stop is bounded by STOP_LIMIT)
OUTLIVED = 60
HELD = Path(__file__).with_name('held_launch.py')
PLATFORM_NODES = PLATFORM.split(',')
BASE_NODES = BASE.split(',')

pytestmark = [
    pytest.mark.nodes, pytest.mark.slow,
    pytest.mark.skipif(not namespaces_allowed(), reason='needs root: network namespaces, veth')]


class Sides:
    """Start either side of the split graph in its namespace, the bounds small."""

    def __init__(self, tmp_path: Path, holders: list[int], domain: int, duration: float):
        self.tmp_path, self.duration = tmp_path, duration
        self.bound(CONNECT)
        self.pids = dict(zip(('base', 'platform'), holders))
        self.common = [a for f in (PAPER, EXPERIMENT, tmp_path / 'run.yaml')
                       for a in ('--config', str(f))]
        self.common += ['--domain', str(domain), '--discovery', 'subnet']
        self.procs: dict[str, subprocess.Popen] = {}
        self.markers = {side: uuid.uuid4().hex for side in self.pids}  # its processes' MARKER

    def bound(self, connect: float) -> None:
        """Write the sides' run.yaml: the duration, run.connect_timeout ``connect`` [s]."""
        write_parameters(self.tmp_path / 'run.yaml', {
            'simulation.duration': self.duration, 'run.connect_timeout': connect,
            'run.clock_timeout': STILL})

    def start(self, side: str, *extra: str, held: bool = False) -> subprocess.Popen:
        """
        Start ``side``'s omp-launch (its output in <side>.out, <side>.err).

        ``held``: the side's start never ends once its links are matched (test/held_launch.py).
        """
        options = (['--nodes', BASE, '--record', str(self.tmp_path / 'run')] if side == 'base'
                   else ['--nodes', PLATFORM, '--recorded-elsewhere'])
        launch = [str(HELD), 'start'] if held else ['-m', 'omp_cli.launch']
        self.procs[side] = subprocess.Popen(
            ['nsenter', '-t', str(self.pids[side]), '-n', sys.executable, *launch,
             *self.common, *options, *extra],
            stdout=open(self.tmp_path / f'{side}.out', 'w'),
            stderr=open(self.tmp_path / f'{side}.err', 'w'),
            env={**os.environ, 'PYTHONPATH': str(REPO), MARKER: self.markers[side]}, cwd=REPO)
        return self.procs[side]

    def wait_for(self, ready, what: str) -> None:
        """Poll ``ready`` until true; fail if every started side has ended first."""
        deadline = time.monotonic() + ENDED
        while not ready():
            assert time.monotonic() < deadline, what
            assert any(p.poll() is None for p in self.procs.values()), f'{what}: all ended'
            time.sleep(0.05)

    def end(self) -> dict[str, int]:
        """
        Wait for every started side; its exit status.

        Fails unless each side's nodes end with it (within OUTLIVED); what is left is killed.
        """
        try:
            codes = {side: p.wait(timeout=ENDED) for side, p in self.procs.items()}
            try:
                wait_until(lambda: not self.left_running(), OUTLIVED, 'the nodes to end')
            except AssertionError:
                raise AssertionError(
                    f'left running once their launcher ended: {self.left_running()}') from None
            return codes
        finally:
            for p in self.procs.values():
                if p.poll() is None:
                    p.kill()
                    p.wait()
            for marker in self.markers.values():
                kill_marked(marker)

    def left_running(self) -> dict[int, str]:
        """Return pid -> command line of every process of a started side still running."""
        return {pid: argv for side in self.procs
                for pid, argv in marked(self.markers[side]).items()}

    def errors(self, side: str) -> list[str]:
        """Return the error lines ``side`` wrote on stderr."""
        text = (self.tmp_path / f'{side}.err').read_text()
        return [line for line in text.splitlines() if line.startswith('omp-launch: error')]


def spawned(proc: subprocess.Popen) -> int:
    """Return how many child processes (nodes) ``proc`` has now."""
    try:
        return len(Path(f'/proc/{proc.pid}/task/{proc.pid}/children').read_text().split())
    except FileNotFoundError:
        return 0


def base_up(sides: Sides) -> bool:
    """
    Whether the base station's side is up: its nodes spawned, its recorder recording.

    It waits then for plant_sim, on the other machine, to ask it the run it runs.
    """
    log = sides.tmp_path / 'run' / 'logs' / 'bag_recorder.log'
    return (spawned(sides.procs['base']) == len(BASE_NODES) and log.is_file()
            and 'recording into' in log.read_text())


def running(tmp_path: Path) -> bool:
    """Whether the base station's bag holds frames past its header: the plant's clock runs."""
    mcap = tmp_path / 'run' / 'bag' / 'bag_0.mcap'
    return mcap.is_file() and mcap.stat().st_size > 20_000


def check_failed(sides: Sides, side: str, missing: list[str], bound: str, since: str) -> str:
    """Check that ``side`` failed naming ``missing`` ``since`` (and ``bound``); its line."""
    lines = sides.errors(side)
    assert len(lines) == 1, (sides.tmp_path / f'{side}.err').read_text()[-3000:]
    line = lines[0]
    assert bound in line and since in line, line
    for node in missing:
        assert node in line, line
    assert 'graph run:' not in (sides.tmp_path / f'{side}.out').read_text()
    print(line)
    return line


def check_folder_says_failed(tmp_path: Path, line: str) -> None:
    """Check the base's folder: a summary that says the run failed, and why; no trajectory."""
    run = tmp_path / 'run'
    summary = json.loads((run / 'summary.json').read_text())
    assert summary['failed'] in line and 'mean_abs_e_x' not in summary, summary
    assert (run / 'params.yaml').is_file() and not (run / 'trajectory.csv').exists()


@pytest.fixture
def sides(tmp_path):
    domain, lock = reserve_domain_id()
    with two_machines() as holders:
        yield Sides(tmp_path, holders, domain, DURATION)
    lock.close()


# each waits out run.connect_timeout: make test runs the base station's, make test-all the rest
@pytest.mark.parametrize('alone', ['base', pytest.param('platform', marks=pytest.mark.long)])
def test_a_side_whose_other_side_never_starts_names_its_nodes_and_exits_1(sides, alone):
    sides.bound(ALONE)
    sides.start(alone)
    assert sides.end() == {alone: 1}
    others = PLATFORM_NODES if alone == 'base' else BASE_NODES
    line = check_failed(sides, alone, others, 'run.connect_timeout', 'never in the graph')
    if alone == 'base':
        check_folder_says_failed(sides.tmp_path, line)


@pytest.mark.long
def test_a_platform_whose_config_is_refused_fails_the_base_station(sides):
    sides.start('base')
    sides.wait_for(lambda: base_up(sides), 'the base station did not come up')
    sides.start('platform', '--rate', '-1')  # refused: exit 2, no node started
    assert sides.end() == {'base': 1, 'platform': 2}
    line = check_failed(sides, 'base', PLATFORM_NODES, 'run.connect_timeout',
                        'never in the graph')
    check_folder_says_failed(sides.tmp_path, line)


@pytest.mark.long
def test_a_platform_killed_before_it_is_ready_fails_the_base_station(sides):
    sides.start('base')
    sides.wait_for(lambda: base_up(sides), 'the base station did not come up')
    platform = sides.start('platform')
    sides.wait_for(lambda: spawned(platform) == len(PLATFORM_NODES), 'no platform nodes')
    platform.send_signal(signal.SIGKILL)  # its nodes get SIGTERM (no node outlives it)
    codes = sides.end()
    assert codes == {'base': 1, 'platform': -signal.SIGKILL}
    # its nodes went before or after the graph showed them
    line = check_failed(sides, 'base', PLATFORM_NODES, 'run.connect_timeout', 'graph')
    check_folder_says_failed(sides.tmp_path, line)


# held: the base station's start outlasts the platform's, so the plant runs before the base's
# run does, and the platform dies then; the clock's standing still ends it, not its start's bound
@pytest.mark.parametrize('held', [False, True], ids=['running', 'base_still_starting'])
def test_a_platform_killed_mid_run_fails_the_base_station_once_the_clock_stands_still(
        sides, held):
    sides.start('base', held=held)
    platform = sides.start('platform')
    sides.wait_for(lambda: running(sides.tmp_path), 'the run did not start')
    platform.send_signal(signal.SIGKILL)
    assert sides.end() == {'base': 1, 'platform': -signal.SIGKILL}
    # its nodes in the graph until their DDS lease ends, or gone already
    line = check_failed(sides, 'base', PLATFORM_NODES, 'run.clock_timeout', 'no /clock since')
    check_folder_says_failed(sides.tmp_path, line)


def test_a_platform_that_comes_later_within_the_bound_runs_the_run(tmp_path):
    domain, lock = reserve_domain_id()
    with two_machines() as holders:
        sides = Sides(tmp_path, holders, domain, 5.0)
        sides.start('base')
        # the base station waits for the other side already, its own side up
        sides.wait_for(lambda: base_up(sides), 'the base station did not come up')
        sides.start('platform')
        codes = sides.end()
    lock.close()
    for side in ('base', 'platform'):
        assert codes[side] == 0, (tmp_path / f'{side}.err').read_text()[-3000:]
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert not summary['failed'], summary
    assert (tmp_path / 'run' / 'trajectory.csv').is_file()
