"""
omp-sim's lap with the moments its phases start and end, for bench/bench_loop.py.

    python bench/lap_phases.py MARKS.json [omp-sim's options]

Runs omp-sim as ``python -m omp_cli.sim`` does (with the tree of PYTHONPATH, this one's or an
earlier commit's), its loop (omp_sim.components.simulate_components), summary (summary_of)
and run folder (write_run) wrapped to note when each starts and ends (time.time() [s], for
the process that started this one to set against its own); writes them as JSON into
MARKS.json, with the moment omp-sim's main returned, and exits with its status.
"""

from __future__ import annotations

import json
from pathlib import Path
import sys
import time

import omp_cli.sim as sim
import omp_sim.components as components

MARKS: dict[str, float] = {}


def timed(name: str, fn):
    """Return ``fn`` noting in MARKS when each call starts and ends (``name``_start, _end)."""
    def wrapper(*args, **kwargs):
        MARKS[f'{name}_start'] = time.time()
        try:
            return fn(*args, **kwargs)
        finally:
            MARKS[f'{name}_end'] = time.time()
    return wrapper


def main() -> int:
    components.simulate_components = timed('loop', components.simulate_components)
    if hasattr(sim, 'simulate_components'):  # a tree whose omp-sim imports it up front
        sim.simulate_components = components.simulate_components
    sim.summary_of = timed('summary', sim.summary_of)
    sim.write_run = timed('folder', sim.write_run)
    code = sim.main(sys.argv[2:])
    MARKS['main_end'] = time.time()
    Path(sys.argv[1]).write_text(json.dumps(MARKS), encoding='utf-8')
    return code


if __name__ == '__main__':
    sys.exit(main())
