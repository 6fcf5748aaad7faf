"""
The study and tool commands refuse bad input in one line naming the option, writing nothing.

And what they write is whole: an interrupted video leaves nothing, a plot breaks at a gap.
"""

import shutil

from helpers import PAPER, REPO, run
import numpy as np
from omp_cli import animate, calibrate_camera, compare, launch, montecarlo, plot, sim, track, tune
from omp_cli.api.command import CLAIM
import pytest

DRAWS = str(REPO / 'config' / 'draws_start.yaml')
REGION = str(REPO / 'config' / 'draws_region.yaml')  # a grid of 243 points
pytestmark = pytest.mark.forks  # omp-sim's noise worker forks

MAINS = {'animate': animate.main, 'calibrate-camera': calibrate_camera.main,
         'compare': compare.main, 'launch': launch.main, 'montecarlo': montecarlo.main,
         'plot': plot.main, 'sim': sim.main, 'track': track.main, 'tune': tune.main}
CHESSBOARD = ['{in}/board.png', '--board', '8x5', '--square', '0.02', '--board-pose', '0', '0',
              '0', '--config', str(PAPER)]  # refused for its --out before the image is read


@pytest.fixture(scope='module')
def inputs(tmp_path_factory):
    """Make a short run's folder, a way-points file and a plain file."""
    root = tmp_path_factory.mktemp('inputs')
    short = root / 'short.yaml'
    short.write_text('/**:\n  ros__parameters:\n    simulation: {duration: 0.3}\n'
                     '    controller: {period: 0.075}\n')
    assert sim.main(['--config', str(PAPER), '--config', str(short), '--out', str(root / 'run'),
                     '--no-figures']) == 0
    (root / 'points.csv').write_text('x,y\n0,0\n0.3,0.1\n0.6,0\n')
    (root / 'far.csv').write_text('x,y\n0,0\n1e300,0\n2,2\n')  # finite, past the table's
    (root / 'file').write_text('a file')
    (root / 'video.gif').write_bytes(b'GIF89a')
    (root / 'writing').mkdir()  # a run's folder being written: its claim
    (root / 'writing' / CLAIM).write_text('1\n')
    return root


CASES = [
    ('montecarlo', ['--draws', DRAWS, '--runs', '2', '--seed', '-1'], '--seed'),
    ('montecarlo', ['--draws', DRAWS, '--runs', '99999999999'], '--runs'),
    ('montecarlo', ['--draws', REGION, '--runs', '5'], '--runs'),
    ('montecarlo', ['--draws', REGION, '--runs', '500'], '--runs'),
    ('montecarlo', ['--draws', DRAWS, '--runs', '2', '--shard', '0'], '--shard'),
    ('tune', ['--out', '{in}/file/x.yaml'], '--out'),
    ('tune', ['--out', '{in}/file'], '--out'),  # exists
    ('tune', ['--duration', '1e9'], '--duration'),
    ('tune', ['--duration', '1e7'], '--duration'),  # in range, too long to hold in memory
    ('tune', ['--jobs', '0'], '--jobs'),
    ('tune', ['--laws', 'backstepping,backstepping'], '--laws'),
    ('compare', ['--laws', 'backstepping,backstepping'], '--laws'),
    ('compare', ['--scenarios', 'circle,line,circle'], '--scenarios'),
    ('track', ['{in}/points.csv', '--out', '{in}/file/x.yaml'], '--out'),
    ('track', ['{in}/points.csv', '--speed', '1e6'], '--speed'),
    ('track', ['{in}/far.csv'], 'POINTS'),  # a spline of NaN: the written file's pose and time
    ('track', ['{in}/points.csv', '--offset', '1e300'], '--offset'),  # the start far off
    ('track', ['{in}/points.csv', '--speed', '1e-9'], '--speed'),  # a run of 17 years
    ('launch', ['--peers', 'not an address!!', '--no-record'], '--peers'),
    ('launch', ['--peers', '127.0.0.1;host one', '--no-record'], '--peers'),
    ('animate', ['{in}/run', '--fps', '100000'], '--fps'),
    ('animate', ['{in}/run', '--speedup', '0.001'], '--speedup'),
    ('animate', ['{in}/run', '--fps', 'nan'], '--fps'),
    ('animate', ['{in}/run', '--out', '{in}/video.gif'], '--out'),  # exists
    ('animate', ['{in}/run', '--out', '{in}/file/x.gif'], '--out'),
    ('plot', ['{in}/run', '--out', '{in}/run'], '--out'),  # a folder holding files
] + [  # an output folder inside another run's, written or being written
    (name, [*before, option, f'{{in}}/{run}/{sub}{name}', *after], option)
    for name, before, option, after in [
        ('sim', [], '--out', ['--no-figures']), ('plot', ['{in}/run'], '--out', []),
        ('launch', ['--duration', '0.3'], '--record', []),
        ('montecarlo', ['--draws', DRAWS, '--runs', '2'], '--out', ['--no-figures']),
        ('compare', ['--laws', 'backstepping', '--scenarios', 'circle'], '--out', [])]
    for run, sub in [('run', ''), ('run', 'a/'), ('writing', '')]
    if not (name == 'plot' and run == 'run')]  # omp-plot of {in}/run may write into its folder
