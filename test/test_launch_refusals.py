"""
omp-launch refuses a configuration its nodes would refuse at their start, before any starts.

One line naming the field, exit 2, no run folder: a node's refusal at its start came as a run
that failed (exit 1) with a folder of an empty bag and logs, and under --composed a line for
each node of the process, as if each had failed.
"""

from helpers import EXPERIMENT, PAPER, run
from omp_cli import launch
import pytest

pytestmark = pytest.mark.nodes  # omp-launch would start the graph's processes


@pytest.mark.parametrize('composed', [[], ['--composed']])
@pytest.mark.parametrize('text, line', [
    ('camera: {encoding: yuv422_yuy2}',  # the paper's camera is 235 px wide
     'camera.encoding: yuv422_yuy2 needs an even camera.width, got 235 px'),
])
def test_a_configuration_a_node_refuses_is_refused_before_the_graph_starts(
        tmp_path, composed, text, line):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(f'/**:\n  ros__parameters:\n    {text}\n')
    code, out, err = run(launch.main, ['--config', str(PAPER), '--config', str(EXPERIMENT),
                                       '--config', str(bad), '--duration', '1', '--record',
                                       str(tmp_path / 'run'), *composed])
    assert (code, out, err) == (2, '', f'omp-launch: error: {line}\n')
    assert not (tmp_path / 'run').exists()
