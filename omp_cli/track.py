"""
``omp-track POINTS --out FILE``: a track configuration from a user's own measured way-points.

    omp-track points.csv --out config/my_track.yaml [--closed] [--speed V] [--offset D]

POINTS is a CSV file of x, y [m] per line (a header line of names is skipped), or a YAML
file holding a list of [x, y] pairs (or a mapping with such a list under ``points``). The
file written is a parameters file to give after config/paper_circle.yaml (and
config/paper_experiment.yaml for the camera), as the track files in config/ are: a
``waypoints`` path through the points (a closed spline with ``--closed``), the platform
START along it (so that an open track is in the whole camera's view from the first frame),
``--offset`` to the left of it and heading along it, the reference there, and one lap's (or
the rest of the track's) duration at ``--speed``
(default the paper's v_R, 0.0127 m/s). A file that is not such a list, fewer than two points
(three when closed), NaN, a ``--speed`` out of reference.v_R's range, an existing ``--out``,
one through a file or inside a run's folder: one error line, exit status 2, nothing written.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
import sys

from omp_cli.api.command import checked_file, checked_parameter, command, finite, Parser
from omp_control.config import write_parameters
from omp_control.errors import ConfigError
from omp_control.paths import Waypoints
from omp_control.validation import finite_number
import yaml

PAPER_SPEED = 0.0127  # [m/s] the paper's v_R (Table 1)
START = 0.05  # [m] along the track: the camera's view reaches 3 cm either side of its centre


def read_points(path: Path) -> list[list[float]]:
    """Return the [x, y] pairs [m] of a CSV or YAML way-points file."""
    if not path.is_file():
        raise ConfigError('POINTS', f'{path} is not a file')
    text = path.read_text(encoding='utf-8', errors='replace')
    if path.suffix.lower() in ('.yaml', '.yml'):
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ConfigError('POINTS', f'{path}: not YAML ({err})'.splitlines()[0]) from None
        rows = data.get('points') if isinstance(data, dict) else data
        if not isinstance(rows, list):
            raise ConfigError('POINTS', f'{path}: expected a list of [x, y] pairs')
    else:
        rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
        if rows and not _numbers(rows[0]):
            rows = rows[1:]  # a header line
    points = []
    for k, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != 2 or not _numbers(row):
            raise ConfigError('POINTS', f'{path}: point {k + 1} is not two numbers x, y: {row!r}')
        points.append([finite_number(f'POINTS point {k + 1}', float(v)) for v in row])
    return points


def _numbers(row) -> bool:
    try:
        return all(math.isfinite(float(v)) for v in row)
    except (TypeError, ValueError):
        return False


# the option a written parameter comes from, named when the table refuses it (else POINTS)
WRITTEN_FROM = {'reference.v_R': '--speed', 'initial.pose': '--offset',
                'simulation.duration': '--speed'}


def track_parameters(points, closed: bool, speed: float, offset: float) -> dict:
    """
    Return the track file's parameters for way-points [m] at ``speed`` [m/s].

    Each is checked against the parameter table (a ConfigError naming the option it comes
    from), so that the file written is one that omp-sim and the nodes take.
    """
    flat = [float(v) for p in points for v in p]
    _checked('path.points', flat)  # within the table's extent, before the spline is made
    path = Waypoints(points, closed=closed)  # refuses too few points, repeated ones
    if not closed and path.length <= 2 * START:
        raise ConfigError('points', f'an open track must be longer than {2 * START:g} m')
    g = path.sample(START)
    heading = float(g.heading)
    x = float(g.x) - offset * math.sin(heading)
    y = float(g.y) + offset * math.cos(heading)
    params = {
        'path.type': 'waypoints', 'path.points': flat,
        'path.closed': closed, 'reference.v_R': speed, 'reference.s0': START,
        'initial.pose': [x, y, heading], 'initial.velocity': [0.0, 0.0, 0.0],
        'simulation.duration': round((path.length - (0.0 if closed else 2 * START)) / speed, 1)}
    for name, value in params.items():
        _checked(name, value)
    return params


def _checked(name: str, value) -> None:
    option = WRITTEN_FROM.get(name, 'POINTS')
    try:
        checked_parameter(option, name, value)
    except ConfigError as err:
        raise ConfigError(option, f'{name} {err.message}') from None


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-track', description=__doc__.split('\n\n')[0])
    parser.add_argument('points', metavar='POINTS', help='CSV or YAML file of x, y way-points')
    parser.add_argument('--out', required=True, metavar='FILE', help='track file to write')
    parser.add_argument('--closed', action='store_true', help='a closed track (a loop)')
    parser.add_argument('--speed', type=finite, default=PAPER_SPEED, metavar='V',
                        help='reference speed v_R [m/s] (default 0.0127)')
    parser.add_argument('--offset', type=finite, default=0.005, metavar='D',
                        help='start this far left of the track [m] (default 0.005)')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)

    def write() -> int:
        out = checked_file('--out', Path(args.out))
        checked_parameter('--speed', 'reference.v_R', args.speed)  # as omp-sim takes it
        points = read_points(Path(args.points))
        try:
            params = track_parameters(points, args.closed, args.speed, args.offset)
        except ConfigError as err:  # the spline's own ('points: ...') named as POINTS
            if err.field in ('POINTS', *WRITTEN_FROM.values()):
                raise
            raise ConfigError('POINTS', str(err)) from None
        out.parent.mkdir(parents=True, exist_ok=True)
        write_parameters(out, params)
        print(f"wrote {out}: {len(points)} way-points, {'closed' if args.closed else 'open'}, "
              f"{params['simulation.duration']:g} s at {args.speed:g} m/s")
        return 0

    return command('omp-track', write)


if __name__ == '__main__':
    sys.exit(main())
