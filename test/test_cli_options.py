"""
Every command driven with arbitrary option values (hypothesis): exit 0 or 2, never a traceback.

Each command runs in this process with options drawn from what people type (NaN, inf, signs,
exponents, words, empty strings, paths that are files, folders, missing or broken) and must
end with status 0 or 2, its error in one line. The examples are derandomized.
"""

import itertools
import json
import subprocess

from helpers import PAPER, REPO, run
from hypothesis import given, HealthCheck, settings, strategies as st
from omp_bag.writer import BagWriter, qos_profile
from omp_cli import (
    animate, bag_info, bag_repair, compare, launch, montecarlo, plot, report, sim, track, tune)
from omp_ros.msgs import joint_state
from omp_ros.processes import executable, node_env
import pytest
from rclpy.serialization import serialize_message

# omp-replay runs as a process over DDS; omp-sim's noise and figure workers fork
pytestmark = [pytest.mark.nodes, pytest.mark.forks]

OPTIONS = settings(
    max_examples=60, deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                           HealthCheck.differing_executors])
WORDS = ['nan', 'inf', '-inf', '-1', '0', '-0', '1e-1', '1e300', '1.0e12', 'abc', '', ' ', '0x10',
         '2', '0.5', '0.075', '--', '-']
values = st.one_of(st.sampled_from(WORDS), st.text(max_size=6))
_counter = itertools.count()


def assert_clean(code, out, err):
    """Exit 0, or exit 2 with one error line on stderr (``out``, stdout, may hold anything)."""
    assert code in (0, 2), (code, err)
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and ': error: ' in lines[0], err


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """Make inputs of every kind: a small bag, a short run's folder, things that are neither."""
    root = tmp_path_factory.mktemp('inputs')
    with BagWriter(root / 'bag') as bag:
        bag.add_topic('/wheel_commands', 'sensor_msgs/msg/JointState', [qos_profile()])
        for k in range(20):
            msg = joint_state(1_000_000_000 + k * 75_000_000, ('wheel_1',), effort=(k,))
            bag.write('/wheel_commands', serialize_message(msg), 1_000_000_000 + k * 75_000_000)
    short = root / 'short.yaml'
    short.write_text('/**:\n  ros__parameters:\n    simulation: {duration: 0.3}\n'
                     '    controller: {period: 0.075}\n')
    assert sim.main(['--config', str(PAPER), '--config', str(short), '--out', str(root / 'run'),
                     '--no-figures']) == 0
    (root / 'text.txt').write_text('not a bag')
    (root / 'points.csv').write_text('x,y\n0,0\n0.3,0.1\n0.6,0\n')
    (root / 'empty.csv').write_text('')
    (root / 'header.csv').write_text('t,x\n')
    (root / 'cut.mcap').write_bytes((root / 'bag' / 'bag_0.mcap').read_bytes()[:300])
    (root / 'summaries').mkdir()
    return root


def path_of(files, tmp_path):
    """Draw paths: the inputs, a missing one, a fresh one under the test's folder."""
    names = ['bag', 'bag/bag_0.mcap', 'run', 'run/trajectory.csv', 'run/summary.json',
             'run/params.yaml', 'text.txt', 'empty.csv', 'header.csv', 'cut.mcap', 'short.yaml',
             'points.csv',
             'missing', 'text.txt/sub']
    return st.one_of(st.sampled_from([str(files / n) for n in names]),
                     st.builds(lambda: str(tmp_path / f'new{next(_counter)}')))


def argv_of(options: dict, required: list):
    """Arguments: the required ones, then any of ``options`` (name -> strategy of its value)."""
    def build(draw_required, chosen, flags):
        argv = list(draw_required)
        for name, value in chosen:
            argv += [name] if value is None else [name, value]
        return argv + flags
    optional = st.lists(st.sampled_from(sorted(options)).flatmap(
        lambda name: st.tuples(st.just(name), options[name])), max_size=4)
    return st.builds(build, st.tuples(*required), optional, st.just([]))


