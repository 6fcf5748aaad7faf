"""omp-track: a user's measured way-points made a track configuration the camera loop follows."""

import math

from helpers import EXPERIMENT, PAPER, run
import numpy as np
from omp_cli.track import main as track_main
from omp_control.config import load_config
from omp_control.paths import Waypoints
from omp_sim.components import simulate_components
import pytest

POINTS = [(0.0, 0.0), (0.3, 0.1), (0.6, 0.0), (0.9, -0.1), (1.2, 0.0)]  # [m]


@pytest.mark.parametrize('kind', ['csv', 'csv without header', 'yaml list', 'yaml mapping'])
def test_every_input_form_gives_the_same_track(kind, tmp_path):
    if kind.startswith('csv'):
        text = '\n'.join(f'{x},{y}' for x, y in POINTS)
        src = tmp_path / 'points.csv'
        src.write_text(text if 'without' in kind else 'x [m],y [m]\n' + text)
    else:
        listed = '\n'.join(f'- [{x}, {y}]' for x, y in POINTS)
        src = tmp_path / 'points.yaml'
        src.write_text(listed if kind == 'yaml list' else 'points:\n' + listed.replace('-', '  -'))
    code, out, _ = run(track_main, [str(src), '--out', str(tmp_path / 'track.yaml')])
    assert code == 0 and 'wrote ' in out
    cfg = load_config([PAPER, tmp_path / 'track.yaml'])
    assert cfg.path.length == pytest.approx(Waypoints(POINTS).length)
    assert np.allclose(np.reshape(cfg.params['path.points'], (-1, 2)), POINTS)


@pytest.mark.parametrize('closed', [False, True])
def test_the_camera_loop_follows_a_users_track(closed, tmp_path):
    src = tmp_path / 'points.csv'
    pts = POINTS if not closed else [(0.4, 0.0), (0.0, 0.3), (-0.4, 0.0), (0.0, -0.3)]
    src.write_text('\n'.join(f'{x},{y}' for x, y in pts))
    argv = [str(src), '--out', str(tmp_path / 'track.yaml')] + (['--closed'] if closed else [])
    assert run(track_main, argv)[0] == 0
    cfg = load_config([PAPER, EXPERIMENT, tmp_path / 'track.yaml']).with_overrides(duration=40.0)
    r = simulate_components(cfg)
    assert r.columns['line_found'].min() == 1.0  # in view from the first frame
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= 10.0]).max(axis=0)
    assert err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0), err


@pytest.mark.parametrize('content, argv, says', [
    (None, [], 'is not a file'),
    ('0,0,1\n1,1,1\n', [], 'is not two numbers'),
    ('0,0\nnan,1\n', [], 'is not two numbers'),
    ('0,0\n', [], 'at least 2'),
    ('0,0\n1,0\n', ['--closed'], 'at least 3'),
    ('0,0\n0.05,0\n', [], 'longer than'),
    ('0,0\n1,0\n', ['--speed', '0'], '--speed'),
    ('- [0, 0]\n- {x: 1}\n', [], 'is not two numbers'),
])
def test_bad_points_are_refused_in_one_line_and_nothing_is_written(content, argv, says, tmp_path):
    src = tmp_path / ('points.yaml' if content and content.startswith('-') else 'points.csv')
    if content is not None:
        src.write_text(content)
    code, _, err = run(track_main, [str(src), '--out', str(tmp_path / 'track.yaml'), *argv])
    assert code == 2 and err.count('\n') == 1 and says in err, err
    assert not (tmp_path / 'track.yaml').exists()


def test_an_existing_out_is_not_overwritten(tmp_path):
    (tmp_path / 'points.csv').write_text('0,0\n1,0\n')
    (tmp_path / 'track.yaml').write_text('mine')
    code, _, err = run(
        track_main, [str(tmp_path / 'points.csv'), '--out', str(tmp_path / 'track.yaml')])
    assert code == 2 and 'exists' in err and (tmp_path / 'track.yaml').read_text() == 'mine'
