"""
An output folder belongs to one run: its claim is atomic, and a second run into it is refused.

A command claims its output folder when it checks it (omp_cli.api.command.checked_folder: made
and locked at once), so two runs started together into one ``--out`` cannot both write it:
the second exits 2 with one line naming the run that holds it. The claim ends with the command,
whatever ends it, and a folder it made that stayed empty is removed.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

from helpers import PAPER, REPO
from omp_cli import montecarlo
from omp_cli.api import command
from omp_control.errors import ConfigError
import pytest

pytestmark = pytest.mark.forks  # omp-montecarlo's pool forks

CLAIM_ELSEWHERE = """
import sys
from pathlib import Path
from omp_cli.api import command
from omp_control.errors import ConfigError
try:
    command.checked_folder('--out', Path(sys.argv[1]), may_hold=True)
except ConfigError as err:
    print(err)
    sys.exit(2)
"""


def claim_in_another_process(folder: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}
    return subprocess.run([sys.executable, '-c', CLAIM_ELSEWHERE, str(folder)], env=env,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('exists', [False, True])
def test_a_claimed_folder_is_refused_to_any_other_run(tmp_path, exists):
    out = tmp_path / 'out'
    if exists:
        out.mkdir()
    try:
        assert command.checked_folder('--out', out) == out
        other = claim_in_another_process(out)
        assert other.returncode == 2
        assert other.stdout.strip() == (
            f'--out: {out} is being written by another run (process {os.getpid()})')
        with pytest.raises(ConfigError, match='being written by another run'):
            command.checked_folder('--out', out, may_hold=True)  # even within this process
    finally:
        command.release_claims()
    assert out.is_dir() == exists  # made by the claim and left empty: removed again
    out.mkdir(exist_ok=True)
    assert claim_in_another_process(out).returncode == 0  # free once released


def test_a_killed_runs_claim_does_not_outlive_it(tmp_path):
    out = tmp_path / 'out'
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time\nfrom pathlib import Path\n'
         'from omp_cli.api import command\n'
         "command.checked_folder('--out', Path(sys.argv[1]))\nprint('held', flush=True)\n"
         'time.sleep(600)\n', str(out)],
        env={**os.environ, 'PYTHONPATH': str(REPO)}, stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline() == 'held\n'
    assert claim_in_another_process(out).returncode == 2
    holder.kill()
    holder.wait()
    assert claim_in_another_process(out).returncode == 0  # the kernel dropped the lock


def test_a_second_run_into_a_claimed_folder_fails_and_the_first_writes_it_whole(tmp_path):
    out = tmp_path / 'mc'
    short = tmp_path / 'short.yaml'
    short.write_text('/**:\n  ros__parameters:\n    simulation: {duration: 1.5}\n'
                     '    controller: {period: 0.075}\n')
    argv = ['--config', str(PAPER), '--config', str(short), '--draws',
            str(REPO / 'config' / 'draws_start.yaml'), '--runs', '3', '--jobs', '1',
            '--no-figures', '--out', str(out)]
    try:
        command.checked_folder('--out', out)  # another run holds it
        assert montecarlo.main(argv) == 2
    finally:
        command.release_claims()
    assert not out.exists()
    assert montecarlo.main(argv) == 0
    assert len((out / 'runs.csv').read_text().splitlines()) == 4  # the header and three runs
    assert sorted(p.name for p in out.iterdir()) == ['runs.csv', 'summary.json']
