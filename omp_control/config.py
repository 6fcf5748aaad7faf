"""
Simulation configuration: a ROS 2 parameters file read into a validated ``SimConfig``.

The file's ``/**: ros__parameters:`` mapping holds the parameters of omp_control.parameters
(sections platform, controller, path, reference, plant, initial, simulation, and for the
sensor-level components and the node graph camera, line_detector, compass, magnetometer,
encoder, servo, master, run). Several files may be given; later ones override earlier ones,
as repeated ``--params-file`` options do in ROS. Every error is a ConfigError naming the
dotted parameter (``platform.m``) at fault.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import re
from typing import Sequence

import numpy as np
from omp_control.controller import gain_matrix
from omp_control.errors import ConfigError
from omp_control.laws import make_law
from omp_control.model import PlatformParams, scaled_plant
from omp_control.parameters import ALL, CORE, GRAPH, ros_parameters, validate
from omp_control.paths import PATH_TYPES, ReferencePath
from omp_control.validation import detector_rows
import yaml

PATH_SECTION = 'path.'  # the reference path's parameters: path.type and that type's keys
# [B] memory a run's trajectory takes a period: 27 float64 columns, held about four times over
# (the rows as recorded, the columns, the CSV being written, the summary's slices)
BYTES_PER_PERIOD = 27 * 8 * 4
MAX_RUN_BYTES = 4 * 2**30  # [B] the largest trajectory a run may hold (4 GiB)


class ParametersLoader(yaml.SafeLoader):
    """
    YAML as rcl reads a parameters file: 1e-1 and 1.0e12 are numbers, not strings.

    PyYAML's safe loader follows YAML 1.1, whose floats need a dot and a signed exponent; rcl
    takes any scalar that parses as a double. Integers stay integers.
    """


_FLOAT = 'tag:yaml.org,2002:float'
ParametersLoader.yaml_implicit_resolvers = {
    first: [r for r in resolvers if r[0] != _FLOAT]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
ParametersLoader.add_implicit_resolver(_FLOAT, re.compile(r"""^(?:
      [-+]?(?:[0-9][0-9_]*)?\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    | [-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
    | [-+]?\.(?:inf|Inf|INF)
    | \.(?:nan|NaN|NAN))$""", re.X), list('-+0123456789.'))


@dataclass(frozen=True)
class SimConfig:
    """Everything one closed-loop run needs, validated; ``params`` keeps every flat parameter."""

    params: dict
    platform: PlatformParams  # the controller's model (Table 1)
    plant_platform: PlatformParams  # the plant's: the model with plant.scale_* applied
    K1: np.ndarray  # [1/s] 3x3 symmetric positive definite
    K2: np.ndarray  # [1/s] 3x3 symmetric positive definite
    period: float  # [s] control period (zero-order hold)
    path: ReferencePath
    v_R: float  # [m/s] reference speed
    s0: float  # [m] reference arc length at t = 0
    dt: float  # [s] plant integration step
    u_max: float  # [V] motor voltage limit
    pose0: tuple[float, float, float]  # [m, m, rad] initial posture x1(0)
    velocity0: tuple[float, float, float]  # [m/s, m/s, rad/s] initial velocity x2(0)
    duration: float  # [s]

    def with_overrides(self, duration: float | None = None,
                       period: float | None = None) -> 'SimConfig':
        """
        Return a copy with the simulated duration and/or control period replaced.

        The new values pass the parameter table as a file's would (range, a whole number of
        plant steps, the run's size).
        """
        changes = {name: value for name, value in (('simulation.duration', duration),
                                                   ('controller.period', period))
                   if value is not None}
        return config_from_parameters({**self.params, **changes}, extra=())

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return round(self.period / self.dt)

    @property
    def periods(self) -> int:
        """Control periods of a run: t = 0, period, ... up to the duration, both ends included."""
        return int(np.floor(self.duration / self.period + 1e-9)) + 1


def read_yaml(path: str | Path, field: str, loader=yaml.SafeLoader):
    """Return the parsed YAML file ``path``, or a ConfigError naming ``field`` and the cause."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(
            field, f'cannot read {path}: {getattr(err, "strerror", None) or err}') from None
    try:
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as err:
        raise ConfigError(
            field, f'{path} is not valid YAML: {str(err).splitlines()[0]}') from None