@OPTIONS
@given(data=st.data())
def test_omp_sim_options(data, files, tmp_path):
    paths = path_of(files, tmp_path)
    argv = data.draw(argv_of({
        '--duration': st.one_of(values, st.sampled_from(['0.3', '1e7', '1e300'])),
        '--period': st.one_of(values, st.sampled_from(['0.075', '0.0015', '1000000'])),
        '--mode': st.one_of(values, st.sampled_from(['ideal', 'components'])),
        '--out': paths, '--config': paths, '--overwrite': st.none(), '--no-figures': st.none()},
        [st.just('--config'), st.just(str(PAPER)), st.just('--config'),
         st.just(str(files / 'short.yaml')), st.just('--no-figures')]))
    if '--out' not in argv:
        argv += ['--out', str(tmp_path / f'out{next(_counter)}')]
    assert_clean(*run(sim.main, argv))


@OPTIONS
@given(data=st.data())
def test_omp_launch_options_refused_before_any_node_starts(data, files, tmp_path):
    bad = {'--duration': ['nan', 'inf', '-1', '0', 'abc', '', '1e300'],
           '--rate': ['nan', 'inf', '-1', '0', 'abc', '', '1e300'],
           '--seed': ['-1', 'abc', '', '1e300', 'nan', '2147483648'],
           '--mode': ['fast', '', 'LOCKSTEP'], '--config': ['missing.yaml', '', 'text.txt']}
    option = data.draw(st.sampled_from(sorted(bad)))
    argv = ['--config', str(PAPER), option, data.draw(st.sampled_from(bad[option])),
            '--record', data.draw(path_of(files, tmp_path))]
    code, out, err = run(launch.main, argv)
    assert code == 2, (argv, err)
    assert_clean(code, out, err)


@OPTIONS
@given(data=st.data())
def test_omp_plot_options(data, files, tmp_path):
    paths = path_of(files, tmp_path)
    argv = data.draw(argv_of({'--config': paths}, [paths, st.just('--out'), paths]))
    assert_clean(*run(plot.main, argv))


NUMBER = ['nan', 'inf', '-inf', 'abc', '', '0x10']  # what no number option takes
COUNT = NUMBER + ['-1', '0', '1.5', '1e300']  # nor a count of runs or workers
DURATION = NUMBER + ['-1', '0', '1e9', '1e300']  # [s] nor a simulated time
CONFIG = ['{missing}', '{text.txt}', '{summaries}']
#: command -> (its main, its required arguments, option -> bad values); {name}: an input
STUDIES = {
    'compare': (compare.main, ['--config', str(PAPER)], {
        '--duration': DURATION, '--jobs': COUNT, '--config': CONFIG,
        '--laws': ['lqr', '', 'backstepping,backstepping'],
        '--scenarios': ['moon', ',', 'circle,circle'],
        '--out': ['{text.txt}', '{run}', '{text.txt}/sub']}),
    'tune': (tune.main, ['--config', str(PAPER)], {
        '--budget': COUNT + ['1'], '--duration': DURATION, '--jobs': COUNT, '--config': CONFIG,
        '--laws': ['lqr', '', 'backstepping,backstepping'],
        '--out': ['{summaries}', '{text.txt}', '{text.txt}/x.yaml']}),
    'montecarlo': (montecarlo.main, [
        '--config', str(PAPER), '--draws', str(REPO / 'config' / 'draws_start.yaml'),
        '--runs', '2'], {
        '--runs': COUNT + ['99999999999'], '--seed': COUNT[:-2] + ['-1'], '--jobs': COUNT,
        '--shard': COUNT, '--config': CONFIG,
        '--draws': ['{missing}', '{text.txt}', '{summaries}', '{short.yaml}',
                    str(REPO / 'config' / 'draws_region.yaml')],
        '--out': ['{text.txt}', '{run}', '{text.txt}/sub']}),
    'animate': (animate.main, ['{run}'], {
        '--fps': COUNT + ['100000'], '--speedup': DURATION + ['0.001'],
        '--config': ['{missing}', '{text.txt}'],
        '--out': ['{summaries}', '{text.txt}', '{text.txt}/x.gif', '{missing}/x.gif', 'x.avi']}),
    'track': (track.main, ['{points.csv}'], {
        '--speed': COUNT + ['1e6'], '--offset': NUMBER,
        '--out': ['{summaries}', '{text.txt}', '{text.txt}/x.yaml']}),
}


