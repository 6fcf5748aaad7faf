"""
The bench scripts refuse a count below one, a duration <= 0 and NaN in one line, exit 2.

So is a duration that ends before the errors of a bench are taken (10 s): bench_tracks.py and
bench_robustness.py ended in a traceback of an empty window's maximum.

Each option that counts (runs, rounds, laps, workers) or times (a duration) is given 0, a
negative number, NaN or a word; argparse's int and float took them all (a bench of 0 runs
ended in a traceback of its statistics, a duration of NaN in a broken worker pool). A baseline
that is no checkout or no commit is refused the same way (it ended in a traceback of the
first run, or of git's worktree).
"""

import subprocess
import sys

from helpers import REPO
import pytest

CASES = [
    ('bench_batch.py', '--runs', '0'), ('bench_batch.py', '--big', '-1'),
    ('bench_camera.py', '--passes', '0'), ('bench_camera.py', '--runs', 'two'),
    ('bench_compare.py', '--jobs', '0'), ('bench_compression.py', '--duration', '-1'),
    ('bench_core.py', '--calls', '0'), ('bench_core.py', '--laps', '-3'),
    ('bench_faults_cpu.py', '--duration', 'inf'), ('bench_graph.py', '--lap', '0'),
    ('bench_graph.py', '--realtime', '-1'), ('bench_lap_graph.py', '--rounds', '0'),
    ('bench_lap_graph.py', '--lap', 'nan'), ('bench_loop.py', '--runs', '0'),
    ('bench_robustness.py', '--duration', '0'), ('bench_robustness.py', '--jobs', '-2'),
    ('bench_startup.py', '--repeat', '0'), ('bench_startup.py', '--duration', 'nan'),
    ('bench_stop.py', '--repeat', '-1'), ('bench_tracks.py', '--duration', '0'),
    ('bench_tracks.py', '--duration', '5'), ('bench_robustness.py', '--duration', '10'),
    ('calibrate_floor.py', '--runs', '0'), ('calibrate_floor.py', '--seeds', '0'),
    ('calibrate_floor.py', '--speed-weight', '-0.5'), ('calibrate_floor.py', '--lowpass', '0'),
    ('lowpass_study.py', '--seeds', '0'), ('profile_camera_lap.py', '--top', '-1'),
    ('bench_startup.py', '--baseline', '/nonexistent'), ('bench_stop.py', '--baseline', '/'),
    ('bench_lap_graph.py', '--baseline', 'nosuchcommit'),
]
NEED_BASELINE = ('bench_startup.py', 'bench_stop.py')  # --baseline DIR is required


@pytest.mark.parametrize('script, option, value', CASES, ids=lambda v: v)
def test_a_bench_option_out_of_its_range_is_one_line(script, option, value):
    required = ['--baseline', str(REPO)] if script in NEED_BASELINE and option != '--baseline' \
        else []
    proc = subprocess.run([sys.executable, str(REPO / 'bench' / script), *required, option, value],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count('\n') == 1, proc.stderr
    assert proc.stderr.startswith(f'{script}: error: argument {option}: '), proc.stderr