CASES += [  # a file written inside another run's folder, written or being written
    (name, [*before, '--out', f'{{in}}/{run}/{sub}{file}'], '--out')
    for name, before, file in [
        ('tune', [], 'gains.yaml'), ('track', ['{in}/points.csv'], 'track.yaml'),
        ('calibrate-camera', CHESSBOARD, 'camera.yaml'), ('animate', ['{in}/run'], 'a.gif')]
    for run, sub in [('run', ''), ('run', 'a/'), ('writing', '')]
    if not (name == 'animate' and run == 'run')]  # the video of {in}/run may go into its folder


def _argv(name, argv, inputs, tmp_path) -> list[str]:
    argv = [a.replace('{in}', str(inputs)) for a in argv]
    if name not in ('track', 'animate', 'plot', 'calibrate-camera'):
        argv = ['--config', str(PAPER), *argv]
    if '--out' not in argv and name != 'launch':
        argv += ['--out', str(tmp_path / ('new.gif' if name == 'animate' else 'new.yaml'))]
    return argv


@pytest.mark.parametrize('name, argv, option', CASES, ids=lambda v: ' '.join(v)
                         if isinstance(v, list) else v)
def test_bad_input_is_one_line_naming_the_option_and_writes_nothing(
        name, argv, option, inputs, tmp_path):
    before = sorted(p.name for p in inputs.rglob('*'))
    code, _, err = run(MAINS[name], _argv(name, argv, inputs, tmp_path))
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith(f'omp-{name}: error: ') and option in lines[0], err
    assert list(tmp_path.iterdir()) == [] and sorted(p.name for p in inputs.rglob('*')) == before


def test_the_grids_size_is_named_when_runs_differ(inputs, tmp_path):
    code, _, err = run(montecarlo.main, _argv('montecarlo', ['--draws', REGION, '--runs', '5'],
                                              inputs, tmp_path))
    assert code == 2 and 'the grid has 243 points' in err


@pytest.mark.parametrize('given', ['', 'trajectory.csv'])
def test_a_runs_figures_may_go_into_its_own_folder(given, inputs, tmp_path):
    """omp-plot RUN --out RUN/figures: the run's own folder (or its data's) is no other run's."""
    own = tmp_path / 'run'
    shutil.copytree(inputs / 'run', own)
    code, _, err = run(plot.main, [str(own / given), '--out', str(own / 'figures')])
    assert code == 0, err
    assert any((own / 'figures').glob('*.png'))


def test_a_runs_video_may_go_into_its_own_folder(inputs, tmp_path):
    """omp-animate RUN --out RUN/run.gif, as omp-plot's figures; another run's is refused."""
    own = tmp_path / 'run'
    shutil.copytree(inputs / 'run', own)
    code, _, err = run(animate.main, [str(own), '--out', str(own / 'run.gif')])
    assert code == 0, err
    assert (own / 'run.gif').stat().st_size > 0


def test_a_video_of_too_many_frames_is_refused_before_drawing(inputs, tmp_path, monkeypatch):
    monkeypatch.setattr(animate, 'MAX_FRAMES', 100)  # the 0.3 s run at 0.1x and 60 fps: 181
    out = tmp_path / 'run.gif'
    code, _, err = run(animate.main, [str(inputs / 'run'), '--out', str(out), '--speedup', '0.1',
                                      '--fps', '60'])
    assert code == 2 and err.startswith('omp-animate: error: --speedup: 181 frames'), err
    assert not out.exists()


def test_an_interrupted_video_leaves_nothing(inputs, tmp_path, monkeypatch):
    drawn = animate.Animator.draw

    def draw(self, i):
        if i == 2:
            raise KeyboardInterrupt
        return drawn(self, i)
    monkeypatch.setattr(animate.Animator, 'draw', draw)
    code, _, err = run(animate.main, [str(inputs / 'run'), '--out', str(tmp_path / 'run.gif'),
                                      '--speedup', '0.1'])
    assert code == 130 and err.splitlines() == ['omp-animate: interrupted, nothing written']
    assert list(tmp_path.iterdir()) == []


def test_overwrite_replaces_a_video_whole(inputs, tmp_path):
    out = tmp_path / 'run.gif'
    out.write_bytes(b'old')
    code, _, err = run(animate.main, [str(inputs / 'run'), '--out', str(out), '--overwrite'])
    assert code == 0, err
    assert out.read_bytes()[:6] == b'GIF89a' and list(tmp_path.iterdir()) == [out]


def test_overwrite_lets_omp_plot_write_into_a_folder_holding_files(inputs, tmp_path):
    (tmp_path / 'notes.txt').write_text('mine')
    code, _, err = run(plot.main, [str(inputs / 'run'), '--out', str(tmp_path), '--overwrite'])
    assert code == 0, err
    assert (tmp_path / 'notes.txt').read_text() == 'mine' and (tmp_path / 'path.png').exists()


def test_a_gap_in_the_record_breaks_the_lines():
    t = np.array([0.0, 0.075, 0.15, 0.6, 0.675])  # [s] 0.15 to 0.6: six periods missing
    cols, velocity = plot.with_gaps({'t': t, 'e_x': t * 2}, np.ones((5, 3)))
    np.testing.assert_allclose(cols['t'], [0.0, 0.075, 0.15, 0.225, 0.6, 0.675])
    np.testing.assert_array_equal(np.isnan(cols['e_x']), [0, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(np.isnan(velocity).all(axis=1), [0, 0, 0, 1, 0, 0])
    same, _ = plot.with_gaps({'t': t[:3], 'e_x': t[:3]}, np.ones((3, 3)))  # no gap: as it was
    np.testing.assert_array_equal(same['t'], t[:3])
