"""
The graph's Fast DDS profile: given to every process of a graph, read by Fast DDS, left alone.

omp_ros/fastdds.xml makes participants announce themselves often while a graph starts
(omp_ros.processes.dds_profile_env). Fast DDS reads it in a process started with node_env
(an invalid copy of it is refused aloud, so the valid one is read), and a profile the user
names is kept.
"""

from __future__ import annotations

import subprocess
import sys

from helpers import REPO
from omp_ros.processes import DDS_PROFILE, dds_profile_env, node_env, PROFILE_VARIABLES
import pytest

# a participant created and destroyed, as every node and probe does
PARTICIPANT = ('import rclpy; rclpy.init(); n = rclpy.create_node("profile_probe"); '
               'n.destroy_node(); rclpy.shutdown(); print("done")')


def test_a_graph_process_gets_the_profile():
    env = node_env(7)
    assert env[PROFILE_VARIABLES[0]] == str(DDS_PROFILE) and DDS_PROFILE.is_file()
    assert DDS_PROFILE.parent == REPO / 'omp_ros'


@pytest.mark.parametrize('variable', PROFILE_VARIABLES)
def test_a_profile_of_the_users_own_is_kept(monkeypatch, variable, tmp_path):
    own = tmp_path / 'mine.xml'
    for name in PROFILE_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv(variable, str(own))
    assert dds_profile_env() == {}
    env = node_env(7)
    assert env[variable] == str(own)
    assert all(env.get(name) in (None, str(own)) for name in PROFILE_VARIABLES)


def test_an_empty_variable_names_no_profile():
    assert dds_profile_env({PROFILE_VARIABLES[0]: ''}) == {PROFILE_VARIABLES[0]: str(DDS_PROFILE)}


def participant(env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', PARTICIPANT], env=env, capture_output=True,
                          text=True, timeout=60)


@pytest.mark.nodes
def test_fast_dds_reads_the_profile_without_a_complaint(domain, tmp_path):
    proc = participant(node_env(domain))  # Fast DDS logs on stdout
    said = proc.stdout + proc.stderr
    assert (proc.returncode, proc.stdout.strip()) == (0, 'done'), said
    assert 'XMLPARSER' not in said and 'Error' not in said, said
    # the same profile spoilt: Fast DDS says so, so the valid one above was read too
    spoilt = tmp_path / 'spoilt.xml'
    text = DDS_PROFILE.read_text(encoding='utf-8')
    assert '<count>40</count>' in text
    spoilt.write_text(text.replace('<count>40</count>', '<count>forty</count>'),
                      encoding='utf-8')
    proc = participant({**node_env(domain), PROFILE_VARIABLES[0]: str(spoilt)})
    assert proc.returncode == 0 and 'XMLPARSER' in proc.stdout, proc.stdout + proc.stderr
