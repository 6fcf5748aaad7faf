"""
omp-sim's lap with the moments its phases start and end, for bench/bench_loop.py.

    python bench/lap_phases.py MARKS.json [omp-sim's options]

Runs omp-sim as ``python -m omp_cli.sim`` does (with the tree of PYTHONPATH, this one's or an
earlier commit's), its loop (omp_sim.components.simulate_components), summary (summary_of)
and run folder (write_run) wrapped to note when each starts and ends: the wall time
(time.time() [s], for the process that started this one to set against its own) and the CPU
time [s] so far of this process and its ended children (the figures' workers, once joined);
writes them as JSON into MARKS.json, with the moment omp-sim's main returned, and exits with
its status.
"""

from __future__ import annotations

import json
from pathlib import Path
import resource
import sys
import time

import omp_cli.sim as sim
import omp_sim.components as components

MARKS: dict[str, tuple[float, float]] = {}


def mark(name: str) -> None:
    """Note in MARKS the wall time and the CPU time so far (this process and its children)."""
    cpu = sum(usage.ru_utime + usage.ru_stime for usage in (
        resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)))
    MARKS[name] = (time.time(), cpu)


def timed(name: str, fn):
    """Return ``fn`` marking when each call starts and ends (``name``_start, _end)."""
    def wrapper(*args, **kwargs):
        mark(f'{name}_start')
        try:
            return fn(*args, **kwargs)
        finally:
            mark(f'{name}_end')
    return wrapper


def main() -> int:
    components.simulate_components = timed('loop', components.simulate_components)
    if hasattr(sim, 'simulate_components'):  # a tree whose omp-sim imports it up front
        sim.simulate_components = components.simulate_components
    sim.summary_of = timed('summary', sim.summary_of)
    sim.write_run = timed('folder', sim.write_run)
    code = sim.main(sys.argv[2:])
    mark('main_end')
    Path(sys.argv[1]).write_text(json.dumps(MARKS), encoding='utf-8')
    return code


if __name__ == '__main__':
    sys.exit(main())