def read_parameters(paths: str | Path | Sequence[str | Path]) -> dict:
    """
    Return the merged flat parameters of one or more parameters files (later files win).

    A file with a ``path`` section replaces the path of the files before it as a whole: its
    path.type may be another, whose keys the earlier path's would not fit.
    """
    merged = {}
    for path in [paths] if isinstance(paths, (str, Path)) else paths:
        flat = ros_parameters(read_yaml(path, 'config', ParametersLoader))
        if any(name.startswith(PATH_SECTION) for name in flat):
            merged = {
                name: value for name, value in merged.items() if not name.startswith(PATH_SECTION)}
        merged.update(flat)
    return merged


def write_parameters(path: str | Path, flat: dict, header: str = '') -> None:
    """
    Write a ROS 2 parameters file setting these dotted names for every node ('/**').

    ``header``: comment lines to open it with (each written with a leading '# ').
    """
    nested: dict = {}
    for name, value in flat.items():
        *sections, key = name.split('.')
        level = nested
        for section in sections:
            level = level.setdefault(section, {})
        level[key] = value
    comments = ''.join(f'# {line}'.rstrip() + '\n' for line in header.splitlines())
    Path(path).write_text(
        comments + yaml.safe_dump({'/**': {'ros__parameters': nested}}, sort_keys=False,
                                  default_flow_style=None),
        encoding='utf-8')


def load_config(paths: str | Path | Sequence[str | Path]) -> SimConfig:
    """Read and validate one or more parameters files."""
    return config_from_parameters(read_parameters(paths))


def config_from_parameters(flat: dict, extra=GRAPH) -> SimConfig:
    """
    Validate flat parameters (names as in omp_control.parameters) into a SimConfig.

    ``extra``: the parameters required besides CORE (by default all of the graph's).
    """
    required = CORE + tuple(extra)
    others = [s for s in ALL if s not in required]
    p = validate({k: v for k, v in flat.items() if k != 'use_sim_time'}, required, others)
    platform = _prefixed('platform.', lambda: PlatformParams(**_section(p, 'platform')))
    plant_platform = scaled_plant(platform, p)  # the plant's: the model's times plant.scale_*
    K1 = gain_matrix(p['controller.K1'], 'controller.K1')
    K2 = gain_matrix(p['controller.K2'], 'controller.K2')
    make_law(platform, p)  # controller.law is known and its gains are valid
    if 'line_detector.rows' in p:  # the graph's: checked before any node starts
        detector_rows(p['line_detector.rows'], p['camera.height'],
                      p['line_detector.curvature_rows'])
    path = build_path(p)
    dt, period = p['plant.dt'], p['controller.period']
    check_period(period, dt)
    check_size(p['simulation.duration'], period)
    return SimConfig(
        params=p, platform=platform, plant_platform=plant_platform, K1=K1, K2=K2, period=period,
        path=path, v_R=p['reference.v_R'], s0=p['reference.s0'], dt=dt, u_max=p['plant.u_max'],
        pose0=tuple(p['initial.pose']), velocity0=tuple(p['initial.velocity']),
        duration=p['simulation.duration'])


def build_path(p: dict) -> ReferencePath:
    """Return the reference path of validated parameters (path.type and that type's keys)."""
    args = {k: v for k, v in _section(p, 'path').items() if k != 'type'}
    return _prefixed('path.', lambda: PATH_TYPES[p['path.type']](**args))


def check_size(duration: float, period: float) -> None:
    """Refuse a run whose trajectory would not fit in MAX_RUN_BYTES of memory."""
    periods = math.floor(duration / period + 1e-9) + 1
    size = periods * BYTES_PER_PERIOD
    if size > MAX_RUN_BYTES:
        raise ConfigError(
            'simulation.duration',
            f'{duration:g} s at {period:g} s a period is {periods} periods, a trajectory of '
            f'about {size / 2**30:.3g} GiB in memory (at most {MAX_RUN_BYTES / 2**30:g} GiB): '
            'shorten the run or lengthen controller.period')


def check_period(period: float, dt: float) -> None:
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * period:
        raise ConfigError(
            'controller.period', f'must be a whole multiple of plant.dt = {dt} s, got {period} s')


def _section(p: dict, name: str) -> dict:
    prefix = name + '.'
    return {k[len(prefix):]: v for k, v in p.items() if k.startswith(prefix)}


def _prefixed(prefix: str, build):
    """Run ``build`` and put ``prefix`` in front of the field of any ConfigError it raises."""
    try:
        return build()
    except ConfigError as err:
        raise ConfigError(
            err.field if err.field.startswith(prefix) else prefix + err.field, err.message
        ) from None
