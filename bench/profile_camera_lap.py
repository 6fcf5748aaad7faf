"""
Where the paper's camera lap spends its time: a cProfile of it, the top functions printed.

    .venv/bin/python bench/profile_camera_lap.py [--top N] [--figures]

The lap is omp-sim's components mode on config/paper_circle.yaml and
config/paper_experiment.yaml (148.4 s simulated, the camera and the compass at 75 ms): the
loop (omp_sim.components.simulate_components), the summary (omp_cli.api.run_folder.summary_of)
and the run folder (write_run; its figures only with --figures), into a temporary folder.
Prints the top N functions by cumulative time, then by own time.
"""

from __future__ import annotations

import cProfile
from pathlib import Path
import pstats
import sys
import tempfile

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from omp_cli.api.command import count, Parser  # noqa: E402
from omp_cli.api.run_folder import summary_of, write_run  # noqa: E402
from omp_control.config import load_config  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402

CONFIGS = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']


def camera_lap(out: Path, figures: bool) -> None:
    """Run the paper's camera lap as omp-sim --mode components does, into ``out``."""
    cfg = load_config(CONFIGS)
    result = simulate_components(cfg, ahead=True)  # its noise drawn by a process of its own
    write_run(out, result, summary_of(result, cfg), cfg.params, figures=figures)


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--top', type=count, default=25, help='functions to print in each list')
    parser.add_argument('--figures', action='store_true', help="also profile the run's figures")
    args = parser.parse_args()
    profile = cProfile.Profile()
    with tempfile.TemporaryDirectory() as tmp:
        profile.runcall(camera_lap, Path(tmp) / 'lap', args.figures)
    stats = pstats.Stats(profile, stream=sys.stdout).strip_dirs()
    for order in ('cumulative', 'tottime'):
        print(f'--- the top {args.top} by {order} time')
        stats.sort_stats(order).print_stats(args.top)


if __name__ == '__main__':
    main()