@OPTIONS
@given(data=st.data())
def test_the_studies_refuse_a_bad_option_in_one_line_before_any_run(data, files, tmp_path):
    """A bad value (or none) of any option of a study: one line, exit 2, nothing written."""
    name = data.draw(st.sampled_from(sorted(STUDIES)))
    main, required, bad = STUDIES[name]
    option = data.draw(st.sampled_from(sorted(bad)))
    out = tmp_path / f'new{next(_counter)}'
    argv = [*required, '--out', str(out) + ('.gif' if name == 'animate' else '')]
    if data.draw(st.booleans(), label='value missing'):
        argv.append(option)  # the option last, without its value
    else:
        argv += [option, data.draw(st.sampled_from(bad[option]))]
    argv = [a.replace('{', str(files) + '/').replace('}', '') for a in argv]
    code, out, err = run(main, argv)
    assert code == 2, (argv, err)
    assert_clean(code, out, err)
    assert list(tmp_path.iterdir()) == [], argv


summaries = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(), st.integers(), st.text(max_size=4)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(
        st.sampled_from([*report.SUMMARY, *report.OUTCOME, 'run']), inner, max_size=8)),
    max_leaves=12)


@OPTIONS
@given(data=st.data())
def test_omp_track_options(data, files, tmp_path):
    paths = path_of(files, tmp_path)
    argv = data.draw(argv_of({'--speed': values, '--offset': values, '--closed': st.none()},
                             [paths, st.just('--out'), paths]))
    assert_clean(*run(track.main, argv))


@OPTIONS
@given(summary=summaries)
def test_omp_report_on_any_summary(summary, files):
    folder = files / 'summaries'
    (folder / 'summary.json').write_text(json.dumps(summary))
    assert_clean(*run(report.main, [str(folder)]))


@OPTIONS
@given(data=st.data())
def test_omp_bag_tools_on_any_path(data, files, tmp_path):
    path = data.draw(path_of(files, tmp_path))
    tool = data.draw(st.sampled_from([bag_info.main, bag_repair.main]))
    if tool is bag_repair.main and path.endswith('cut.mcap'):
        return  # it would repair the shared input in place
    assert_clean(*run(tool, [path]))


@pytest.mark.slow
@settings(OPTIONS, max_examples=15)
@given(data=st.data())
def test_omp_replay_options(data, files, tmp_path, domain):
    """
    omp-replay as its own process (it starts rclpy): exit 0 or 2, one line, no traceback.

    A process an example: 15 examples draw each option, a replay of the bag and paths of each
    kind; past them the derandomized draws vary one example's values.
    """
    argv = data.draw(argv_of({
        '--rate': values, '--start': st.one_of(values, st.sampled_from(['0', '1', '1000'])),
        '--duration': values, '--topics': st.sampled_from(['/wheel_commands', '/none']),
        '--set': values, '--config': path_of(files, tmp_path), '--clock': st.none()},
        [path_of(files, tmp_path)]))
    proc = subprocess.run([executable('omp-replay'), *argv, '--delay', '0'], env=node_env(domain),
                          capture_output=True, text=True, timeout=60)
    assert 'Traceback' not in proc.stderr, proc.stderr
    assert_clean(proc.returncode, proc.stdout, proc.stderr)
