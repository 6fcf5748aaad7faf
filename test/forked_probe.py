"""
A node's stand-in for test_forkserver: it says what its process was given, then ends as asked.

``main`` prints one JSON line (its command line, the PROBE variable, its parent, whether it
is a managed process, its name and command line as /proc shows them), then, by its first
argument: ``return N`` returns N, ``exit N`` raises SystemExit(N), ``raise`` raises
ValueError, ``sleep`` sleeps for 600 s.
"""

import json
import os
import sys
import time

from omp_ros.processes import die_with_parent


def main():
    managed = die_with_parent()
    with open('/proc/self/comm', encoding='utf-8') as fh:
        name = fh.read().strip()
    with open('/proc/self/cmdline', 'rb') as fh:  # as ps shows it, NULs after it and all
        shown = fh.read().decode()
    print(json.dumps({'argv': sys.argv, 'probe': os.environ.get('PROBE'),
                      'parent': os.getppid(), 'managed': managed, 'name': name,
                      'shown': shown}), flush=True)
    how = sys.argv[1]
    if how == 'return':
        return int(sys.argv[2])
    if how == 'exit':
        sys.exit(int(sys.argv[2]))
    if how == 'raise':
        raise ValueError('the probe fails as asked')
    time.sleep(600)
