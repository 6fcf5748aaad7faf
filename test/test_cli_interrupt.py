"""
Ctrl-C where a command does not take it itself (reading a bag, say): one line and 130.

A command's body that is interrupted before it reaches its own tidy end (omp-bag-info
scanning a large bag, omp-plot or omp-replay reading one) ends as every command does:
``prog: interrupted`` on stderr, exit status 130, no traceback, and no output folder left.
"""

from helpers import PAPER, run, write_bag
from omp_bag import reader
from omp_cli import bag_info, bag_repair, plot, replay
import pytest


def interrupted_scan(path):
    raise KeyboardInterrupt


@pytest.mark.parametrize('name, main, extra', [
    ('omp-bag-info', bag_info.main, []), ('omp-bag-repair', bag_repair.main, []),
    ('omp-plot', plot.main, ['--config', str(PAPER), '--out', '{tmp}/figures']),
    ('omp-replay', replay.main, [])])
def test_ctrl_c_while_a_bag_is_read_is_one_line_and_130(
        name, main, extra, tmp_path, monkeypatch):
    write_bag(tmp_path / 'bag', 10)
    monkeypatch.setattr(reader, 'scan_file', interrupted_scan)
    code, _, err = run(main, [str(tmp_path / 'bag'),
                              *(a.replace('{tmp}', str(tmp_path)) for a in extra)])
    assert code == 130 and err == f'{name}: interrupted\n', err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']  # no folder left
